r"""Linearisation and step responses of the engine model.

:func:`linearize` gives the continuous-time model about a trim point,

.. math::  \dot{\delta x} = A\,\delta x + B\,\delta u,\qquad \delta y = C\,\delta x

with :math:`u` the OPOV and FPOV commands and :math:`y` the named outputs, by central
differences of the state equations. The eigenvalues of :math:`A` give the model's time
constants :math:`\tau = -1/\mathrm{Re}\,\lambda`. :func:`step_response` simulates an open-loop
step of one valve command and reports, per output, the steady gain and the time to 63%
of the final change (for a first-order response, its time constant).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import describe
from ssme_detect.core.validate import check_in_range, check_positive
from ssme_detect.engine import layout as L
from ssme_detect.engine.model import EngineModel
from ssme_detect.engine.profiles import CommandHistory
from ssme_detect.engine.simulate import simulate
from ssme_detect.engine.trim import trim

__all__ = ["Linearization", "StepResponse", "linearize", "step_response"]


@dataclass(frozen=True)
class Linearization:
    """Continuous-time linear model about a trim point (``A``, ``B``, ``C``, ``D``)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    outputs: tuple[str, ...]

    def time_constants(self) -> np.ndarray:
        """Time constants :math:`-1/\\mathrm{Re}\\,\\lambda` of ``A`` [s], slowest first."""
        lam = np.linalg.eigvals(self.a)
        tau = -1.0 / lam.real
        return np.sort(tau)[::-1]


def linearize(
    model: EngineModel,
    power_pct: float,
    mr: float,
    outputs: Sequence[str] = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm"),
    rel_step: float = 1e-6,
) -> Linearization:
    """Linearise the engine about the trim point at ``power_pct`` and ``mr``."""
    tp = trim(model, power_pct, mr)
    x0 = tp.state
    u0 = np.array([tp.opov_deg, tp.fpov_deg])
    idx = [L.AUX_NAMES.index(o) for o in outputs]
    scale = model.state_scale
    n, m = L.N_STATE, 2
    a = np.empty((n, n))
    c = np.empty((len(idx), n))
    for j in range(n):
        h = rel_step * scale[j]
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        fp, yp = model.evaluate(xp, 0.0, (u0[0], u0[1]))
        fm, ym = model.evaluate(xm, 0.0, (u0[0], u0[1]))
        a[:, j] = (fp - fm) / (2 * h)
        c[:, j] = (yp[idx] - ym[idx]) / (2 * h)
    b = np.empty((n, m))
    for j in range(m):
        h = rel_step * model.params.valve_max_deg
        up, um = u0.copy(), u0.copy()
        up[j] += h
        um[j] -= h
        b[:, j] = (
            model.evaluate(x0, 0.0, (up[0], up[1]))[0] - model.evaluate(x0, 0.0, (um[0], um[1]))[0]
        ) / (2 * h)
    return Linearization(a, b, c, np.zeros((len(idx), m)), x0, u0, tuple(outputs))


@dataclass(frozen=True)
class StepResponse:
    """Open-loop response to a step of one valve command.

    Attributes
    ----------
    valve
        ``"opov"`` or ``"fpov"``.
    step_deg
        Size of the step [deg].
    gain
        ``{output: final change / step}`` in output units per degree.
    t63_s
        ``{output: time to 63.2% of the final change}`` [s].
    """

    valve: str
    step_deg: float
    gain: dict[str, float]
    t63_s: dict[str, float]


def step_response(
    model: EngineModel,
    power_pct: float,
    mr: float,
    valve: str = "opov",
    step_deg: float = 0.5,
    duration: float = 4.0,
    dt: float = 0.004,
    outputs: Sequence[str] = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm"),
) -> StepResponse:
    """Simulate a step of ``step_deg`` on ``valve`` at t = 0.1 s from the trim point."""
    if valve not in ("opov", "fpov"):
        raise ValueError(f"valve must be 'opov' or 'fpov'; got {describe(valve)}")
    check_in_range("step_deg", step_deg, -10.0, 10.0, "deg")
    check_positive("duration", duration)
    tp = trim(model, power_pct, mr)
    o, f = tp.opov_deg, tp.fpov_deg
    t_step = 0.1
    if valve == "opov":
        hist = CommandHistory(
            np.array([0.0, t_step]), np.array([o, o + step_deg]), np.array([f, f])
        )
    else:
        hist = CommandHistory(
            np.array([0.0, t_step]), np.array([o, o]), np.array([f, f + step_deg])
        )
    run = simulate(hist, duration=duration, dt=dt, noise="none", model=model)
    gain: dict[str, float] = {}
    t63: dict[str, float] = {}
    k0 = round(t_step / dt)
    for name in outputs:
        y = run.true(name)
        dy = y - y[0]
        final = float(np.mean(dy[-max(5, len(dy) // 50) :]))
        gain[name] = final / step_deg
        if abs(final) < 1e-12:
            t63[name] = float("nan")
            continue
        frac = dy[k0:] / final
        hit = np.nonzero(frac >= 1.0 - np.exp(-1.0))[0]
        t63[name] = float(hit[0] * dt) if hit.size else float("nan")
    return StepResponse(valve, float(step_deg), gain, t63)
