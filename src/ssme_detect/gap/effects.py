r"""The library of candidate unmodelled effects, each with a physical parameter and a name.

An effect modifies the simulator: a *sensor* effect acts on one simulated output channel
(it can be tested on paired simulated files), an *actuator* effect on one input before
the simulator (it needs a simulator that can be re-run), a *process* effect on the
process itself (it needs the engine model, or acts on an output's range). Each has one
parameter :math:`\theta` with physical units and bounds; :math:`\theta_0` (the null
value) leaves the simulator unchanged.

Sensor (channel :math:`y`):

- ``sensor-lag`` :math:`\tau` [s]: :math:`y'(k) = y'(k-1) + a\,(y(k) - y'(k-1))`,
  :math:`a = 1 - e^{-\Delta t/\tau}`;
- ``delay`` :math:`d` [s]: :math:`y'(t) = y(t - d)` (four-point Lagrange interpolation);
- ``sensor-bias`` :math:`b` [channel units]: :math:`y' = y + b`;
- ``sensor-drift`` :math:`r` [units/s]: :math:`y' = y + r\,t`;
- ``sensor-gain`` :math:`g` [-]: :math:`y' = (1 + g)\,y`;
- ``noise`` :math:`\sigma` [units]: extra white noise; the prediction is unchanged, the
  likelihood sees the larger variance.

Actuator (input :math:`u`):

- ``actuator-lag`` :math:`\tau` [s]: first-order lag of the input;
- ``actuator-deadband`` :math:`w` [input units]: the servo ignores command changes
  within :math:`\pm w` of its position, then goes to the command;
- ``actuator-backlash`` :math:`w`: play of width :math:`w`: the output follows the input
  :math:`w/2` behind it in the direction of motion, and holds over each reversal;
- ``actuator-rate-limit`` :math:`r` [units/s]: :math:`|\dot u'| \le r`.

Process:

- ``valve-characteristic`` :math:`k` [-]: the input's effect scaled about the valve's
  design position :math:`u_d`, :math:`u' = u_d + (1 + k)(u - u_d)` (a steeper or
  flatter flow characteristic, to first order about the point the model was calibrated
  at: the simulator's ``design_inputs`` where it has them, as the engine does, else the
  runs' mean command);
- ``turbine-efficiency`` :math:`\eta` [fraction]: an HPFTP turbine efficiency loss
  (engine model only);
- ``inlet-pressure`` :math:`\Delta p` [psia]: the pump inlet pressures offset (engine
  model only);
- ``saturation`` :math:`s` [channel units]: the channel clipped at a fixed level
  :math:`s` below the simulated maximum :math:`y_{\max}` over the runs (calibration and
  held-out: the simulator's side, no real data),
  :math:`y' = \min(y, y_{\max} - s)` (a transducer's full scale).

Beyond these, the shapes real plants have that a linear or SSME-tuned simulator lacks
(:mod:`~ssme_detect.gap.nonlinear`, :mod:`~ssme_detect.gap.feedback`), each a stand-in for
its family:

- ``saturation`` in two more shapes (:data:`SHAPES`): a floor :math:`s` above the
  simulated minimum, and clips :math:`s` inside both simulated extremes; a channel's
  best-fitting shape stands for the saturation, and ``clip_levels`` says where it clips;
- ``output-nonlinearity`` :math:`c`: a static output map (Wiener), in two shapes,
  :math:`y' = y + c (y - \bar y)^3` (odd) or :math:`+ c (y - \bar y)^2` (even);
- ``valve-characteristic`` in a second shape, :math:`u' = u + c (u - u_d)^3`: a static input
  map (Hammerstein) of third order beside the slope change (an input's characteristic,
  a valve's flow curve or any actuator's, is one effect whatever its order);
- ``level-lag`` :math:`\tau_{\max}` [s]: a lag whose time constant grows from 0 at the
  simulated minimum to :math:`\tau_{\max}` at the maximum;
- ``stiffness`` :math:`c`: an amplitude-dependent stiffness, the cubic force
  :math:`c (y_j - \bar y_j)^3` of an output fed back to an input inside the simulator
  (one candidate per output and input, channel ``"output->input"``; needs a simulator
  that gives its state-space form).

``tolerance`` is the most of the gap a candidate may leave and still explain it, on
top of what the noise can account for (see :mod:`~ssme_detect.gap.attribution`). Three
candidates have no shape to get wrong: an offset (``sensor-bias``), a span factor
(``sensor-gain``) and a dead time (``delay``) are the whole of their family, so a real
one leaves nothing beyond the noise and their tolerance is 0. ``sensor-lag`` is the
lowest order of the low-pass transducer responses (line volumes and diaphragms make real
ones second order or more), which it fits closely on throttle transients: 0.05. The
others are first-order stand-ins for families of nonlinear or distributed behaviour
(stick-slip, soft full scales, warm-up drifts, flow maps) and take the diagnosis's
``max_leftover`` (None). The lag's 0.05 was set on the blind check's tuning seed (see
docs/gap.md).

``reference`` names the statistic an effect is defined against (``"mean"``, ``"max"``,
``"min"`` or ``"range"``, the pair (min, max), of the channel over the runs' inputs or
simulated outputs; ``"feedback"``: the output's mean and the force's clip), computed once
and passed as ``ref`` so that held-out runs see the same characteristic.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.gap import nonlinear as nl
from ssme_detect.gap.align import shift

__all__ = ["EFFECTS", "SHAPES", "Effect", "effect", "shapes"]

Apply = Callable[[np.ndarray, float, float, Any], np.ndarray]


def _lag(x: np.ndarray, tau: float, dt: float, ref: float = 0.0) -> np.ndarray:
    if tau <= 0:
        return x.copy()
    a = 1.0 - math.exp(-dt / tau)
    out = np.empty_like(x)
    out[0] = x[0]
    for k in range(1, x.shape[0]):
        out[k] = out[k - 1] + a * (x[k] - out[k - 1])
    return out


def _delay(x: np.ndarray, d: float, dt: float, ref: float = 0.0) -> np.ndarray:
    """A dead time by four-point (cubic Lagrange) interpolation, which keeps the gain of
    the record's band where linear interpolation rolls it off (half a sample's delay of a
    2 Hz signal sampled at 25 Hz: 3 % off by linear interpolation, 0.15 % by four taps).
    Linear next to the record's edges, the first sample before its start; a gap (NaN)
    reaches the four taps around it."""
    y = shift(x[:, None], d / dt)[:, 0]
    s = np.arange(x.shape[0]) - d / dt
    b = np.floor(s).astype(np.int64)
    mu = s - b
    inner = (b >= 1) & (b + 2 <= x.shape[0] - 1)
    if np.any(inner):
        bi, m = b[inner], mu[inner]
        taps = (
            -m * (m - 1.0) * (m - 2.0) / 6.0,
            (m + 1.0) * (m - 1.0) * (m - 2.0) / 2.0,
            -(m + 1.0) * m * (m - 2.0) / 2.0,
            (m + 1.0) * m * (m - 1.0) / 6.0,
        )
        y[inner] = sum(h * x[bi + i] for h, i in zip(taps, (-1, 0, 1, 2), strict=True))
    return np.where(s < 0, x[0], y)


def _play(x: np.ndarray, w: float, dt: float, ref: float = 0.0) -> np.ndarray:
    if w <= 0:
        return x.copy()
    out = np.empty_like(x)
    out[0] = x[0]
    half = 0.5 * w
    for k in range(1, x.shape[0]):
        out[k] = min(max(out[k - 1], x[k] - half), x[k] + half)
    return out


def _deadband_walk(x: list[float], w: float, out: np.ndarray) -> float:
    """One run's deadband staircase at width ``w`` into ``out``: the servo ignores command
    changes within the band, then goes to the command. Returns the smallest excursion
    that moved it (inf if none)."""
    held = out[0] = x[0]
    moved = math.inf
    for k in range(1, len(x)):
        d = abs(x[k] - held)
        if d > w:
            moved = min(moved, d)
            held = x[k]
        out[k] = held
    return moved


def _deadband(x: np.ndarray, w: float, dt: float, ref: float = 0.0) -> np.ndarray:
    if w <= 0:
        return x.copy()
    out = np.empty_like(x)
    _deadband_walk(x.tolist(), w, out)
    return out


#: The most samples :func:`_deadband_pieces` writes (pieces x runs x samples: 80 MB and a
#: few seconds); beyond it the fit falls back to its grid and refinement.
PIECES_BUDGET = 10_000_000


def _deadband_pieces(
    x: np.ndarray, lo: float, hi: float, budget: int | None = None
) -> tuple[np.ndarray, np.ndarray] | None:
    r"""Every distinct output of the deadband on the runs ``x`` ``(R, N)`` as its width
    sweeps ``[lo, hi)``: one width each (the middle of its interval) and the outputs
    ``(M, R, N)``; None if they would take more than ``budget`` samples
    (:data:`PIECES_BUDGET`: long records have more pieces, each longer).

    A run's staircase depends on :math:`w` only through the comparisons
    :math:`|x_k - u'_{k-1}| \le w`, so it is the same from :math:`w` up to the smallest
    excursion that moved it, :math:`\min_{\text{moved}} |x_k - u'_{k-1}|`, where the
    next piece starts (the runs' pieces intersect)."""
    rows = np.asarray(x, dtype=np.float64).tolist()
    n = x.shape[1]
    most = (PIECES_BUDGET if budget is None else budget) // max(len(rows) * n, 1)
    widths: list[float] = []
    outs: list[np.ndarray] = []
    w = float(lo)
    while w < hi:
        if len(widths) >= most:
            return None
        out = np.empty((len(rows), n))
        moved_min = min(_deadband_walk(xi, w, out[i]) for i, xi in enumerate(rows))
        widths.append(0.5 * (w + min(moved_min, hi)))
        outs.append(out)
        if not math.isfinite(moved_min):
            break  # no excursion reaches w: wider bands change nothing more
        w = moved_min
    return np.array(widths), np.array(outs).reshape(len(widths), len(rows), n)


def _rate(x: np.ndarray, r: float, dt: float, ref: float = 0.0) -> np.ndarray:
    if not math.isfinite(r) or r <= 0:
        return x.copy()
    out = np.empty_like(x)
    out[0] = x[0]
    step = r * dt
    for k in range(1, x.shape[0]):
        out[k] = out[k - 1] + min(max(x[k] - out[k - 1], -step), step)
    return out


def _char(x: np.ndarray, k: float, dt: float, ref: float = 0.0) -> np.ndarray:
    return ref + (1.0 + k) * (x - ref)


def _sat(x: np.ndarray, s: float, dt: float, ref: float = 0.0) -> np.ndarray:
    return np.minimum(x, ref - max(s, 0.0))


@dataclass(frozen=True)
class Effect:
    """A candidate effect.

    Attributes
    ----------
    name
        The fixed name.
    kind
        ``"sensor"``, ``"actuator"`` or ``"process"``.
    acts_on
        ``"output"``, ``"input"``, ``"engine"`` (needs the engine model) or ``"feedback"``
        (an output's force on an input: needs a state-space simulator).
    parameter, unit
        The parameter's name and unit.
    null
        The parameter value that leaves the simulator unchanged.
    bounds
        A function of the channel's scale (its standard deviation, or the input's range)
        and the sample interval giving the search interval ``(lo, hi)``.
    apply
        ``apply(x, theta, dt, ref)`` on one channel ``(N,)`` (None for engine effects).
    reference
        ``"mean"``, ``"max"``, ``"min"``, ``"range"`` or ``"feedback"``: the runs'
        statistic passed as ``ref`` (module notes).
    log_grid
        Search the parameter on a geometric grid (a rate limit spans decades).
    min_grid
        The fewest grid points (a deadband's misfit has narrow minima: its staircase
        must fall in phase).
    tolerance
        The largest leftover fraction of the gap with which the candidate still explains
        it (None: the diagnosis's ``max_leftover``; see the module notes).
    shape
        For an effect fitted in several shapes (:data:`SHAPES`), which one (``"top"``,
        ``"bottom"``, ``"both"`` for the saturation); ``""`` otherwise.
    pieces
        For an effect whose output changes with :math:`\theta` only in steps (a
        deadband): ``pieces(x, lo, hi)`` on the runs ``x`` ``(R, N)`` gives one
        :math:`\theta` for each distinct output over ``[lo, hi)`` and those outputs
        ``(M, R, N)``; the fit then screens them all (:mod:`~ssme_detect.gap.screen`).
        None where there are too many: the fit then uses its grid and refinement.
    """

    name: str
    kind: str
    acts_on: str
    parameter: str
    unit: str
    null: float
    bounds: Callable[[float, float], tuple[float, float]]
    apply: Apply | None
    reference: str | None = None
    log_grid: bool = False
    min_grid: int = 0
    tolerance: float | None = None
    pieces: Callable[[np.ndarray, float, float], tuple[np.ndarray, np.ndarray] | None] | None = None
    shape: str = ""

    def allowed_leftover(self, max_leftover: float) -> float:
        """The leftover fraction this candidate may leave: its ``tolerance``, at most
        ``max_leftover``."""
        return max_leftover if self.tolerance is None else min(self.tolerance, max_leftover)


EFFECTS: dict[str, Effect] = {
    e.name: e
    for e in (
        Effect("sensor-lag", "sensor", "output", "tau", "s", 0.0,
               lambda s, dt: (0.0, 50 * dt), _lag, tolerance=0.05),
        Effect("delay", "sensor", "output", "delay", "s", 0.0,
               lambda s, dt: (0.0, 25 * dt), _delay, tolerance=0.0),
        Effect("sensor-bias", "sensor", "output", "bias", "channel units", 0.0,
               lambda s, dt: (-5 * s, 5 * s), lambda x, b, dt, ref: x + b, tolerance=0.0),
        Effect("sensor-drift", "sensor", "output", "rate", "channel units/s", 0.0,
               lambda s, dt: (-s, s),
               lambda x, r, dt, ref: x + r * dt * np.arange(x.shape[0])),
        Effect("sensor-gain", "sensor", "output", "gain", "-", 0.0,
               lambda s, dt: (-0.1, 0.1), lambda x, g, dt, ref: (1.0 + g) * x,
               tolerance=0.0),
        Effect("noise", "sensor", "output", "sigma", "channel units", 0.0,
               lambda s, dt: (0.0, 5 * s), None),
        Effect("actuator-lag", "actuator", "input", "tau", "s", 0.0,
               lambda s, dt: (0.0, 50 * dt), _lag),
        Effect("actuator-deadband", "actuator", "input", "width", "input units", 0.0,
               lambda s, dt: (0.003 * s, 0.3 * s), _deadband, None, True, 25,
               pieces=_deadband_pieces),
        Effect("actuator-backlash", "actuator", "input", "width", "input units", 0.0,
               lambda s, dt: (0.003 * s, 0.3 * s), _play, None, True, 25),
        Effect("actuator-rate-limit", "actuator", "input", "rate", "input units/s", math.inf,
               lambda s, dt: (0.05 * s, 20 * s), _rate, None, True),
        Effect("valve-characteristic", "process", "input", "slope change", "-", 0.0,
               lambda s, dt: (-0.3, 0.3), _char, "mean", shape="linear"),
        Effect("turbine-efficiency", "process", "engine", "loss", "fraction", 0.0,
               lambda s, dt: (0.0, 0.1), None),
        Effect("inlet-pressure", "process", "engine", "offset", "psia", 0.0,
               lambda s, dt: (-20.0, 20.0), None),
        Effect("saturation", "process", "output", "margin", "channel units", 0.0,
               lambda s, dt: (0.0, 3 * s), _sat, "max", shape="top"),
        Effect("output-nonlinearity", "process", "output", "cubic coefficient",
               "1/channel units^2", 0.0, lambda s, dt: (-0.5 / s**2, 0.5 / s**2), nl.cubic,
               "mean", shape="cubic"),
        Effect("level-lag", "process", "output", "tau at the top", "s", 0.0,
               lambda s, dt: (0.0, 50 * dt), nl.level_lag, "range"),
        Effect("stiffness", "process", "feedback", "cubic force", "input units/output units^3",
               0.0, lambda s, dt: (-1.0 / s, 1.0 / s), None, "feedback"),
    )
}  # fmt: skip


#: Effects fitted in several shapes, each a variant of one name: the best-fitting shape of a
#: channel stands for the effect (a clip at the top, the bottom or both ends is one
#: saturation, told apart by where it clips; a static map of an input or an output is one
#: effect whatever its order). Separate names would stand in for each other wherever the
#: data do not tell the shapes apart (only one end reached; inputs on one side of the
#: design position; levels of a two-level profile, where a square is nearly a constant).
SHAPES: dict[str, tuple[Effect, ...]] = {
    "valve-characteristic": (
        EFFECTS["valve-characteristic"],
        Effect("valve-characteristic", "process", "input", "cubic coefficient",
               "1/input units^2", 0.0, lambda s, dt: (-2.0 / s**2, 2.0 / s**2), nl.cubic, "mean",
               shape="cubic"),
    ),
    "output-nonlinearity": (
        EFFECTS["output-nonlinearity"],
        Effect("output-nonlinearity", "process", "output", "quadratic coefficient",
               "1/channel units", 0.0, lambda s, dt: (-0.5 / s, 0.5 / s), nl.quadratic, "mean",
               shape="quadratic"),
    ),
    "saturation": (
        EFFECTS["saturation"],
        Effect("saturation", "process", "output", "margin", "channel units", 0.0,
               lambda s, dt: (0.0, 3 * s), nl.floor, "min", shape="bottom"),
        Effect("saturation", "process", "output", "margin", "channel units", 0.0,
               lambda s, dt: (0.0, 3 * s), nl.clip_both, "range", shape="both"),
    ),
}  # fmt: skip


def shapes(e: Effect) -> tuple[Effect, ...]:
    """The shapes ``e`` is fitted in (itself alone for most effects)."""
    return SHAPES.get(e.name, (e,))


def effect(name: str) -> Effect:
    """The effect called ``name``."""
    try:
        return EFFECTS[name]
    except KeyError:
        raise ConfigError(
            f"effect must be one of {sorted(EFFECTS)}; got {describe(name)}"
        ) from None
