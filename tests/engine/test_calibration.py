"""Calibration of the engine model against published SSME figures.

Reference values: ../shared/reference/ssme-public-figures.md (Rocketdyne "SSME Orientation",
Block IIA, at 104.5% rated power level and MR 6.03). The issue sets the tolerances: 5% for
pressures, speeds and flow, 10% for the preburner temperatures.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine import EngineModel, EngineParameters, simulate, trim
from ssme_detect.engine import layout as L

# (output, published value, relative tolerance)
PUBLISHED_104_5 = [
    ("pc_psia", 2870.0, 0.05),  # main chamber 2,865-2,871 psia
    ("s_hpft_rpm", 34360.0, 0.05),  # HPFTP speed
    ("s_hpot_rpm", 22220.0, 0.05),  # HPOTP speed
    ("p_fpb_psia", 4793.0, 0.05),  # fuel preburner pressure
    ("p_opb_psia", 4812.0, 0.05),  # oxidizer preburner pressure
    ("flow_total_lbs", 1085.0, 0.05),  # total propellant flow
    ("mr", 6.03, 0.05),
    ("t_fpb_k", 983.0, 0.10),  # 1,310 F
    ("t_opb_k", 739.0, 0.10),  # 871 F
]


@pytest.mark.parametrize(("name", "value", "rtol"), PUBLISHED_104_5)
def test_design_point_matches_published_figures(
    model: EngineModel, name: str, value: float, rtol: float
) -> None:
    tp = trim(model, 104.5, 6.03)
    assert tp.outputs[name] == pytest.approx(value, rel=rtol)


def test_design_point_is_an_exact_steady_state(model: EngineModel) -> None:
    x = model.calibration.design_state
    xd, _ = model.evaluate(x)
    # derivatives relative to each state's magnitude, per second; the liquid network is
    # solved to 1e-11 and the table is stored to 6 digits, so 1e-5/s is a strict bound
    assert np.max(np.abs(xd) / model.state_scale) < 1e-5


def test_turbine_powers_close_to_published(model: EngineModel) -> None:
    # HPFTP turbine 63,080 hp and HPOTP turbine 22,880 hp at 104.5% (ssme-public-figures.md);
    # the model's pump powers follow from the published flows, pressures and efficiencies
    # with CoolProp's isentropic work, so they agree within the figures' own consistency
    d = model.calibration.design
    assert d["power_hpft_hp"] == pytest.approx(63080.0, rel=0.10)
    assert d["power_hpot_hp"] == pytest.approx(22880.0, rel=0.10)
    assert 0.4 < d["eta_hpft"] < 0.9
    assert d["eta_hpft"] == pytest.approx(d["eta_hpot"], rel=1e-9)


def test_paper_severities_bind_on_the_paper_profile(model: EngineModel) -> None:
    run = simulate("paper", noise="none", model=model)
    # OPOV must pass 50 deg at high power and FPOV 59.5 deg at low MR (issue #2)
    assert run["opov_cmd_deg"].max() > 50.0
    assert run["fpov_cmd_deg"].max() > 59.5
    for spec in (
        "opov-stuck:45",
        "opov-stuck:47",
        "opov-stuck:50",
        "fpov-stuck:53",
        "fpov-stuck:57",
        "fpov-stuck:59.5",
    ):
        faulted = simulate("paper", [spec], noise="none", model=model)
        assert faulted.meta["faults"][0]["bind_s"] is not None, spec


def test_opov_stuck_at_45_is_a_degraded_operating_point(model: EngineModel) -> None:
    nominal = simulate("paper", noise="none", model=model)
    run = simulate("paper", ["opov-stuck:45"], noise="none", model=model)
    pc = run.true("pc_psia")
    assert np.all(np.isfinite(run.truth))  # type: ignore[arg-type]
    # the engine still runs (above 80% of rated chamber pressure), at lower power
    assert pc.min() > 0.8 * model.pc_rpl_pa / L.PSI
    assert np.mean(pc) < np.mean(nominal.true("pc_psia"))


def test_parameters_validate() -> None:
    with pytest.raises(ConfigError, match="v_mcc_m3"):
        EngineParameters(v_mcc_m3=float("nan"))
    with pytest.raises(ConfigError, match="j_hpftp_kgm2"):
        EngineParameters(j_hpftp_kgm2=-1.0)
    with pytest.raises(ConfigError, match="downhill"):
        EngineParameters(fuel_manifold_psia=7000.0)
    with pytest.raises(ConfigError, match="head_shutoff_ratio"):
        EngineParameters(head_shutoff_ratio=0.9)


def test_every_parameter_has_a_unit_and_a_source() -> None:
    from ssme_detect.engine import parameter_table

    rows = parameter_table()
    assert len(rows) == len(EngineParameters().to_dict())
    for r in rows:
        assert r["unit"], r["name"]
        assert r["source"], r["name"]
