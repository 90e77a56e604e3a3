r"""The quasi-static liquid network of the engine, solved by Newton's method.

Liquid lines and pump volutes respond in about a millisecond, thirty times faster than
the 0.04 s sample, so their flows are treated as quasi-static: at every evaluation of
the state equations the pump discharge pressures are those that balance mass at each
junction, given the shaft speeds, the valve areas and the gas pressures downstream.

Oxidizer side (unknowns: HPOTP main-pump discharge :math:`p_{od}` and preburner boost
pump discharge :math:`p_{bd}`):

.. math::
    \dot m_{om}(\omega_o, p_{od}-p_{oi}) &= \dot m_{mov}(p_{od}-p_c) + \dot m_{rec}(p_{od}-p_{oi})
        + \dot m_{leak,o}(p_{od}) + \dot m_{ob}(\omega_o, p_{bd}-p_{od}) \\
    \dot m_{ob}(\omega_o, p_{bd}-p_{od}) &= \dot m_{opov}(p_{bd}-p_{opb})
        + \dot m_{fpov}(p_{bd}-p_{fpb})

where ``rec`` is the flow tapped to drive the low-pressure oxidizer turbopump, which
returns to the HPOTP inlet. Fuel side (unknown: HPFTP discharge :math:`p_{fd}`): the
pump flow less a leak passes the coolant circuits (MFV, jackets, nozzle in parallel
with the CCV) to the fuel manifold :math:`p_{fm}`, which feeds both preburners and a
bypass to the main chamber:

.. math::
    p_{fm} = p_{fd} - \frac{\dot m_c|\dot m_c|}{2\rho_f (C_dA)_{cool}^2},\quad
    \dot m_c = \dot m_f(\omega_f, p_{fd}-p_{fi}) - \dot m_{leak,f}(p_{fd})
        = \sum_{k\in\{fpb,opb,mcc\}} \dot m_k(p_{fm} - p_k).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ssme_detect.engine import layout as L
from ssme_detect.engine.components import orifice, pump_flow

__all__ = ["solve_fuel", "solve_ox"]

_MAX_IT = 60
_TOL = 1e-12  # relative pressure change at convergence; flows are then re-evaluated


@njit(cache=True)
def solve_ox(
    c: np.ndarray,
    w_o: float,
    p_c: float,
    p_opb: float,
    p_fpb: float,
    a_opov: float,
    a_fpov: float,
    a_leak: float,
    guess: np.ndarray,
    out: np.ndarray,
) -> bool:
    """Solve the oxidizer junctions; write flows into ``out`` and return convergence.

    ``out`` receives: 0 p_od, 1 p_bd, 2 main-pump flow, 3 MOV flow, 4 recirculation,
    5 leak, 6 boost flow, 7 OPOV flow, 8 FPOV flow.
    """
    rho = c[L.C_RHO_O]
    dreg = c[L.C_DP_REG]
    p_oi = c[L.C_P_OI]
    p_od = guess[L.S_POD]
    p_bd = guess[L.S_PBD]
    ok = False
    m_om = m_mov = m_rec = m_lo = m_ob = m_op = m_fp = 0.0
    for _ in range(_MAX_IT + 1):
        m_om, d_om = pump_flow(
            w_o, p_od - p_oi, c[L.C_OM_W], c[L.C_OM_M], c[L.C_OM_DP], c[L.C_HEAD_A0]
        )
        m_mov, d_mov = orifice(c[L.C_A_MOV], rho, p_od - p_c, dreg)
        m_rec, d_rec = orifice(c[L.C_A_REC], rho, p_od - p_oi, dreg)
        m_lo, d_lo = orifice(a_leak, rho, p_od - c[L.C_P_AMB], dreg)
        m_ob, d_ob = pump_flow(
            w_o, p_bd - p_od, c[L.C_OB_W], c[L.C_OB_M], c[L.C_OB_DP], c[L.C_HEAD_A0]
        )
        m_op, d_op = orifice(a_opov, rho, p_bd - p_opb, dreg)
        m_fp, d_fp = orifice(a_fpov, rho, p_bd - p_fpb, dreg)
        if ok:
            break  # flows are now those at the converged pressures
        r1 = m_om - m_mov - m_rec - m_lo - m_ob
        r2 = m_ob - m_op - m_fp
        j11 = d_om - d_mov - d_rec - d_lo + d_ob
        j12 = -d_ob
        j21 = -d_ob
        j22 = d_ob - d_op - d_fp
        det = j11 * j22 - j12 * j21
        if det == 0.0:
            break
        dx1 = -(r1 * j22 - j12 * r2) / det
        dx2 = -(j11 * r2 - j21 * r1) / det
        lim = 0.25 * max(p_od, 1e6)
        if abs(dx1) > lim:
            dx1 = lim if dx1 > 0 else -lim
        lim2 = 0.25 * max(p_bd, 1e6)
        if abs(dx2) > lim2:
            dx2 = lim2 if dx2 > 0 else -lim2
        p_od += dx1
        p_bd += dx2
        if abs(dx1) <= _TOL * abs(p_od) and abs(dx2) <= _TOL * abs(p_bd):
            ok = True
    guess[L.S_POD] = p_od
    guess[L.S_PBD] = p_bd
    out[0] = p_od
    out[1] = p_bd
    out[2] = m_om
    out[3] = m_mov
    out[4] = m_rec
    out[5] = m_lo
    out[6] = m_ob
    out[7] = m_op
    out[8] = m_fp
    return ok


@njit(cache=True)
def solve_fuel(
    c: np.ndarray,
    w_f: float,
    p_fpb: float,
    p_opb: float,
    p_c: float,
    ccv: float,
    a_leak: float,
    guess: np.ndarray,
    out: np.ndarray,
) -> bool:
    """Solve the fuel junction; write flows into ``out`` and return convergence.

    ``out`` receives: 0 p_fd, 1 p_fm, 2 pump flow, 3 leak, 4 FPB fuel, 5 OPB fuel,
    6 MCC bypass fuel.
    """
    rho = c[L.C_RHO_F]
    dreg = c[L.C_DP_REG]
    p_fi = c[L.C_P_FI]
    noz = c[L.C_COOL_NOZ]
    a_cool = c[L.C_A_COOL] * (noz + (1.0 - noz) * ccv)
    k_cool = 1.0 / (2.0 * rho * a_cool * a_cool)
    p_fd = guess[L.S_PFD]
    ok = False
    m_p = m_l = m_1 = m_2 = m_3 = p_fm = 0.0
    for _ in range(_MAX_IT + 1):
        m_p, d_p = pump_flow(w_f, p_fd - p_fi, c[L.C_F_W], c[L.C_F_M], c[L.C_F_DP], c[L.C_HEAD_A0])
        m_l, d_l = orifice(a_leak, rho, p_fd - c[L.C_P_AMB], dreg)
        m_c = m_p - m_l
        d_c = d_p - d_l
        p_fm = p_fd - k_cool * m_c * abs(m_c)
        dfm = 1.0 - 2.0 * k_cool * abs(m_c) * d_c
        m_1, d_1 = orifice(c[L.C_A_FFPB], rho, p_fm - p_fpb, dreg)
        m_2, d_2 = orifice(c[L.C_A_FOPB], rho, p_fm - p_opb, dreg)
        m_3, d_3 = orifice(c[L.C_A_FMCC], rho, p_fm - p_c, dreg)
        if ok:
            break  # flows are now those at the converged pressure
        r = m_c - m_1 - m_2 - m_3
        dr = d_c - (d_1 + d_2 + d_3) * dfm
        if dr == 0.0:
            break
        dx = -r / dr
        lim = 0.25 * max(p_fd, 1e6)
        if abs(dx) > lim:
            dx = lim if dx > 0 else -lim
        p_fd += dx
        if abs(dx) <= _TOL * abs(p_fd):
            ok = True
    guess[L.S_PFD] = p_fd
    out[0] = p_fd
    out[1] = p_fm
    out[2] = m_p
    out[3] = m_l
    out[4] = m_1
    out[5] = m_2
    out[6] = m_3
    return ok
