r"""State equations of the SSME powerhead, compiled with numba.

The state (see :mod:`ssme_detect.engine.layout`) holds the two shaft speeds, four gas
pressures and three valve positions. With the liquid side quasi-static
(:mod:`ssme_detect.engine.network`), the equations are:

Rotors (turbine torque minus pump torque, over inertia):

.. math::
    J_f\,\dot\omega_f = \frac{P_{t,f} - P_{p,f}}{\omega_f},\qquad
    J_o\,\dot\omega_o = \frac{P_{t,o} - P_{p,om} - P_{p,ob}}{\omega_o}

Gas volumes (preburners, hot-gas manifold, main chamber) fill and empty adiabatically,
the gas entering at the volume's temperature:

.. math::  \dot p = \frac{\gamma R T}{V}\,(\dot m_\mathrm{in} - \dot m_\mathrm{out})

with :math:`T, R, \gamma, c_p` from the equilibrium table at the volume's local mixture
ratio (oxidizer over fuel entering it) and pressure. The turbines exhaust into the
hot-gas manifold (their exit gases mixed at constant :math:`c_p`), which feeds the main
chamber through the hot-gas injector; the chamber also receives the main oxidizer and
the fuel bypass, and empties through the choked throat:

.. math::  \dot m_\mathrm{noz} = \frac{p_c A_t}{c^*(MR_c, p_c)} .

Valves: OPOV and FPOV follow their (possibly faulted) commands through rate-limited
first-order actuators (:func:`~ssme_detect.engine.components.servo_rate`; each valve's
servo may carry imperfections, none by default: an added time constant
``C_*POV_TAU_X``, a lower slew rate ``C_*POV_SLEW``, play ``C_*POV_PLAY``, and a
flow-characteristic exponent factor ``C_*POV_K_X``); the CCV follows its mainstage
schedule (fully open at and above ``C_CCV_P_HI`` of rated power level, ``C_CCV_MIN`` open
at and below ``C_CCV_P_LO``) through a rate-limited first-order actuator. The controller
schedules it on the *commanded* power and hands the engine that demand (``ccv_dem``);
a NaN demand schedules it on the engine's own chamber pressure instead (0.3's engine,
and an open-loop command history that gives no CCV demand).

Faults act inside these equations: a stuck valve cannot be commanded above its
severity, a frozen valve stops moving, a drifting valve's command drifts, a turbine
loses efficiency, and a leak opens an orifice from a pump discharge to ambient.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ssme_detect.engine import layout as L
from ssme_detect.engine.components import actuator_rate, pump_power, servo_rate, turbine, valve_area
from ssme_detect.engine.network import solve_fuel, solve_ox
from ssme_detect.engine.thermo import lookup

__all__ = ["CCV_CORNER", "N_WORK", "ccv_schedule", "effective_commands", "rhs"]

N_WORK = 21
CCV_CORNER = 0.02  # width of the rounded corners of the CCV schedule [fraction of RPL]

_T = 0
_R = 1
_G = 2
_CP = 3
_CS = 4


@njit(cache=True)
def effective_commands(
    t: float, t_sw: float, cmd_o: float, cmd_f: float, fault: np.ndarray
) -> tuple[float, float]:
    """Valve commands after drift and stuck-valve faults, clipped to the valve travel."""
    if t_sw >= fault[L.F_OPOV_DRIFT_T]:
        cmd_o += fault[L.F_OPOV_DRIFT] * max(t - fault[L.F_OPOV_DRIFT_T], 0.0)
    if t_sw >= fault[L.F_FPOV_DRIFT_T]:
        cmd_f += fault[L.F_FPOV_DRIFT] * max(t - fault[L.F_FPOV_DRIFT_T], 0.0)
    if t_sw >= fault[L.F_OPOV_STUCK_T] and cmd_o > fault[L.F_OPOV_STUCK]:
        cmd_o = fault[L.F_OPOV_STUCK]
    if t_sw >= fault[L.F_FPOV_STUCK_T] and cmd_f > fault[L.F_FPOV_STUCK]:
        cmd_f = fault[L.F_FPOV_STUCK]
    return cmd_o, cmd_f


@njit(cache=True)
def ccv_schedule(p_c: float, c: np.ndarray) -> float:
    """CCV open fraction scheduled on chamber pressure, with rounded corners.

    ``C_CCV_MIN`` open at and below ``C_CCV_P_LO`` (fraction of rated Pc), fully open at
    and above ``C_CCV_P_HI``, linear between, the two corners rounded by parabolas over
    ``CCV_CORNER`` of rated power so the schedule is continuously differentiable (a kink
    at exactly 100% power, where the paper profile starts, would stall implicit solvers).
    """
    power = p_c / c[L.C_PC_RPL]
    lo = c[L.C_CCV_P_LO]
    hi = c[L.C_CCV_P_HI]
    m0 = c[L.C_CCV_MIN]
    w = CCV_CORNER
    k = (1.0 - m0) / (hi - lo - w)
    if power >= hi:
        return 1.0
    if power <= lo:
        return m0
    if power < lo + w:
        return m0 + 0.5 * k * (power - lo) ** 2 / w
    if power > hi - w:
        return 1.0 - 0.5 * k * (hi - power) ** 2 / w
    return m0 + k * (power - lo) - 0.5 * k * w


@njit(cache=True)
def rhs(
    x: np.ndarray,
    t: float,
    t_sw: float,
    cmd_o: float,
    cmd_f: float,
    ccv_dem: float,
    c: np.ndarray,
    fault: np.ndarray,
    props: np.ndarray,
    tg: np.ndarray,
    scratch: np.ndarray,
    wk: np.ndarray,
    xdot: np.ndarray,
    aux: np.ndarray,
    want_aux: bool,
) -> int:
    """Evaluate the state derivative ``xdot`` (and, if ``want_aux``, the outputs ``aux``).

    ``ccv_dem`` is the CCV position the controller demands (fraction open), or NaN for
    the schedule on the chamber pressure :math:`p_c` (:func:`ccv_schedule`).

    ``t`` is the time of the evaluation (drift ramps use it) and ``t_sw`` the time at
    which faults are switched on (``t >= onset``); the integrator holds ``t_sw`` at the
    middle of each step, so a fault switches at a step boundary and an onset on a
    boundary acts from that step exactly, whatever the rounding of the stage times.
    ``scratch`` carries the warm start of the liquid network between calls and ``wk``
    is a work array of at least ``N_WORK`` floats. Returns 0 on success, 1 if the
    liquid network did not converge.
    """
    w_f = max(x[L.X_WF], 1.0)
    w_o = max(x[L.X_WO], 1.0)
    p_fpb = x[L.X_PFPB]
    p_opb = x[L.X_POPB]
    p_hgm = x[L.X_PHGM]
    p_c = x[L.X_PC]
    th_o = x[L.X_OPOV]
    th_f = x[L.X_FPOV]
    ccv = x[L.X_CCV]

    a_o = valve_area(th_o, c[L.C_A_OPOV], c[L.C_TH_OPOV_D], c[L.C_VALVE_K] * c[L.C_OPOV_K_X])
    a_f = valve_area(th_f, c[L.C_A_FPOV], c[L.C_TH_FPOV_D], c[L.C_VALVE_K] * c[L.C_FPOV_K_X])
    leak_o = c[L.C_A_LEAK_O] * fault[L.F_OX_LEAK] if t_sw >= fault[L.F_OX_LEAK_T] else 0.0
    leak_f = c[L.C_A_LEAK_F] * fault[L.F_FUEL_LEAK] if t_sw >= fault[L.F_FUEL_LEAK_T] else 0.0
    loss_f = fault[L.F_HPFT_EFF] if t_sw >= fault[L.F_HPFT_EFF_T] else 0.0
    loss_o = fault[L.F_HPOT_EFF] if t_sw >= fault[L.F_HPOT_EFF_T] else 0.0

    ox = wk[0:9]
    fu = wk[9:16]
    ok1 = solve_ox(c, w_o, p_c, p_opb, p_fpb, a_o, a_f, leak_o, scratch, ox)
    ok2 = solve_fuel(c, w_f, p_fpb, p_opb, p_c, ccv, leak_f, scratch, fu)
    p_od, p_bd, m_om, m_mov, m_rec, m_lo, m_ob, m_op, m_fp = (
        ox[0],
        ox[1],
        ox[2],
        ox[3],
        ox[4],
        ox[5],
        ox[6],
        ox[7],
        ox[8],
    )
    p_fd, m_pf, m_lf, f_fpb, f_opb, f_mcc = fu[0], fu[2], fu[3], fu[4], fu[5], fu[6]

    g = wk[16:21]
    # fuel preburner and HPFT
    mr_fpb = m_fp / max(f_fpb, 1e-6)
    lookup(props, tg[0], tg[1], int(tg[2]), tg[3], tg[4], int(tg[5]), mr_fpb, p_fpb, g)
    t_fpb, r_fpb, g_fpb, cp_fpb = g[_T], g[_R], g[_G], g[_CP]
    m_tf, pw_tf, tout_f = turbine(
        p_fpb,
        p_hgm,
        t_fpb,
        r_fpb,
        g_fpb,
        cp_fpb,
        w_f,
        c[L.C_KT_F],
        c[L.C_ETAT_F],
        c[L.C_TF_W],
        c[L.C_TF_C0],
        loss_f,
    )
    # oxidizer preburner and HPOT
    mr_opb = m_op / max(f_opb, 1e-6)
    lookup(props, tg[0], tg[1], int(tg[2]), tg[3], tg[4], int(tg[5]), mr_opb, p_opb, g)
    t_opb, r_opb, g_opb, cp_opb = g[_T], g[_R], g[_G], g[_CP]
    m_to, pw_to, tout_o = turbine(
        p_opb,
        p_hgm,
        t_opb,
        r_opb,
        g_opb,
        cp_opb,
        w_o,
        c[L.C_KT_O],
        c[L.C_ETAT_O],
        c[L.C_TO_W],
        c[L.C_TO_C0],
        loss_o,
    )
    # hot-gas manifold: the two exhausts mixed at constant cp
    m_hin = m_tf + m_to
    mf = max(m_tf, 1e-9)
    mo = max(m_to, 1e-9)
    cpm = (mf * cp_fpb + mo * cp_opb) / (mf + mo)
    rm = (mf * r_fpb + mo * r_opb) / (mf + mo)
    t_hgm = (mf * cp_fpb * tout_f + mo * cp_opb * tout_o) / ((mf + mo) * cpm)
    g_hgm = cpm / (cpm - rm)
    y_ox_f = mr_fpb / (1.0 + mr_fpb)
    y_ox_o = mr_opb / (1.0 + mr_opb)
    y_ox_h = (mf * y_ox_f + mo * y_ox_o) / (mf + mo)
    rho_hg = p_hgm / (rm * t_hgm)
    dp_h = p_hgm - p_c
    m_hg = c[L.C_A_HG] * math.sqrt(2.0 * rho_hg) * dp_h / (dp_h * dp_h + c[L.C_DP_REG] ** 2) ** 0.25
    # main chamber
    ox_in = m_hg * y_ox_h + m_mov
    fu_in = m_hg * (1.0 - y_ox_h) + f_mcc
    mr_c = ox_in / max(fu_in, 1e-6)
    lookup(props, tg[0], tg[1], int(tg[2]), tg[3], tg[4], int(tg[5]), mr_c, p_c, g)
    t_c, r_c, g_c, cs_c = g[_T], g[_R], g[_G], g[_CS]
    m_noz = p_c * c[L.C_A_THROAT] / cs_c

    # pumps
    pw_pf = pump_power(
        m_pf,
        p_fd - c[L.C_P_FI],
        w_f,
        c[L.C_RHOEFF_F],
        c[L.C_F_ETA],
        c[L.C_F_M],
        c[L.C_F_W],
        c[L.C_ETA_CURV],
    )
    pw_om = pump_power(
        m_om,
        p_od - c[L.C_P_OI],
        w_o,
        c[L.C_RHOEFF_OM],
        c[L.C_OM_ETA],
        c[L.C_OM_M],
        c[L.C_OM_W],
        c[L.C_ETA_CURV],
    )
    pw_ob = pump_power(
        m_ob,
        p_bd - p_od,
        w_o,
        c[L.C_RHOEFF_OB],
        c[L.C_OB_ETA],
        c[L.C_OB_M],
        c[L.C_OB_W],
        c[L.C_ETA_CURV],
    )

    xdot[L.X_WF] = (pw_tf - pw_pf) / (c[L.C_J_F] * w_f)
    xdot[L.X_WO] = (pw_to - pw_om - pw_ob) / (c[L.C_J_O] * w_o)
    xdot[L.X_PFPB] = g_fpb * r_fpb * t_fpb / c[L.C_V_FPB] * (m_fp + f_fpb - m_tf)
    xdot[L.X_POPB] = g_opb * r_opb * t_opb / c[L.C_V_OPB] * (m_op + f_opb - m_to)
    xdot[L.X_PHGM] = g_hgm * rm * t_hgm / c[L.C_V_HGM] * (m_hin - m_hg)
    xdot[L.X_PC] = g_c * r_c * t_c / c[L.C_V_MCC] * (ox_in + fu_in - m_noz)

    ce_o, ce_f = effective_commands(t, t_sw, cmd_o, cmd_f, fault)
    vmax = c[L.C_VALVE_MAX]
    ce_o = min(max(ce_o, 0.0), vmax)
    ce_f = min(max(ce_f, 0.0), vmax)
    tau = c[L.C_ACT_TAU]
    rate = c[L.C_ACT_RATE]
    xdot[L.X_OPOV] = (
        0.0
        if t_sw >= fault[L.F_OPOV_FROZEN_T]
        else servo_rate(ce_o, th_o, tau + c[L.C_OPOV_TAU_X], min(rate, c[L.C_OPOV_SLEW]),
                        c[L.C_OPOV_PLAY])
    )  # fmt: skip
    xdot[L.X_FPOV] = (
        0.0
        if t_sw >= fault[L.F_FPOV_FROZEN_T]
        else servo_rate(ce_f, th_f, tau + c[L.C_FPOV_TAU_X], min(rate, c[L.C_FPOV_SLEW]),
                        c[L.C_FPOV_PLAY])
    )  # fmt: skip
    ccv_target = ccv_schedule(p_c, c) if math.isnan(ccv_dem) else ccv_dem
    xdot[L.X_CCV] = actuator_rate(ccv_target, ccv, c[L.C_CCV_TAU], c[L.C_CCV_RATE])

    if want_aux:
        ox_tot = m_mov + m_op + m_fp
        fu_tot = f_fpb + f_opb + f_mcc
        aux[L.A_PC] = p_c / L.PSI
        aux[L.A_MR] = ox_tot / max(fu_tot, 1e-6)
        aux[L.A_SF] = x[L.X_WF] * L.RPM
        aux[L.A_SO] = x[L.X_WO] * L.RPM
        aux[L.A_PFPB] = p_fpb / L.PSI
        aux[L.A_POPB] = p_opb / L.PSI
        aux[L.A_TFPB] = t_fpb
        aux[L.A_TOPB] = t_opb
        aux[L.A_PHGM] = p_hgm / L.PSI
        aux[L.A_TMCC] = t_c
        aux[L.A_MRFPB] = mr_fpb
        aux[L.A_MROPB] = mr_opb
        aux[L.A_FOX] = ox_tot / L.LB
        aux[L.A_FFUEL] = fu_tot / L.LB
        aux[L.A_FTOT] = (ox_tot + fu_tot) / L.LB
        aux[L.A_FFPOV] = m_fp / L.LB
        aux[L.A_FOPOV] = m_op / L.LB
        aux[L.A_POD] = p_od / L.PSI
        aux[L.A_PBD] = p_bd / L.PSI
        aux[L.A_PFD] = p_fd / L.PSI
        aux[L.A_PWTF] = pw_tf / L.HP
        aux[L.A_PWTO] = pw_to / L.HP
        aux[L.A_PWPF] = pw_pf / L.HP
        aux[L.A_PWPO] = (pw_om + pw_ob) / L.HP
        aux[L.A_OPOV] = th_o
        aux[L.A_FPOV] = th_f
        aux[L.A_CCV] = ccv
        aux[L.A_LEAK] = (m_lo + m_lf) / L.LB
        aux[L.A_FTF] = m_tf / L.LB
        aux[L.A_FTO] = m_to / L.LB
        aux[L.A_FHG] = m_hg / L.LB
        aux[L.A_FNOZ] = m_noz / L.LB
        aux[L.A_FFFPB] = f_fpb / L.LB
        aux[L.A_FFOPB] = f_opb / L.LB
        aux[L.A_FFMCC] = f_mcc / L.LB
        aux[L.A_FMOV] = m_mov / L.LB
        aux[L.A_FOM] = m_om / L.LB
        aux[L.A_FOB] = m_ob / L.LB
        aux[L.A_FREC] = m_rec / L.LB
        aux[L.A_FFP] = m_pf / L.LB
        aux[L.A_PFM] = fu[1] / L.PSI
    if ok1 and ok2:
        return 0
    return 1
