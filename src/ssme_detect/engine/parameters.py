"""Engine parameters, each with its source, and the calibration that derives the model's
coefficients from them.

:class:`EngineParameters` holds physical figures: the published design point of the
SSME at 104.5% of rated power level (../shared/reference/ssme-public-figures.md,
quoting the Rocketdyne "SSME Orientation" material, Block IIA) and the estimates the
public figures do not give (volumes, inertias, map shapes), each marked as such.
:func:`calibrate` turns them into the coefficient vector of the compiled model so that
the published design point is an exact steady state. Every coefficient can therefore
be traced to a figure here; nothing is tuned by hand inside the equations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.optimize import brentq

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.validate import check_finite
from ssme_detect.engine import layout as L
from ssme_detect.engine.components import sqrt_reg, turbine
from ssme_detect.engine.thermo import ThermoTable, load_thermo_table

__all__ = ["Calibration", "EngineParameters", "calibrate", "parameter_table"]

_PUB = "ssme-public-figures.md (SSME Orientation, Block IIA, 104.5% RPL)"
_EST = "estimate (no public figure); see docs/engine.md"


def _p(default: float, unit: str, source: str) -> Any:
    return field(default=default, metadata={"unit": unit, "source": source})


@dataclass(frozen=True)
class EngineParameters:
    """Physical parameters of the engine model, each with its unit and source.

    All fields are keyword arguments with defaults; ``EngineParameters(v_mcc_m3=0.08)``
    changes one. Values are validated on construction (finite, and positive where the
    physics needs it). The fields' ``metadata`` carry ``unit`` and ``source``;
    :func:`parameter_table` lists them.
    """

    # --- design point (104.5% RPL, MR 6.03) --------------------------------------
    power_design_pct: float = _p(104.5, "% RPL", _PUB)
    mr_design: float = _p(6.03, "-", _PUB)
    pc_design_psia: float = _p(2870.0, "psia", _PUB + "; 2,865-2,871 quoted")
    flow_total_design_lbs: float = _p(1085.0, "lb/s", _PUB)
    s_hpft_design_rpm: float = _p(34360.0, "rpm", _PUB)
    s_hpot_design_rpm: float = _p(22220.0, "rpm", _PUB)
    p_fpb_design_psia: float = _p(4793.0, "psia", _PUB)
    p_opb_design_psia: float = _p(4812.0, "psia", _PUB)
    mr_fpb_design: float = _p(0.86, "-", _PUB)
    mr_opb_design: float = _p(0.60, "-", _PUB)
    pr_hpft: float = _p(1.50, "-", _PUB + " (HPFTP turbine pressure ratio)")
    pr_hpot: float = _p(1.53, "-", _PUB + " (HPOTP turbine pressure ratio)")
    # --- pumps ------------------------------------------------------------------
    hpotp_flow_lbs: float = _p(1122.0, "lb/s", _PUB + " (HPOTP main pump)")
    boost_flow_lbs: float = _p(111.0, "lb/s", _PUB + " (preburner boost pump)")
    hpotp_inlet_psia: float = _p(380.0, "psia", _PUB)
    hpotp_discharge_psia: float = _p(4045.0, "psia", _PUB)
    boost_discharge_psia: float = _p(6970.0, "psia", _PUB)
    hpftp_inlet_psia: float = _p(250.0, "psia", _PUB)
    hpftp_discharge_psia: float = _p(5950.0, "psia", _PUB)
    eta_hpotp: float = _p(0.718, "-", _PUB)
    eta_boost: float = _p(0.758, "-", _PUB)
    eta_hpftp: float = _p(0.75, "-", _PUB)
    head_shutoff_ratio: float = _p(
        1.25, "-", _EST + ": shutoff head / design head, typical of high-speed centrifugal pumps"
    )
    eta_curvature: float = _p(0.6, "-", _EST + ": efficiency fall-off with flow coefficient")
    # --- fuel circuit -------------------------------------------------------------
    fuel_manifold_psia: float = _p(
        5350.0, "psia", _EST + ": preburner fuel-injector supply, between 5,950 and 4,812"
    )
    cool_nozzle_share: float = _p(
        0.6, "-", _EST + ": share of coolant-circuit conductance not through the CCV"
    )
    # --- rotors and volumes ---------------------------------------------------------
    j_hpftp_kgm2: float = _p(0.35, "kg m^2", _EST + ": rotor mass ~90 kg at ~0.09 m radius")
    j_hpotp_kgm2: float = _p(0.45, "kg m^2", _EST + ": rotor mass ~110 kg at ~0.09 m radius")
    v_fpb_m3: float = _p(0.030, "m^3", _EST + ": FPB and HPFT inlet")
    v_opb_m3: float = _p(0.015, "m^3", _EST + ": OPB and HPOT inlet")
    v_hgm_m3: float = _p(0.080, "m^3", _EST + ": hot-gas manifold and turbine exits")
    v_mcc_m3: float = _p(0.060, "m^3", _EST + ": chamber to throat, L* ~ 1.1 m")
    # --- valves and actuators -------------------------------------------------------
    opov_design_deg: float = _p(
        48.7, "deg", "calibration: paper severities 45-50 deg bind on the paper profile"
    )
    fpov_design_deg: float = _p(
        56.5, "deg", "calibration: paper severities 53-59.5 deg bind on the paper profile"
    )
    valve_exponent: float = _p(2.0, "-", _EST + ": flow area ~ angle^k near the operating range")
    valve_max_deg: float = _p(90.0, "deg", _EST + ": full travel of a quarter-turn ball valve")
    actuator_tau_s: float = _p(0.03, "s", _EST + ": hydraulic servoactuator bandwidth ~5 Hz")
    actuator_rate_deg_s: float = _p(200.0, "deg/s", _EST + ": actuator slew limit")
    ccv_tau_s: float = _p(0.05, "s", _EST)
    ccv_rate_per_s: float = _p(2.0, "1/s", _EST + ": full travel in 0.5 s")
    ccv_min_open: float = _p(
        0.7, "-", _PUB + ": CCV partly open near 67%, fully open at 100% and above"
    )
    ccv_power_lo_pct: float = _p(67.0, "% RPL", _PUB)
    ccv_power_hi_pct: float = _p(100.0, "% RPL", _PUB)
    # --- boundary -------------------------------------------------------------------
    ambient_psia: float = _p(14.7, "psia", "sea-level ambient, for leaks")

    def __post_init__(self) -> None:
        for f in fields(self):
            value = check_finite(f"EngineParameters.{f.name}", getattr(self, f.name))
            if f.name != "ambient_psia" and value <= 0.0:
                raise ConfigError(f"EngineParameters.{f.name} must be > 0; got {describe(value)}")
        if self.head_shutoff_ratio <= 1.0:
            raise ConfigError(
                f"EngineParameters.head_shutoff_ratio must be > 1; got "
                f"{describe(self.head_shutoff_ratio)}"
            )
        for name in ("cool_nozzle_share", "ccv_min_open"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ConfigError(f"EngineParameters.{name} must be in (0, 1]; got {describe(v)}")
        if not self.ccv_power_lo_pct < self.ccv_power_hi_pct:
            raise ConfigError(
                "EngineParameters.ccv_power_lo_pct must be < ccv_power_hi_pct; got "
                f"{self.ccv_power_lo_pct!r} and {self.ccv_power_hi_pct!r}"
            )
        order = (
            self.hpotp_inlet_psia
            < self.pc_design_psia
            < self.hpotp_discharge_psia
            < self.boost_discharge_psia
            and self.hpftp_inlet_psia < self.fuel_manifold_psia < self.hpftp_discharge_psia
            and max(self.p_fpb_design_psia, self.p_opb_design_psia) < self.fuel_manifold_psia
            and max(self.p_fpb_design_psia, self.p_opb_design_psia) < self.boost_discharge_psia
        )
        if not order:
            raise ConfigError(
                "EngineParameters design pressures must be ordered so that every flow runs "
                "downhill: pump inlets < chamber < HPOTP discharge < boost discharge, and "
                "preburners < fuel manifold < HPFTP discharge"
            )

    def to_dict(self) -> dict[str, float]:
        """The parameters as a plain ``{name: value}`` dictionary."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def parameter_table() -> list[dict[str, Any]]:
    """Every parameter with its default value, unit and source (for docs and reports)."""
    return [
        {
            "name": f.name,
            "value": f.default,
            "unit": f.metadata["unit"],
            "source": f.metadata["source"],
        }
        for f in fields(EngineParameters)
    ]


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate`: the coefficient vector and the design-point numbers.

    Attributes
    ----------
    coef
        Float64 vector indexed by the ``C_*`` constants of ``layout``.
    design_state
        The design-point state vector (an exact steady state of the model).
    design
        Derived design-point figures (flows, efficiencies, powers) for reports.
    """

    coef: np.ndarray
    design_state: np.ndarray
    design: dict[str, float]


def calibrate(
    params: EngineParameters | None = None, table: ThermoTable | None = None
) -> Calibration:
    """Derive the model coefficients so that the design point is an exact steady state.

    Steps (SI units; see docs/engine.md):

    1. Flows: total flow and mixture ratio give fuel and oxidizer flow; the main pump
       delivers the published 1,122 lb/s, of which the excess over the engine's
       oxidizer is the LPOTP turbine drive, recirculated to the HPOTP inlet.
    2. The preburner fuel split follows from the boost flow and the two preburner
       mixture ratios once the fuel bypass to the chamber is known; the bypass is set so
       that the two turbines have the same design efficiency
       :math:`\\eta_t = P_p / (\\dot m_t \\Delta h_s)` (turbine power equals pump power).
    3. Every orifice area from its design flow and pressure drop,
       :math:`C_dA = \\dot m/\\sqrt{2\\rho\\Delta p}`; Stodola constants from the
       turbine flows; the throat area from :math:`A_t = \\dot m\\,c^*/p_c`.
    """
    p = params if params is not None else EngineParameters()
    tab = table if table is not None else load_thermo_table()
    return _calibrate_cached(p, tab)


@lru_cache(maxsize=16)
def _calibrate_cached(p: EngineParameters, tab: ThermoTable) -> Calibration:
    psi, lb = L.PSI, L.LB
    props = tab.propellants
    rho_o = float(props["pumps"]["hpotp_boost"]["rho_out"])
    rho_f = float(props["pumps"]["hpftp"]["rho_out"])
    rhoeff_om = float(props["pumps"]["hpotp_main"]["rho_eff"])
    rhoeff_ob = float(props["pumps"]["hpotp_boost"]["rho_eff"])
    rhoeff_f = float(props["pumps"]["hpftp"]["rho_eff"])

    p_c = p.pc_design_psia * psi
    p_oi, p_od, p_bd = (
        p.hpotp_inlet_psia * psi,
        p.hpotp_discharge_psia * psi,
        p.boost_discharge_psia * psi,
    )
    p_fi, p_fd, p_fm = (
        p.hpftp_inlet_psia * psi,
        p.hpftp_discharge_psia * psi,
        p.fuel_manifold_psia * psi,
    )
    p_fpb, p_opb = p.p_fpb_design_psia * psi, p.p_opb_design_psia * psi
    p_hgm = 0.5 * (p_fpb / p.pr_hpft + p_opb / p.pr_hpot)
    w_f = p.s_hpft_design_rpm / L.RPM
    w_o = p.s_hpot_design_rpm / L.RPM

    m_tot = p.flow_total_design_lbs * lb
    m_fu = m_tot / (1.0 + p.mr_design)
    m_ox = m_tot - m_fu
    m_b = p.boost_flow_lbs * lb
    m_om = p.hpotp_flow_lbs * lb
    m_mov = m_ox - m_b
    m_rec = m_om - m_ox
    if m_mov <= 0.0 or m_rec < 0.0:
        raise ConfigError(
            "EngineParameters flows are inconsistent: need boost flow < engine oxidizer flow "
            f"< HPOTP flow; got boost {m_b / lb:.1f}, oxidizer {m_ox / lb:.1f}, HPOTP "
            f"{m_om / lb:.1f} lb/s"
        )

    mrf, mro = p.mr_fpb_design, p.mr_opb_design
    gf = tab.gas(mrf, p_fpb)
    go = tab.gas(mro, p_opb)
    t_f, r_f, g_f, cp_f = float(gf.t_k), float(gf.r), float(gf.gamma), float(gf.cp)
    t_o, r_o, g_o, cp_o = float(go.t_k), float(go.r), float(go.gamma), float(go.cp)

    pw_pf = m_fu * (p_fd - p_fi) / (rhoeff_f * p.eta_hpftp)
    pw_po = m_om * (p_od - p_oi) / (rhoeff_om * p.eta_hpotp) + m_b * (p_bd - p_od) / (
        rhoeff_ob * p.eta_boost
    )
    dhs_f = cp_f * t_f * (1.0 - (p_hgm / p_fpb) ** ((g_f - 1.0) / g_f))
    dhs_o = cp_o * t_o * (1.0 - (p_hgm / p_opb) ** ((g_o - 1.0) / g_o))

    def split(s: float) -> tuple[float, float]:
        f_fpb = (m_b - mro * s) / (mrf - mro)
        return f_fpb, s - f_fpb

    def eff_gap(s: float) -> float:
        f_fpb, f_opb = split(s)
        return pw_pf / (f_fpb * (1 + mrf) * dhs_f) - pw_po / (f_opb * (1 + mro) * dhs_o)

    # admissible fuel to the preburners: f_opb >= 0 needs s >= m_b / mrf, and
    # f_fpb >= 0 needs s <= m_b / mro; the fuel pump flow caps it too
    lo = m_b / mrf * (1 + 1e-6)
    hi = min(m_fu, m_b / mro) * (1 - 1e-9)
    if not (lo < hi and eff_gap(lo) * eff_gap(hi) < 0):
        raise ConfigError(
            "EngineParameters: no preburner fuel split gives equal turbine efficiencies; "
            "check the preburner mixture ratios, boost flow and turbine pressure ratios"
        )
    s_pb = brentq(eff_gap, lo, hi, xtol=1e-12 * m_fu)
    f_fpb, f_opb = split(s_pb)
    f_mcc = m_fu - s_pb
    ox_fpb, ox_opb = mrf * f_fpb, mro * f_opb
    m_tf, m_to = f_fpb + ox_fpb, f_opb + ox_opb
    eta_tf = pw_pf / (m_tf * dhs_f)
    eta_to = pw_po / (m_to * dhs_o)
    if not (0.2 < eta_tf < 0.95):
        raise ConfigError(
            f"EngineParameters give an implausible turbine efficiency {eta_tf:.3f} "
            "(expected 0.2-0.95)"
        )

    c = np.zeros(L.N_COEF)
    c[L.C_P_OI], c[L.C_P_FI], c[L.C_P_AMB] = p_oi, p_fi, p.ambient_psia * psi
    c[L.C_RHO_O], c[L.C_RHO_F] = rho_o, rho_f
    c[L.C_RHOEFF_OM], c[L.C_RHOEFF_OB], c[L.C_RHOEFF_F] = rhoeff_om, rhoeff_ob, rhoeff_f
    c[L.C_OM_W], c[L.C_OM_M], c[L.C_OM_DP], c[L.C_OM_ETA] = w_o, m_om, p_od - p_oi, p.eta_hpotp
    c[L.C_OB_W], c[L.C_OB_M], c[L.C_OB_DP], c[L.C_OB_ETA] = w_o, m_b, p_bd - p_od, p.eta_boost
    c[L.C_F_W], c[L.C_F_M], c[L.C_F_DP], c[L.C_F_ETA] = w_f, m_fu, p_fd - p_fi, p.eta_hpftp
    c[L.C_HEAD_A0] = p.head_shutoff_ratio
    c[L.C_ETA_CURV] = p.eta_curvature
    dreg = 1000.0  # Pa; orifice regularisation, 1e-6 of typical drops
    c[L.C_DP_REG] = dreg

    def cda(m: float, rho: float, dp: float) -> float:
        # invert the regularised orifice law exactly
        v, _ = sqrt_reg(dp, dreg)
        return m / (math.sqrt(2.0 * rho) * v)

    c[L.C_A_MOV] = cda(m_mov, rho_o, p_od - p_c)
    c[L.C_A_REC] = cda(m_rec, rho_o, p_od - p_oi)
    c[L.C_A_OPOV] = cda(ox_opb, rho_o, p_bd - p_opb)
    c[L.C_A_FPOV] = cda(ox_fpb, rho_o, p_bd - p_fpb)
    c[L.C_TH_OPOV_D] = p.opov_design_deg
    c[L.C_TH_FPOV_D] = p.fpov_design_deg
    c[L.C_VALVE_K] = p.valve_exponent
    c[L.C_OPOV_K_X] = c[L.C_FPOV_K_X] = 1.0
    c[L.C_OPOV_SLEW] = c[L.C_FPOV_SLEW] = math.inf
    c[L.C_A_COOL] = m_fu / math.sqrt(2.0 * rho_f * (p_fd - p_fm))  # not regularised in the kernel
    c[L.C_COOL_NOZ] = p.cool_nozzle_share
    c[L.C_A_FFPB] = cda(f_fpb, rho_f, p_fm - p_fpb)
    c[L.C_A_FOPB] = cda(f_opb, rho_f, p_fm - p_opb)
    c[L.C_A_FMCC] = cda(f_mcc, rho_f, p_fm - p_c)
    c[L.C_A_LEAK_F] = cda(m_fu, rho_f, p_fd - c[L.C_P_AMB])
    c[L.C_A_LEAK_O] = cda(m_om, rho_o, p_od - c[L.C_P_AMB])

    # turbines: Stodola constants with the kernel's own (regularised) law
    def stodola(m: float, p_in: float, r_gas: float, t_in: float) -> float:
        v, _ = sqrt_reg(1.0 - (p_hgm / p_in) ** 2, 1e-4)
        return m * math.sqrt(r_gas * t_in) / (p_in * v)

    c[L.C_KT_F] = stodola(m_tf, p_fpb, r_f, t_f)
    c[L.C_KT_O] = stodola(m_to, p_opb, r_o, t_o)
    c[L.C_ETAT_F], c[L.C_ETAT_O] = eta_tf, eta_to
    c[L.C_TF_W], c[L.C_TO_W] = w_f, w_o
    c[L.C_TF_C0] = math.sqrt(2.0 * dhs_f)
    c[L.C_TO_C0] = math.sqrt(2.0 * dhs_o)
    _, pw_tf, tout_f = turbine(
        p_fpb, p_hgm, t_f, r_f, g_f, cp_f, w_f, c[L.C_KT_F], eta_tf, w_f, c[L.C_TF_C0], 0.0
    )
    _, pw_to, tout_o = turbine(
        p_opb, p_hgm, t_o, r_o, g_o, cp_o, w_o, c[L.C_KT_O], eta_to, w_o, c[L.C_TO_C0], 0.0
    )
    cpm = (m_tf * cp_f + m_to * cp_o) / (m_tf + m_to)
    rm = (m_tf * r_f + m_to * r_o) / (m_tf + m_to)
    t_hgm = (m_tf * cp_f * tout_f + m_to * cp_o * tout_o) / ((m_tf + m_to) * cpm)
    rho_hg = p_hgm / (rm * t_hgm)
    c[L.C_A_HG] = cda(m_tf + m_to, rho_hg, p_hgm - p_c)

    c[L.C_J_F], c[L.C_J_O] = p.j_hpftp_kgm2, p.j_hpotp_kgm2
    c[L.C_V_FPB], c[L.C_V_OPB] = p.v_fpb_m3, p.v_opb_m3
    c[L.C_V_HGM], c[L.C_V_MCC] = p.v_hgm_m3, p.v_mcc_m3
    cstar = float(tab.gas(p.mr_design, p_c).cstar)
    c[L.C_A_THROAT] = m_tot * cstar / p_c
    c[L.C_ACT_TAU], c[L.C_ACT_RATE] = p.actuator_tau_s, p.actuator_rate_deg_s
    c[L.C_CCV_TAU], c[L.C_CCV_RATE] = p.ccv_tau_s, p.ccv_rate_per_s
    c[L.C_CCV_MIN] = p.ccv_min_open
    c[L.C_CCV_P_LO], c[L.C_CCV_P_HI] = p.ccv_power_lo_pct / 100.0, p.ccv_power_hi_pct / 100.0
    c[L.C_PC_RPL] = p_c / (p.power_design_pct / 100.0)
    c[L.C_VALVE_MAX] = p.valve_max_deg

    ccv_design = (
        1.0
        if p.power_design_pct >= p.ccv_power_hi_pct
        else (
            p.ccv_min_open
            + (1.0 - p.ccv_min_open)
            * (p.power_design_pct - p.ccv_power_lo_pct)
            / (p.ccv_power_hi_pct - p.ccv_power_lo_pct)
        )
    )
    if ccv_design < 1.0:
        raise ConfigError(
            "EngineParameters.power_design_pct must be at or above ccv_power_hi_pct, since the "
            "design point is calibrated with the CCV fully open"
        )
    x = np.zeros(L.N_STATE)
    x[L.X_WF], x[L.X_WO] = w_f, w_o
    x[L.X_PFPB], x[L.X_POPB], x[L.X_PHGM], x[L.X_PC] = p_fpb, p_opb, p_hgm, p_c
    x[L.X_OPOV], x[L.X_FPOV], x[L.X_CCV] = p.opov_design_deg, p.fpov_design_deg, 1.0
    design = {
        "fuel_flow_lbs": m_fu / lb,
        "ox_flow_lbs": m_ox / lb,
        "recirculation_lbs": m_rec / lb,
        "fpb_fuel_lbs": f_fpb / lb,
        "opb_fuel_lbs": f_opb / lb,
        "mcc_fuel_bypass_lbs": f_mcc / lb,
        "fpb_ox_lbs": ox_fpb / lb,
        "opb_ox_lbs": ox_opb / lb,
        "eta_hpft": eta_tf,
        "eta_hpot": eta_to,
        "power_hpft_hp": pw_tf / L.HP,
        "power_hpot_hp": pw_to / L.HP,
        "p_hgm_psia": p_hgm / psi,
        "t_hgm_k": t_hgm,
        "t_fpb_k": t_f,
        "t_opb_k": t_o,
        "cstar_m_s": cstar,
        "throat_area_m2": c[L.C_A_THROAT],
    }
    return Calibration(coef=c, design_state=x, design=design)
