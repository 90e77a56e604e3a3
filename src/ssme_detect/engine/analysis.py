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

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ssme_detect.core.errors import describe
from ssme_detect.core.validate import check_in_range, check_positive
from ssme_detect.engine import layout as L
from ssme_detect.engine.model import EngineModel
from ssme_detect.engine.profiles import CommandHistory
from ssme_detect.engine.simulate import simulate
from ssme_detect.engine.trim import trim

__all__ = [
    "MONOTONE_TOL",
    "Linearization",
    "StepResponse",
    "describe_response",
    "linearize",
    "step_response",
]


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


#: Share of the final change a response may pass beyond it, or go the other way, and
#: still count as monotone; also the settling band.
MONOTONE_TOL = 0.02


@dataclass(frozen=True)
class StepResponse:
    """Open-loop response to a step of one valve command.

    For each output, :math:`\\Delta y(t) = y(t) - y(0)` after the step, with final change
    :math:`\\Delta y_\\infty` (the mean of the last 2 % of the run). The response is
    *monotone* when it never passes the final change, nor goes the other way, by more
    than 2 % of :math:`|\\Delta y_\\infty|`. Only a monotone response has a time
    constant; for any other (a dip, an overshoot, an inverse response) the time to 63 %
    says nothing, so it is NaN and the peak and the settling time describe it.

    Attributes
    ----------
    valve
        ``"opov"`` or ``"fpov"``.
    step_deg
        Size of the step [deg].
    gain
        ``{output: final change / step}`` in output units per degree.
    t63_s
        ``{output: time to 63.2 % of the final change}`` [s], monotone responses only
        (NaN otherwise).
    monotone
        ``{output: whether the response is monotone}``.
    peak
        ``{output: the peak change}`` in output units: the largest in magnitude for a
        monotone response; otherwise the excursion that makes it not monotone (the
        largest overshoot beyond the final change, or the deepest inverse excursion,
        whichever is larger relative to the final change).
    peak_s
        ``{output: time of the peak after the step}`` [s].
    settling_s
        ``{output: time after which the response stays within 2 % of the larger of
        |final change| and |peak| about the final change}`` [s].
    """

    valve: str
    step_deg: float
    gain: dict[str, float]
    t63_s: dict[str, float]
    monotone: dict[str, bool] = field(default_factory=dict)
    peak: dict[str, float] = field(default_factory=dict)
    peak_s: dict[str, float] = field(default_factory=dict)
    settling_s: dict[str, float] = field(default_factory=dict)


def describe_response(
    dy: np.ndarray, final: float, dt: float
) -> tuple[float, bool, float, float, float]:
    """``(t63, monotone, peak, peak time, settling time)`` of a step's change ``dy``.

    ``dy[0]`` is the sample at the step; times count from it. See :class:`StepResponse`.
    """
    i_peak = int(np.argmax(np.abs(dy)))
    peak = float(dy[i_peak])
    scale = max(abs(final), abs(peak))
    if scale < 1e-12:
        return math.nan, True, 0.0, 0.0, 0.0
    outside = np.nonzero(np.abs(dy - final) > MONOTONE_TOL * scale)[0]
    settling = float((outside[-1] + 1) * dt) if outside.size else 0.0
    if abs(final) < 1e-12:
        return math.nan, False, peak, i_peak * dt, settling
    frac = dy / final
    over = float(frac.max()) - 1.0  # beyond the final change
    under = -float(frac.min())  # the other way
    monotone = bool(over <= MONOTONE_TOL and under <= MONOTONE_TOL)
    if not monotone:  # the excursion that makes it so: an overshoot or an inverse response
        i_peak = int(np.argmax(frac)) if over >= under else int(np.argmin(frac))
        peak = float(dy[i_peak])
    hit = np.nonzero(frac >= 1.0 - math.exp(-1.0))[0]
    t63 = float(hit[0] * dt) if (monotone and hit.size) else math.nan
    return t63, monotone, peak, i_peak * dt, settling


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
    out = StepResponse(valve, float(step_deg), {}, {})
    k0 = round(t_step / dt)
    for name in outputs:
        y = run.true(name)
        dy = y - y[0]
        final = float(np.mean(dy[-max(5, len(dy) // 50) :]))
        out.gain[name] = final / step_deg
        t63, mono, peak, t_peak, settle = describe_response(dy[k0:], final, dt)
        out.t63_s[name], out.monotone[name] = t63, mono
        out.peak[name], out.peak_s[name], out.settling_s[name] = peak, t_peak, settle
    return out
