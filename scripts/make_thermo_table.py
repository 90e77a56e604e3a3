"""Generate the LOX/LH2 combustion-gas and propellant property table for ``ssme_detect``.

Writes ``src/ssme_detect/engine/data/lox_lh2_equilibrium.json`` (schema
``ssme-detect/thermo-table/1``), read at run time by :mod:`ssme_detect.engine.thermo`.
Needs Cantera, CoolProp and SciPy (the ``thermo`` extra); the package itself does not.

Usage::

    python scripts/make_thermo_table.py [--out PATH]

The module is importable (the tests reuse :func:`equilibrium_point` and friends).

Combustion gas
--------------
Ideal-gas chemical equilibrium with Cantera, species of the shipped ``h2o2.yaml``
mechanism restricted to H2, H, O, O2, OH, H2O, HO2, H2O2 (AR and N2 dropped). For a
mixture ratio :math:`MR = \\dot m_O / \\dot m_F` the reactant mass fractions are
:math:`Y_{O_2} = MR/(1+MR)`, :math:`Y_{H_2} = 1/(1+MR)` and the mixture enthalpy is

.. math:: h_{mix} = (MR\\, h_{ox} + h_{fuel}) / (1 + MR).

Reactant (liquid / cold supercritical) enthalpies are put into Cantera's reference as

.. math:: h_i = h^{Cantera}_{i,ig}(298.15\\,K, 1\\,atm)
                + [h^{CoolProp}_i(T_{in}, p_{in}) - h^{CoolProp}_i(298.15\\,K, 101325\\,Pa)]

with CoolProp fluids ``Oxygen`` and ``Hydrogen`` (normal hydrogen, as Cantera's H2).
The CoolProp difference carries the real-fluid (liquid / dense-fluid) enthalpy relative to
the near-ideal gas at 298.15 K and 1 atm, so it is independent of either code's reference
state. Per grid point an HP equilibrium at :math:`(h_{mix}, p)` gives the temperature
:math:`T`, the specific gas constant :math:`R = R_u / \\bar M`, the frozen
:math:`c_p` and :math:`\\gamma = c_p / c_v` of the equilibrium mixture, and the equilibrium
characteristic velocity :math:`c^*`.

:math:`c^*` is computed from a shifting-equilibrium isentropic expansion: from the chamber
state :math:`(h_0, s_0, p_0)` the gas is re-equilibrated at :math:`(s_0, p)` (Cantera
``equilibrate('SP')``) for decreasing :math:`p`, :math:`u = \\sqrt{2 (h_0 - h)}`, the mass
flux :math:`G = \\rho u` is maximised over :math:`p` by golden-section search (the throat),
and :math:`c^* = p_0 / G_{max}`. The ``h2o2.yaml`` NASA-7 polynomials are fitted to
3500 K and are extrapolated above that (table maximum ~3890 K; Cantera's range warning is
silenced): against the NASA-9 fits of ``nasa_gas.yaml`` (valid to 6000 K) the main-chamber
point differs by 0.001 K in T, 0.09 % in cp and 0.002 % in c*. The ideal-gas value
:math:`c^*_{ig} = \\sqrt{\\gamma R T} / (\\gamma \\sqrt{(2/(\\gamma+1))^{(\\gamma+1)/(\\gamma-1)}})`
with the frozen chamber :math:`\\gamma` is reported in ``checks`` for comparison.

Reactant states and calibration
-------------------------------
* Oxidizer: LOX at 100 K and 4,045 psia (HPOTP main-pump discharge, feeding the main
  injector and the preburner boost pump). The LOX enters the HPOTP at about 91 K; the
  isentropic compression to 4,045 psia alone heats it to ~95.7 K and the pump losses at an
  efficiency of ~0.75 bring it to ~100 K.
* Fuel: in the SSME the preburner hydrogen has been warmed in the regenerative cooling
  circuits, so its inlet temperature is a calibration parameter: it is solved (Brent's
  method) so that the adiabatic equilibrium temperature at MR = 0.86 and 4,793 psia equals
  the published fuel-preburner temperature 983 K (1,310 F). Its pressure is taken as that
  of the fuel preburner, 4,793 psia.
* The same two reactant enthalpies are used for the whole table (including the main
  chamber, whose real fuel is preburner exhaust: with the turbine work returned to the
  propellants this is the usual overall-energy approximation).

Propellants
-----------
CoolProp states for pump work and orifice flow: LOX (``Oxygen``) at the HPOTP inlet,
380 psia and 91 K (subcooled; saturation at that pressure is ~138.6 K); LH2 at the HPFTP
inlet, 250 psia and 21.5 K, with ``ParaHydrogen`` (stored LH2 is >99 % para; normal
hydrogen differs by ~0.2 % in density here). For each pump the inlet density, the
isentropic outlet density, :math:`\\Delta h_s = h(p_2, s_1) - h(p_1, s_1)` and
:math:`\\rho_{eff} = (p_2 - p_1)/\\Delta h_s` are given. The boost pump inlet is the
main-pump discharge state, taken as 100 K (above) at 3,910 psia.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import json
import math
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cantera as ct
import CoolProp
import CoolProp.CoolProp as CP
import numpy as np
from scipy.optimize import brentq

PSI = 6894.757293168  # Pa per psi
T_REF = 298.15  # K
P_REF_COOLPROP = 101325.0  # Pa

SCHEMA = "ssme-detect/thermo-table/1"
MECHANISM = "h2o2.yaml"
SPECIES = ("H2", "H", "O", "O2", "OH", "H2O", "HO2", "H2O2")

# Reactant states (see the module docstring).
OX_FLUID = "Oxygen"
FUEL_FLUID = "Hydrogen"
OX_INLET_T_K = 100.0
OX_INLET_P_PA = 4045.0 * PSI
FUEL_INLET_P_PA = 4793.0 * PSI

# Published design-point values (SSME, rated power level).
FPB_MR, FPB_P_PA, FPB_T_K = 0.86, 4793.0 * PSI, 983.0  # 1,310 F
OPB_MR, OPB_P_PA, OPB_T_K = 0.60, 4812.0 * PSI, 739.0  # 871 F
MCC_MR, MCC_P_PA = 6.03, 2870.0 * PSI

# Uniform grid.
# MR 0.1 .. 16.0: wide enough for the mixture ratios that extreme faults reach
MR_START, MR_STEP, MR_N = 0.10, 0.05, 319
P_START, P_STEP, P_N = 2.5e6, 2.5e6, 18

# Propellant / pump states.
LH2_PUMP_FLUID = "ParaHydrogen"
LOX_HPOTP_IN_T_K, LOX_HPOTP_IN_P_PA = 91.0, 380.0 * PSI
HPOTP_MAIN_OUT_P_PA = 4045.0 * PSI
HPOTP_BOOST_IN_P_PA, HPOTP_BOOST_OUT_P_PA = 3910.0 * PSI, 6970.0 * PSI
LH2_HPFTP_IN_T_K, LH2_HPFTP_IN_P_PA = 21.5, 250.0 * PSI
HPFTP_OUT_P_PA = 5950.0 * PSI

# Throat search: pressure ratio p/p0 bracket and golden-section tolerance.
THROAT_BRACKET = (0.25, 0.95)
THROAT_XTOL = 1e-6

DEFAULT_OUT = (
    Path(__file__).resolve().parents[1]
    / "src"
    / "ssme_detect"
    / "engine"
    / "data"
    / "lox_lh2_equilibrium.json"
)

_GAS: ct.Solution | None = None


def gas_phase() -> ct.Solution:
    """The shared ideal-gas phase (8 H/O species of ``h2o2.yaml``), created once."""
    global _GAS
    if _GAS is None:
        species = [s for s in ct.Species.list_from_file(MECHANISM) if s.name in SPECIES]
        _GAS = ct.Solution(thermo="ideal-gas", species=species)
    return _GAS


def reactant_enthalpy(fluid: str, species: str, t_k: float, p_pa: float) -> float:
    """Reactant enthalpy [J/kg] in Cantera's reference (see the module docstring)."""
    gas = gas_phase()
    gas.TPX = T_REF, ct.one_atm, f"{species}:1"
    h_ig = float(gas.enthalpy_mass)
    dh = CP.PropsSI("H", "T", t_k, "P", p_pa, fluid) - CP.PropsSI(
        "H", "T", T_REF, "P", P_REF_COOLPROP, fluid
    )
    return h_ig + float(dh)


def ox_enthalpy() -> float:
    """LOX reactant enthalpy [J/kg] at ``OX_INLET_T_K``, ``OX_INLET_P_PA``."""
    return reactant_enthalpy(OX_FLUID, "O2", OX_INLET_T_K, OX_INLET_P_PA)


def fuel_enthalpy(t_k: float) -> float:
    """Hydrogen reactant enthalpy [J/kg] at ``t_k`` and ``FUEL_INLET_P_PA``."""
    return reactant_enthalpy(FUEL_FLUID, "H2", t_k, FUEL_INLET_P_PA)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence Cantera's NASA-7 validity-range warning (T > 3500 K; see the docstring)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="ChemEquil::equilibrate", category=UserWarning)
        yield


def _equilibrate_hp(mr: float, p_pa: float, fuel_h: float, ox_h: float) -> ct.Solution:
    gas = gas_phase()
    y = {"O2": mr / (1.0 + mr), "H2": 1.0 / (1.0 + mr)}
    # Start from a TP equilibrium (a well-conditioned initial composition), then set the
    # reactant enthalpy at fixed composition and solve the HP problem.
    gas.TPY = 1500.0, p_pa, y
    gas.equilibrate("TP")
    gas.HP = (mr * ox_h + fuel_h) / (1.0 + mr), p_pa
    with _quiet():
        gas.equilibrate("HP")
    return gas


def equilibrium_temperature(mr: float, p_pa: float, fuel_h: float, ox_h: float) -> float:
    """Adiabatic (HP) equilibrium temperature [K]."""
    return float(_equilibrate_hp(mr, p_pa, fuel_h, ox_h).T)


def cstar_equilibrium(gas: ct.Solution) -> float:
    """Equilibrium c* [m/s] from the chamber state currently held in ``gas``.

    Golden-section maximisation of :math:`G = \\rho \\sqrt{2 (h_0 - h)}` over the
    pressure of a shifting-equilibrium (SP) isentropic expansion; :math:`c^* = p_0/G_{max}`.
    The chamber state of ``gas`` is restored on return.
    """
    h0, s0, p0 = float(gas.enthalpy_mass), float(gas.entropy_mass), float(gas.P)
    state0 = gas.state

    def neg_flux(ratio: float) -> float:
        gas.SP = s0, ratio * p0
        with _quiet():
            gas.equilibrate("SP")
        return -float(gas.density) * math.sqrt(max(2.0 * (h0 - float(gas.enthalpy_mass)), 0.0))

    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = THROAT_BRACKET
    c, d = b - inv_phi * (b - a), a + inv_phi * (b - a)
    fc, fd = neg_flux(c), neg_flux(d)
    while b - a > THROAT_XTOL:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - inv_phi * (b - a)
            fc = neg_flux(c)
        else:
            a, c, fc = c, d, fd
            d = a + inv_phi * (b - a)
            fd = neg_flux(d)
    g_max = -min(fc, fd)
    gas.state = state0
    return p0 / g_max


def cstar_ideal(gamma: float, r: float, t_k: float) -> float:
    """Ideal-gas c* [m/s] for constant ``gamma``, ``r`` [J/kg/K], chamber ``t_k`` [K]."""
    return math.sqrt(gamma * r * t_k) / (
        gamma * math.sqrt((2.0 / (gamma + 1.0)) ** ((gamma + 1.0) / (gamma - 1.0)))
    )


def equilibrium_point(mr: float, p_pa: float, fuel_h: float, ox_h: float) -> dict[str, float]:
    """Table quantities at one ``(mr, p_pa)`` for the given reactant enthalpies [J/kg].

    Returns ``t_k`` [K], ``r_j_kgk`` [J/kg/K], frozen ``gamma``, frozen ``cp_j_kgk``
    [J/kg/K] and equilibrium ``cstar_m_s`` [m/s].
    """
    gas = _equilibrate_hp(mr, p_pa, fuel_h, ox_h)
    out = {
        "t_k": float(gas.T),
        "r_j_kgk": ct.gas_constant / float(gas.mean_molecular_weight),
        "gamma": float(gas.cp_mass) / float(gas.cv_mass),
        "cp_j_kgk": float(gas.cp_mass),
    }
    out["cstar_m_s"] = cstar_equilibrium(gas)
    return out


def calibrate_fuel_temperature(ox_h: float) -> float:
    """Fuel inlet temperature [K] giving ``FPB_T_K`` at ``FPB_MR``, ``FPB_P_PA``."""

    def resid(t_k: float) -> float:
        return equilibrium_temperature(FPB_MR, FPB_P_PA, fuel_enthalpy(t_k), ox_h) - FPB_T_K

    return float(brentq(resid, 40.0, 300.0, xtol=1e-6))


def _pump(fluid: str, t_in: float, p_in: float, p_out: float) -> dict[str, float]:
    h1 = CP.PropsSI("H", "T", t_in, "P", p_in, fluid)
    s1 = CP.PropsSI("S", "T", t_in, "P", p_in, fluid)
    h2s = CP.PropsSI("H", "S", s1, "P", p_out, fluid)
    dh_s = float(h2s - h1)
    return {
        "p_in_pa": p_in,
        "p_out_pa": p_out,
        "t_in_k": t_in,
        "t_out_s_k": float(CP.PropsSI("T", "S", s1, "P", p_out, fluid)),
        "rho_in": float(CP.PropsSI("Dmass", "T", t_in, "P", p_in, fluid)),
        "rho_out": float(CP.PropsSI("Dmass", "S", s1, "P", p_out, fluid)),
        "dh_s_j_kg": dh_s,
        "rho_eff": (p_out - p_in) / dh_s,
    }


def propellants() -> dict[str, Any]:
    """CoolProp propellant states and pump isentropic work (see the module docstring)."""
    main = _pump(OX_FLUID, LOX_HPOTP_IN_T_K, LOX_HPOTP_IN_P_PA, HPOTP_MAIN_OUT_P_PA)
    boost = _pump(OX_FLUID, OX_INLET_T_K, HPOTP_BOOST_IN_P_PA, HPOTP_BOOST_OUT_P_PA)
    fuel = _pump(LH2_PUMP_FLUID, LH2_HPFTP_IN_T_K, LH2_HPFTP_IN_P_PA, HPFTP_OUT_P_PA)
    return {
        "lox": {
            "fluid": OX_FLUID,
            "t_k": LOX_HPOTP_IN_T_K,
            "p_pa": LOX_HPOTP_IN_P_PA,
            "rho": main["rho_in"],
            "rho_boost_discharge": boost["rho_out"],
            "note": "HPOTP inlet: 380 psia, 91 K (LPOTP discharge, subcooled). Boost pump "
            "inlet = main discharge at 100 K, 3,910 psia. Outlet states isentropic.",
        },
        "lh2": {
            "fluid": LH2_PUMP_FLUID,
            "t_k": LH2_HPFTP_IN_T_K,
            "p_pa": LH2_HPFTP_IN_P_PA,
            "rho": fuel["rho_in"],
            "rho_hpftp_discharge": fuel["rho_out"],
            "note": "HPFTP inlet: 250 psia, 21.5 K (LPFTP discharge; supercritical "
            "pressure). Outlet state isentropic.",
        },
        "pumps": {"hpotp_main": main, "hpotp_boost": boost, "hpftp": fuel},
    }


def _round(x: Any, sig: int = 6) -> Any:
    if isinstance(x, dict):
        return {k: _round(v, sig) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_round(v, sig) for v in x]
    if isinstance(x, float):
        return float(f"{x:.{sig}g}")
    return x


def build_table(verbose: bool = True) -> dict[str, Any]:
    """Compute the full table as a JSON-ready dict."""
    t_start = time.perf_counter()
    ox_h = ox_enthalpy()
    t_fuel = calibrate_fuel_temperature(ox_h)
    fuel_h = fuel_enthalpy(t_fuel)
    if verbose:
        print(f"calibrated fuel inlet T = {t_fuel:.3f} K (h = {fuel_h:.1f} J/kg)")

    mr_grid = MR_START + MR_STEP * np.arange(MR_N)
    p_grid = P_START + P_STEP * np.arange(P_N)
    names = ("t_k", "r_j_kgk", "gamma", "cp_j_kgk", "cstar_m_s")
    props: dict[str, np.ndarray] = {k: np.empty((MR_N, P_N)) for k in names}
    for i, mr in enumerate(mr_grid):
        for j, p in enumerate(p_grid):
            pt = equilibrium_point(float(mr), float(p), fuel_h, ox_h)
            for k in names:
                props[k][i, j] = pt[k]

    prop_section = propellants()
    pumps: dict[str, dict[str, float]] = prop_section["pumps"]
    props_lists = {k: props[k].tolist() for k in names}
    fpb = equilibrium_point(FPB_MR, FPB_P_PA, fuel_h, ox_h)
    opb = equilibrium_point(OPB_MR, OPB_P_PA, fuel_h, ox_h)
    mcc = equilibrium_point(MCC_MR, MCC_P_PA, fuel_h, ox_h)
    mcc_ideal = cstar_ideal(mcc["gamma"], mcc["r_j_kgk"], mcc["t_k"])
    checks = {
        "fpb": {"mr": FPB_MR, "p_pa": FPB_P_PA, "t_k": fpb["t_k"], "t_published_k": FPB_T_K},
        "opb": {"mr": OPB_MR, "p_pa": OPB_P_PA, "t_k": opb["t_k"], "t_published_k": OPB_T_K},
        "mcc": {
            "mr": MCC_MR,
            "p_pa": MCC_P_PA,
            "t_k": mcc["t_k"],
            "gamma": mcc["gamma"],
            "r_j_kgk": mcc["r_j_kgk"],
            "cstar_m_s": mcc["cstar_m_s"],
            "cstar_ideal_m_s": mcc_ideal,
        },
    }
    elapsed = time.perf_counter() - t_start
    today = _dt.date.today().isoformat()
    source = (
        f"Cantera {ct.__version__} HP/SP equilibrium, mechanism {MECHANISM} species "
        f"{','.join(SPECIES)}; CoolProp {CoolProp.__version__}; generated {today} by "
        f"scripts/make_thermo_table.py in {elapsed:.0f} s"
    )
    table: dict[str, Any] = {
        "schema": SCHEMA,
        "source": source,
        "reactants": {
            "fuel_inlet_t_k": t_fuel,
            "fuel_inlet_p_pa": FUEL_INLET_P_PA,
            "ox_inlet_t_k": OX_INLET_T_K,
            "ox_inlet_p_pa": OX_INLET_P_PA,
            "fuel_h_j_kg": fuel_h,
            "ox_h_j_kg": ox_h,
            "calibration": (
                "h = Cantera ideal-gas h(298.15 K, 1 atm) + [CoolProp h(T_in, p_in) - "
                "CoolProp h(298.15 K, 101325 Pa)], fluids Oxygen / Hydrogen (normal). "
                "LOX at 100 K, 4,045 psia (HPOTP main discharge; 91 K inlet + isentropic "
                "and loss heating at eta ~0.75). Fuel inlet temperature solved (Brent) so "
                "that T_eq(MR 0.86, 4,793 psia) = 983 K (published FPB, 1,310 F); fuel "
                "pressure 4,793 psia. Same enthalpies for the whole table."
            ),
        },
        "mr": {"start": MR_START, "step": MR_STEP, "n": MR_N},
        "p_pa": {"start": P_START, "step": P_STEP, "n": P_N},
        "properties": props_lists,
        "propellants": prop_section,
        "checks": checks,
    }
    if verbose:
        print(f"FPB T = {fpb['t_k']:.2f} K (published {FPB_T_K} K)")
        print(f"OPB T = {opb['t_k']:.2f} K (published {OPB_T_K} K)")
        print(
            f"MCC T = {mcc['t_k']:.1f} K, gamma = {mcc['gamma']:.4f}, "
            f"c* eq = {mcc['cstar_m_s']:.1f} m/s, c* ideal = {mcc_ideal:.1f} m/s"
        )
        for name, pump in pumps.items():
            print(
                f"{name}: rho_in = {pump['rho_in']:.2f}, rho_out = {pump['rho_out']:.2f}, "
                f"dh_s = {pump['dh_s_j_kg']:.0f} J/kg, rho_eff = {pump['rho_eff']:.2f} kg/m3"
            )
        print(f"elapsed {elapsed:.1f} s")
    return _round(table)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output JSON path")
    args = parser.parse_args(argv)
    table = build_table()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(table, separators=(",", ":")) + "\n", encoding="utf-8")
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
