r"""Fixed-step integration of the engine equations, batched over runs.

The gas volumes make the state equations stiff (the main chamber relaxes in about a
millisecond, the rotors in about a tenth of a second), so an explicit method would need
steps far below the 0.04 s sample. The integrator is the two-stage, L-stable
Rosenbrock method ROS2 of Verwer et al. (1999),

.. math::
    (I - \gamma h J) k_1 &= f(t_n, x_n) \\
    (I - \gamma h J) k_2 &= f(t_n + h, x_n + h k_1) - 2 k_1 \\
    x_{n+1} &= x_n + \tfrac32 h k_1 + \tfrac12 h k_2, \qquad \gamma = 1 + 1/\sqrt2,

which is second order for *any* matrix :math:`J` (a W-method), so the Jacobian,
taken by forward differences, may be reused for ``jac_every`` steps. Commands are held
constant over a control tick (zero-order hold); the tick is a whole number of steps,
and a sample a whole number of ticks.

A closed-loop run computes its commands at each tick from the *sensed* chamber
pressure and mixture ratio with two PI loops and a feed-forward from the trim map
(:class:`~ssme_detect.engine.simulate.ControllerSettings`): the sensed value is the true
one through the sensor's first-order lag (discretised exactly at the tick), plus the
bias, the sensor faults and the noise of that tick (``sense``). Each loop's command is
limited to the valve travel and to an authority about the feed-forward, with
conditional integration at those limits, and tracks the valve's measured position: a
command more than a band beyond the position is held at the band and the integrator
set to match (back-calculation on the actuator's position, so a stuck valve cannot wind
the loop up). The CCV demand is the schedule on the *requested* power. An open-loop run
replays the commands (OPOV, FPOV, CCV demand) it is given. Either way the commands
actually applied are returned, so a closed-loop nominal run can be replayed open-loop
on a faulted engine.

The batch runs in parallel over runs (numba ``prange``); each run is independent, so
the result does not depend on the number of threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ssme_detect.engine import layout as L
from ssme_detect.engine.dynamics import N_WORK, ccv_schedule, rhs

__all__ = ["N_CTRL_HEAD", "STATUS_NETWORK", "STATUS_NONFINITE", "integrate_batch", "pi_step"]

# numba caches this file's kernels keyed on this file alone, with the equations of
# dynamics.py and components.py compiled in: a change there must come with a new
# version here, or a stale cache would run the old equations.
KERNEL_VERSION = 3  # 3: sensed outputs, position tracking, authority, CCV demand
GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
STATUS_NETWORK = 1
STATUS_NONFINITE = 2
# kp_pc, ki_pc, kp_mr, ki_mr, dt, pw0, dpw, n_pw, mr0, dmr, n_mr, band, authority, ccv
N_CTRL_HEAD = 14


@njit(cache=True)
def _lu_factor(a: np.ndarray, piv: np.ndarray) -> bool:
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inv
            f = a[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
    return True


@njit(cache=True)
def _lu_solve(a: np.ndarray, piv: np.ndarray, b: np.ndarray) -> None:
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= a[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]


@njit(cache=True)
def _bilinear(
    tab: np.ndarray,
    base: int,
    x0: float,
    dx: float,
    nx: int,
    y0: float,
    dy: float,
    ny: int,
    x: float,
    y: float,
) -> float:
    fx = (x - x0) / dx
    fy = (y - y0) / dy
    fx = min(max(fx, 0.0), nx - 1.0)
    fy = min(max(fy, 0.0), ny - 1.0)
    i = min(int(fx), nx - 2) if nx > 1 else 0
    j = min(int(fy), ny - 2) if ny > 1 else 0
    ax = fx - i
    ay = fy - j
    i1 = min(i + 1, nx - 1)
    j1 = min(j + 1, ny - 1)
    v00 = tab[base + i * ny + j]
    v01 = tab[base + i * ny + j1]
    v10 = tab[base + i1 * ny + j]
    v11 = tab[base + i1 * ny + j1]
    return (1 - ax) * ((1 - ay) * v00 + ay * v01) + ax * ((1 - ay) * v10 + ay * v11)


@njit(cache=True)
def feedforward(ctrl: np.ndarray, power: float, mr: float) -> tuple[float, float]:
    """Trim valve angles for a (power fraction, MR) request, interpolated in the map."""
    n_pw = int(ctrl[7])
    n_mr = int(ctrl[10])
    o = _bilinear(ctrl, N_CTRL_HEAD, ctrl[5], ctrl[6], n_pw, ctrl[8], ctrl[9], n_mr, power, mr)
    f = _bilinear(
        ctrl, N_CTRL_HEAD + n_pw * n_mr, ctrl[5], ctrl[6], n_pw, ctrl[8], ctrl[9], n_mr, power, mr
    )
    return o, f


@njit(cache=True)
def pi_step(
    ff: float,
    sign: float,
    kp: float,
    ki: float,
    e: float,
    integ: float,
    dt: float,
    pos: float,
    band: float,
    authority: float,
    vmax: float,
) -> tuple[float, float]:
    r"""One tick of a valve loop: the command and the integrator's new state.

    :math:`v = \theta^{ff} + s\,k_p e + s\,k_i (I + e\,\Delta t)` (``sign`` :math:`s`),
    clipped to :math:`[\max(0, \theta^{ff} - A), \min(\theta_{max}, \theta^{ff} + A)]`;
    the integrator advances only when :math:`v` lies inside (conditional integration).
    A command more than the band :math:`b` beyond the measured position :math:`\theta`
    is held at :math:`\theta \pm b`, and :math:`I` set so that the loop's output equals
    it (tracking anti-windup). With :math:`A = b = \infty` this is 0.3's loop exactly.
    """
    i_new = integ + e * dt
    v = ff + sign * kp * e + sign * ki * i_new  # 0.3's order of operations, bit for bit
    lo = max(0.0, ff - authority)
    hi = min(vmax, ff + authority)
    if lo < v < hi:
        integ = i_new
    u = min(max(v, lo), hi)
    target = u
    if u > pos + band:
        target = pos + band
    elif u < pos - band:
        target = pos - band
    if target != u:
        u = target
        if ki > 0.0:
            integ = (sign * (u - ff) - kp * e) / ki
    return u, integ


@njit(cache=True)
def _run_one(
    r: int,
    x0: np.ndarray,
    cmds: np.ndarray,
    refs: np.ndarray,
    integ0: np.ndarray,
    closed: bool,
    ctrl: np.ndarray,
    sense: np.ndarray,
    lag_a: np.ndarray,
    c: np.ndarray,
    faults: np.ndarray,
    props: np.ndarray,
    tg: np.ndarray,
    h: float,
    n_sub: int,
    ticks_per_sample: int,
    jac_every: int,
    scale: np.ndarray,
    out_x: np.ndarray,
    out_aux: np.ndarray,
    out_sense: np.ndarray,
    status: np.ndarray,
) -> None:
    n = L.N_STATE
    x = x0[r].copy()
    fault = faults[r]
    scratch = np.empty(L.N_SCRATCH)
    scratch[L.S_POD] = c[L.C_OM_DP] + c[L.C_P_OI]
    scratch[L.S_PBD] = scratch[L.S_POD] + c[L.C_OB_DP]
    scratch[L.S_PFD] = c[L.C_F_DP] + c[L.C_P_FI]
    wk = np.empty(N_WORK)
    aux = np.empty(L.N_AUX)
    f0 = np.empty(n)
    f1 = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    xs = np.empty(n)
    fs = np.empty(n)
    jac = np.empty((n, n))
    w = np.empty((n, n))
    piv = np.empty(n, dtype=np.int64)
    n_ticks = cmds.shape[1]
    dt_tick = h * n_sub
    integ_pc = integ0[r, 0]
    integ_mr = integ0[r, 1]
    vmax = c[L.C_VALVE_MAX]
    lag_pc = 0.0
    lag_mr = 0.0
    step = 0
    for k in range(n_ticks):
        t = k * dt_tick
        need_aux = closed or (k % ticks_per_sample == 0)
        if need_aux:
            st = rhs(
                x,
                t,
                t + 0.5 * h,
                cmds[r, k, 0],
                cmds[r, k, 1],
                cmds[r, k, 2],
                c,
                fault,
                props,
                tg,
                scratch,
                wk,
                f0,
                aux,
                True,
            )
            if st != 0:
                status[r, 0] = STATUS_NETWORK
                status[r, 1] = k
                return
        if closed:
            pw_ref = refs[r, k, 0]
            mr_ref = refs[r, k, 1]
            # what the sensors report: lag (exact at the tick), then bias, faults, noise
            lag_pc = (
                aux[L.A_PC]
                if k == 0 or lag_a[0] >= 1.0
                else (lag_pc + lag_a[0] * (aux[L.A_PC] - lag_pc))
            )
            lag_mr = (
                aux[L.A_MR]
                if k == 0 or lag_a[1] >= 1.0
                else (lag_mr + lag_a[1] * (aux[L.A_MR] - lag_mr))
            )
            pc_s = lag_pc + sense[r, k, 0]
            mr_s = lag_mr + sense[r, k, 1]
            if k % ticks_per_sample == 0:
                out_sense[r, k // ticks_per_sample, 0] = pc_s
                out_sense[r, k // ticks_per_sample, 1] = mr_s
            ff_o, ff_f = feedforward(ctrl, pw_ref, mr_ref)
            u_o, integ_pc = pi_step(
                ff_o,
                1.0,
                ctrl[0],
                ctrl[1],
                pw_ref - pc_s * L.PSI / c[L.C_PC_RPL],
                integ_pc,
                ctrl[4],
                aux[L.A_OPOV],
                ctrl[11],
                ctrl[12],
                vmax,
            )
            u_f, integ_mr = pi_step(
                ff_f,
                -1.0,
                ctrl[2],
                ctrl[3],
                mr_ref - mr_s,
                integ_mr,
                ctrl[4],
                aux[L.A_FPOV],
                ctrl[11],
                ctrl[12],
                vmax,
            )
            cmds[r, k, 0] = u_o
            cmds[r, k, 1] = u_f
            # the CCV on the requested power, or (NaN) on the chamber pressure as in 0.3
            cmds[r, k, 2] = ccv_schedule(pw_ref * c[L.C_PC_RPL], c) if ctrl[13] > 0.5 else math.nan
        cmd_o = cmds[r, k, 0]
        cmd_f = cmds[r, k, 1]
        ccv_d = cmds[r, k, 2]
        if k % ticks_per_sample == 0:
            s = k // ticks_per_sample
            for i in range(n):
                out_x[r, s, i] = x[i]
            for i in range(L.N_AUX):
                out_aux[r, s, i] = aux[i]
        for m in range(n_sub):
            tt = t + m * h
            tsw = tt + 0.5 * h
            st = rhs(
                x, tt, tsw, cmd_o, cmd_f, ccv_d, c, fault, props, tg, scratch, wk, f0, aux, False
            )
            if step % jac_every == 0:
                for j in range(n):
                    d = 1e-7 * max(abs(x[j]), scale[j])
                    for i in range(n):
                        xs[i] = x[i]
                    xs[j] += d
                    st |= rhs(xs, tt, tsw, cmd_o, cmd_f, ccv_d, c, fault, props, tg, scratch,
                              wk, fs, aux, False)  # fmt: skip
                    for i in range(n):
                        jac[i, j] = (fs[i] - f0[i]) / d
                for i in range(n):
                    for j in range(n):
                        w[i, j] = -GAMMA * h * jac[i, j]
                    w[i, i] += 1.0
                _lu_factor(w, piv)
            for i in range(n):
                k1[i] = f0[i]
            _lu_solve(w, piv, k1)
            for i in range(n):
                xs[i] = x[i] + h * k1[i]
            st |= rhs(xs, tt + h, tsw, cmd_o, cmd_f, ccv_d, c, fault, props, tg, scratch,
                      wk, f1, aux, False)  # fmt: skip
            for i in range(n):
                k2[i] = f1[i] - 2.0 * k1[i]
            _lu_solve(w, piv, k2)
            bad = False
            for i in range(n):
                x[i] += 1.5 * h * k1[i] + 0.5 * h * k2[i]
                if not math.isfinite(x[i]):
                    bad = True
            step += 1
            if st != 0:
                status[r, 0] = STATUS_NETWORK
                status[r, 1] = k
                return
            if bad:
                status[r, 0] = STATUS_NONFINITE
                status[r, 1] = k
                return


@njit(cache=True, parallel=True)
def integrate_batch(
    x0: np.ndarray,
    cmds: np.ndarray,
    refs: np.ndarray,
    integ0: np.ndarray,
    closed: bool,
    ctrl: np.ndarray,
    sense: np.ndarray,
    lag_a: np.ndarray,
    c: np.ndarray,
    faults: np.ndarray,
    props: np.ndarray,
    tg: np.ndarray,
    h: float,
    n_sub: int,
    ticks_per_sample: int,
    jac_every: int,
    scale: np.ndarray,
    out_x: np.ndarray,
    out_aux: np.ndarray,
    out_sense: np.ndarray,
    status: np.ndarray,
) -> None:
    """Integrate every run of a batch; results go into the ``out_*`` arrays.

    Parameters
    ----------
    x0 : (R, N_STATE) initial states.
    cmds : (R, n_ticks, 3) OPOV and FPOV commands [deg] and CCV demand [fraction open;
        NaN: on the chamber pressure] per tick; in closed loop the controller writes the
        commands it applies here, so the array is also an output.
    refs : (R, n_ticks, 2) requests (power fraction of RPL, MR) per tick (closed loop).
    integ0 : (R, 2) initial states of the two PI integrators (closed loop).
    closed : run the 50 Hz controller instead of replaying ``cmds``.
    ctrl : controller gains, limits and trim map (layout in ``N_CTRL_HEAD``).
    sense : (R, n_ticks, 2) what the Pc [psia] and MR sensors add to the lagged true
        value at each tick (bias, sensor faults, noise; closed loop).
    lag_a : (2,) the sensors' lag coefficients per tick, :math:`1 - e^{-\\Delta t/\\tau}`
        (1: no lag).
    c, faults, props, tg : coefficients, fault rows (R, N_FAULT), thermo table and grid.
    h, n_sub : integration step [s] and steps per tick.
    ticks_per_sample : ticks per output sample.
    jac_every : steps between Jacobian updates.
    scale : (N_STATE,) magnitudes for the finite-difference increments.
    out_x, out_aux : (R, n_samples, ...) sampled states and outputs.
    out_sense : (R, n_samples, 2) the sensed Pc and MR the controller read at each sample
        (closed loop; untouched in open loop).
    status : (R, 2) int64, code and tick index of a failure (0 = success).
    """
    for r in prange(x0.shape[0]):
        _run_one(
            r,
            x0,
            cmds,
            refs,
            integ0,
            closed,
            ctrl,
            sense,
            lag_a,
            c,
            faults,
            props,
            tg,
            h,
            n_sub,
            ticks_per_sample,
            jac_every,
            scale,
            out_x,
            out_aux,
            out_sense,
            status,
        )
