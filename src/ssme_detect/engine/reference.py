"""Reference integration with ``scipy.integrate.solve_ivp`` (Radau), for verification.

Integrates the same state equations as the compiled kernel, one control tick at a
time with the tick's commands held, to a tight tolerance. Used by the tests and the
speed benchmark to show that the fixed-step Rosenbrock integrator agrees with it.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ssme_detect.core.errors import SimulationError
from ssme_detect.engine import layout as L
from ssme_detect.engine.faults import Fault
from ssme_detect.engine.model import EngineModel

__all__ = ["integrate_reference"]

# state derivatives below this (relative to each state's magnitude, per second) mark an
# equilibrium: over a 0.02 s tick the state moves less than 1e-14 of itself
_AT_REST = 5e-13


def integrate_reference(
    model: EngineModel,
    x0: np.ndarray,
    cmds: np.ndarray,
    dt_tick: float,
    ticks_per_sample: int,
    faults: tuple[Fault, ...] = (),
    *,
    rtol: float = 1e-9,
    method: str = "Radau",
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate from ``x0`` under the tick commands ``cmds`` ``(n_ticks, 2)``.

    Returns
    -------
    states, outputs
        ``(n_samples, N_STATE)`` and ``(n_samples, N_AUX)`` at ``t = k * dt_tick *
        ticks_per_sample``, like the compiled kernel.
    """
    n_ticks = cmds.shape[0]
    n_samples = n_ticks // ticks_per_sample
    scale = model.state_scale
    atol = rtol * scale
    x = np.asarray(x0, dtype=float).copy()
    states = np.empty((n_samples, L.N_STATE))
    outs = np.empty((n_samples, L.N_AUX))
    scratch = model.new_scratch()
    for k in range(n_ticks):
        t0 = k * dt_tick
        cmd = (float(cmds[k, 0]), float(cmds[k, 1]))
        if k % ticks_per_sample == 0:
            states[k // ticks_per_sample] = x
            outs[k // ticks_per_sample] = model.evaluate(x, t0, cmd, faults, scratch=scratch)[1]

        def f(t: float, y: np.ndarray, cmd: tuple[float, float] = cmd) -> np.ndarray:
            return model.evaluate(y, t, cmd, faults, scratch=scratch)[0]

        def jac(t: float, y: np.ndarray, cmd: tuple[float, float] = cmd) -> np.ndarray:
            # central differences with increments set by each state's magnitude: scipy's
            # adaptive increments shrink near a steady state, where f is ~0 and rounding
            # dominates, and the Newton iteration of the implicit method then fails
            out = np.empty((L.N_STATE, L.N_STATE))
            for j in range(L.N_STATE):
                d = 1e-7 * scale[j]
                yp, ym = y.copy(), y.copy()
                yp[j] += d
                ym[j] -= d
                out[:, j] = (f(t, yp, cmd) - f(t, ym, cmd)) / (2 * d)
            return out

        rate = np.max(np.abs(f(t0, x)) / scale)
        if rate < _AT_REST:
            # an equilibrium of this tick's commands is its own solution; Radau's Newton
            # test misfires there (successive increments are pure rounding, rate ~ 1)
            continue
        sol = solve_ivp(f, (t0, t0 + dt_tick), x, method=method, rtol=rtol, atol=atol, jac=jac)
        if not sol.success:
            raise SimulationError(f"reference integration failed at t = {t0:g} s: {sol.message}")
        x = sol.y[:, -1]
    return states, outs
