"""Tests of the LOX/LH2 equilibrium table and its readers (ssme_detect.engine.thermo).

The reference values are recomputed with Cantera/CoolProp through the generator script
(``scripts/make_thermo_table.py``), so these tests need both installed.

Tolerances
----------
* At grid nodes the table must reproduce a fresh Cantera solution to the storage precision:
  values are kept to 6 significant digits (relative error <= 5e-6) and the reactant
  enthalpies are stored rounded the same way (~5 J/kg, i.e. < 1e-3 K); the c* throat search
  is the same golden-section search. ``RTOL_NODE = 5e-5`` covers that with margin.
* Off the nodes the error of bilinear interpolation on a cell of size (h, k) is bounded by
  ``h^2/8 max|f_mm| + k^2/8 max|f_pp|`` (the cross term is reproduced exactly). The
  second derivatives are estimated from the table's own second differences around the
  point, ``h^2 f_mm ~ f[i-1] - 2 f[i] + f[i+1]``, and the bound is doubled, plus the node
  tolerance.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import cantera  # noqa: F401  (the recipe needs Cantera; fail loudly, do not skip)
import numpy as np
import pytest

from ssme_detect.core.errors import DataError
from ssme_detect.engine import thermo
from ssme_detect.engine.thermo import (
    CP,
    CSTAR,
    GAMMA,
    PROPERTY_KEYS,
    T_K,
    R,
    ThermoTable,
    load_thermo_table,
    lookup,
    lookup_scalar,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
import make_thermo_table as gen

PSI = 6894.757293168
RTOL_NODE = 5e-5
DATA_FILE = Path(thermo.__file__).resolve().parent / "data" / "lox_lh2_equilibrium.json"


@pytest.fixture(scope="module")
def table() -> ThermoTable:
    return load_thermo_table()


@pytest.fixture(scope="module")
def enthalpies(table: ThermoTable) -> tuple[float, float]:
    return float(table.reactants["fuel_h_j_kg"]), float(table.reactants["ox_h_j_kg"])


def _as_vector(point: dict[str, float]) -> np.ndarray:
    return np.array([point[k] for k in PROPERTY_KEYS])


def _interp(table: ThermoTable, mr: float, p: float) -> np.ndarray:
    g = table.gas(mr, p)
    return np.array([g.t_k, g.r, g.gamma, g.cp, g.cstar], dtype=float)


def _interp_bound(table: ThermoTable, mr: float, p: float) -> np.ndarray:
    """Bilinear error bound per property from local second differences (see docstring)."""
    i = int((mr - table.mr0) / table.dmr)
    j = int((p - table.p0) / table.dp)
    ii = slice(max(i - 1, 0), min(i + 3, table.n_mr))
    jj = slice(max(j - 1, 0), min(j + 3, table.n_p))
    block = table.props[:, ii, jj]
    d2m = np.abs(np.diff(block, n=2, axis=1)).max(axis=(1, 2))
    d2p = np.abs(np.diff(block, n=2, axis=2)).max(axis=(1, 2))
    return 2.0 * (d2m + d2p) / 8.0


# --- recomputation with Cantera ---------------------------------------------------


def test_reactant_enthalpies_follow_recipe(table: ThermoTable) -> None:
    r = table.reactants
    assert gen.ox_enthalpy() == pytest.approx(r["ox_h_j_kg"], rel=1e-5)
    assert gen.fuel_enthalpy(r["fuel_inlet_t_k"]) == pytest.approx(r["fuel_h_j_kg"], rel=1e-5)
    assert r["ox_inlet_t_k"] == gen.OX_INLET_T_K


def test_fuel_temperature_calibration_reproduces() -> None:
    t_fuel = gen.calibrate_fuel_temperature(gen.ox_enthalpy())
    assert t_fuel == pytest.approx(load_thermo_table().reactants["fuel_inlet_t_k"], abs=1e-2)


@pytest.mark.parametrize(
    ("i", "j"),
    [(0, 0), (6, 12), (11, 12), (114, 7), (154, 17)],
    ids=["corner-lo", "opb-like", "fpb-like", "mcc-like", "corner-hi"],
)
def test_grid_nodes_match_cantera(
    table: ThermoTable, enthalpies: tuple[float, float], i: int, j: int
) -> None:
    mr, p = float(table.mr_grid[i]), float(table.p_grid[j])
    ref = _as_vector(gen.equilibrium_point(mr, p, *enthalpies))
    np.testing.assert_allclose(table.props[:, i, j], ref, rtol=RTOL_NODE)
    np.testing.assert_allclose(_interp(table, mr, p), ref, rtol=RTOL_NODE)


@pytest.mark.parametrize(
    ("mr", "p"),
    [(gen.FPB_MR, gen.FPB_P_PA), (gen.MCC_MR, gen.MCC_P_PA)],
    ids=["fpb", "mcc"],
)
def test_off_grid_interpolation_within_bound(
    table: ThermoTable, enthalpies: tuple[float, float], mr: float, p: float
) -> None:
    ref = _as_vector(gen.equilibrium_point(mr, p, *enthalpies))
    got = _interp(table, mr, p)
    tol = _interp_bound(table, mr, p) + RTOL_NODE * np.abs(ref)
    assert np.all(np.abs(got - ref) <= tol), (got - ref, tol)
    # The bound itself is small: well under 0.5 % of every property here.
    assert np.all(tol < 5e-3 * np.abs(ref))


# --- physics ----------------------------------------------------------------------


def test_preburner_temperatures(table: ThermoTable, enthalpies: tuple[float, float]) -> None:
    fpb = gen.equilibrium_temperature(gen.FPB_MR, gen.FPB_P_PA, *enthalpies)
    assert fpb == pytest.approx(983.0, abs=1.0)
    opb = gen.equilibrium_temperature(gen.OPB_MR, gen.OPB_P_PA, *enthalpies)
    assert opb == pytest.approx(739.0, rel=0.10)
    assert table.checks["fpb"]["t_k"] == pytest.approx(983.0, abs=1.0)
    assert table.checks["opb"]["t_k"] == pytest.approx(opb, abs=0.05)
    g = table.gas([gen.FPB_MR, gen.OPB_MR], [gen.FPB_P_PA, gen.OPB_P_PA])
    np.testing.assert_allclose(g.t_k, [fpb, opb], atol=1.0)


def test_main_chamber_cstar(table: ThermoTable) -> None:
    cstar = float(table.gas(6.03, 2870.0 * PSI).cstar)
    assert 2250.0 < cstar < 2400.0
    mcc = table.checks["mcc"]
    assert 2250.0 < mcc["cstar_m_s"] < 2400.0
    assert mcc["cstar_m_s"] == pytest.approx(cstar, rel=1e-3)
    ideal = gen.cstar_ideal(mcc["gamma"], mcc["r_j_kgk"], mcc["t_k"])
    assert ideal == pytest.approx(mcc["cstar_ideal_m_s"], rel=1e-5)
    # Recombination in the nozzle makes the shifting-equilibrium c* a little higher.
    assert 0.0 < mcc["cstar_m_s"] - ideal < 0.03 * ideal


def test_temperature_peak_is_fuel_rich_of_stoichiometric(table: ThermoTable) -> None:
    mr_peak = table.mr_grid[np.argmax(table.props[T_K], axis=0)]
    assert np.all(mr_peak < 7.94)
    assert np.all(mr_peak > 5.0)


def test_property_ranges(table: ThermoTable) -> None:
    gamma = table.props[GAMMA]
    assert np.all((gamma > 1.1) & (gamma < 1.45))
    assert np.all(table.props[CP] > 0.0)
    assert np.all(table.props[CSTAR] > 1000.0)


def test_gas_constant_decreases_with_mr_fuel_rich(table: ThermoTable) -> None:
    rich = table.mr_grid <= 2.0
    assert np.all(np.diff(table.props[R][rich], axis=0) < 0.0)


def test_propellants(table: ThermoTable) -> None:
    pumps = table.propellants["pumps"]
    for name, pump in pumps.items():
        assert pump["rho_in"] < pump["rho_eff"] < pump["rho_out"], name
        dp = pump["p_out_pa"] - pump["p_in_pa"]
        assert pump["rho_eff"] == pytest.approx(dp / pump["dh_s_j_kg"], rel=1e-5)
    assert 1100.0 < pumps["hpotp_main"]["rho_in"] < 1200.0
    # LH2 is compressible: the effective density is well above the inlet density.
    assert pumps["hpftp"]["rho_eff"] > 1.08 * pumps["hpftp"]["rho_in"]
    assert table.propellants["lox"]["rho_boost_discharge"] == pumps["hpotp_boost"]["rho_out"]
    assert table.propellants["lh2"]["rho_hpftp_discharge"] == pumps["hpftp"]["rho_out"]


# --- readers ----------------------------------------------------------------------


def test_table_layout(table: ThermoTable) -> None:
    assert table.props.shape == (5, 319, 18)
    assert table.props.dtype == np.float64
    assert table.props.flags.c_contiguous
    assert not table.props.flags.writeable
    assert (table.n_mr, table.n_p) == (319, 18)
    assert table.mr_grid[-1] == pytest.approx(16.0)
    assert table.p_grid[-1] == pytest.approx(45.0e6)
    assert load_thermo_table() is table
    assert DATA_FILE.stat().st_size < 300_000


def test_kernel_matches_numpy(table: ThermoTable) -> None:
    rng = np.random.default_rng(7)
    mr = rng.uniform(0.0, 9.0, 400)
    p = rng.uniform(0.0, 50.0e6, 400)
    mr[:5] = table.mr_grid[[0, 1, 50, 153, 154]]
    p[:5] = table.p_grid[[0, 1, 9, 16, 17]]
    g = table.gas(mr, p)
    expect = np.stack([g.t_k, g.r, g.gamma, g.cp, g.cstar], axis=1)
    out = np.empty(5)
    args = table.kernel_args()
    for n in range(mr.size):
        lookup(*args, mr[n], p[n], out)
        np.testing.assert_allclose(out, expect[n], rtol=1e-12)
        np.testing.assert_allclose(lookup_scalar(*args, mr[n], p[n]), expect[n], rtol=1e-12)


def test_clamped_at_edges(table: ThermoTable) -> None:
    args = table.kernel_args()
    lo = table.props[:, 0, 0]
    hi = table.props[:, -1, -1]
    np.testing.assert_allclose(lookup_scalar(*args, -5.0, 0.0), lo, rtol=1e-14)
    np.testing.assert_allclose(lookup_scalar(*args, 100.0, 1e9), hi, rtol=1e-14)
    np.testing.assert_allclose(lookup_scalar(*args, np.inf, np.inf), hi, rtol=1e-14)
    edge = lookup_scalar(*args, 3.0, table.p_grid[-1])
    np.testing.assert_allclose(lookup_scalar(*args, 3.0, 60.0e6), edge, rtol=1e-14)
    g = table.gas([-1.0, 20.0], [-1.0, 1e12])
    np.testing.assert_allclose(g.t_k, [lo[T_K], hi[T_K]], rtol=1e-14)


def test_nan_in_gives_nan_out(table: ThermoTable) -> None:
    args = table.kernel_args()
    assert np.all(np.isnan(lookup_scalar(*args, np.nan, 20e6)))
    assert np.all(np.isnan(lookup_scalar(*args, 6.0, np.nan)))
    g = table.gas([np.nan, 6.0], [20e6, np.nan])
    assert np.all(np.isnan(g.t_k))


def test_gas_broadcasts(table: ThermoTable) -> None:
    g = table.gas(np.linspace(1.0, 7.0, 4)[:, None], np.array([5e6, 20e6, 40e6]))
    assert g.t_k.shape == (4, 3)
    assert np.ndim(table.gas(6.0, 20e6).cstar) == 0


# --- malformed files --------------------------------------------------------------


def _doc() -> dict[str, Any]:
    return json.loads(DATA_FILE.read_text(encoding="utf-8"))


def _write(tmp_path: Path, doc: Any) -> Path:
    path = tmp_path / "table.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def test_loads_explicit_copy(tmp_path: Path, table: ThermoTable) -> None:
    other = load_thermo_table(_write(tmp_path, _doc()))
    assert other is not table
    np.testing.assert_array_equal(other.props, table.props)


def _bad_schema(d: dict[str, Any]) -> None:
    d["schema"] = "ssme-detect/thermo-table/0"


def _bad_shape(d: dict[str, Any]) -> None:
    d["properties"]["gamma"] = d["properties"]["gamma"][:-1]


def _missing_prop(d: dict[str, Any]) -> None:
    del d["properties"]["cstar_m_s"]


def _bad_axis(d: dict[str, Any]) -> None:
    d["mr"]["step"] = -0.05


def _nan_value(d: dict[str, Any]) -> None:
    d["properties"]["t_k"][3][4] = float("nan")


def _missing_section(d: dict[str, Any]) -> None:
    del d["propellants"]


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (_bad_schema, "schema must be"),
        (_bad_shape, r"properties\['gamma'\] must have shape \(319, 18\)"),
        (_missing_prop, "lacks 'cstar_m_s'"),
        (_bad_axis, "step > 0"),
        (_nan_value, "non-finite"),
        (_missing_section, "missing 'propellants'"),
    ],
)
def test_malformed_file_raises_data_error(tmp_path: Path, mutate: Any, match: str) -> None:
    doc = _doc()
    mutate(doc)
    with pytest.raises(DataError, match=match):
        load_thermo_table(_write(tmp_path, doc))


def test_not_json_or_missing_raises_data_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    with pytest.raises(DataError, match="not valid JSON"):
        load_thermo_table(bad)
    with pytest.raises(DataError, match="cannot be read"):
        load_thermo_table(tmp_path / "absent.json")
    with pytest.raises(DataError, match="top level must be a JSON object"):
        load_thermo_table(_write(tmp_path, [1, 2, 3]))
    assert issubclass(DataError, ValueError)
