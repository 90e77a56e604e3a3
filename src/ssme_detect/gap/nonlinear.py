r"""Effects real plants have beyond the 14: static nonlinearities, one-sided and two-sided
clips, a level-dependent time constant (the shapes :mod:`~ssme_detect.gap.effects` lists).

Each acts on one channel :math:`x` (a simulated output, or an input before the simulator)
with one parameter and a reference ``ref`` computed once over every run's simulator side
(:func:`~ssme_detect.gap.candidate.with_reference`):

- the cubic shapes of ``output-nonlinearity`` and ``valve-characteristic`` :math:`c`:
  :math:`x' = x + c\,(x - \bar x)^3` (a static odd nonlinearity about the mean, or the
  design input: a Wiener model's output map, or a Hammerstein model's input map, to
  third order);
- the quadratic shape of ``output-nonlinearity`` :math:`c`: :math:`x' = x + c\,(x - \bar x)^2`
  (an even, one-sided curvature of the sensor's or the process's map);
- the ``saturation``'s floor and two-sided shapes :math:`s`: :math:`x' = \max(x, x_{\min} + s)`
  (a floor :math:`s` above the simulated minimum) and
  :math:`x' = \min(\max(x, x_{\min} + s), x_{\max} - s)`;
- ``level-lag`` :math:`\tau_{\max}`: a first-order lag whose time constant grows with its
  own level, :math:`\tau_k = \tau_{\max} (x'_{k-1} - x_{\min})/(x_{\max} - x_{\min})`,
  :math:`x'_k = x'_{k-1} + (1 - e^{-\Delta t/\tau_k})(x_k - x'_{k-1})` (a tank or a line
  that responds slower when fuller).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["clip_both", "clip_levels", "cubic", "floor", "level_lag", "quadratic"]


def _centre(ref: float | tuple[float, float]) -> float:
    return float(ref) if not isinstance(ref, tuple) else 0.5 * (ref[0] + ref[1])


def _range(ref: float | tuple[float, float]) -> tuple[float, float]:
    if not isinstance(ref, tuple):
        raise TypeError("this effect's reference is the channel's (min, max)")
    return float(ref[0]), float(ref[1])


def cubic(x: np.ndarray, c: float, dt: float, ref: float | tuple[float, float] = 0.0) -> np.ndarray:
    """:math:`x + c (x - \\bar x)^3`."""
    return x + c * (x - _centre(ref)) ** 3


def quadratic(
    x: np.ndarray, c: float, dt: float, ref: float | tuple[float, float] = 0.0
) -> np.ndarray:
    """:math:`x + c (x - \\bar x)^2`."""
    return x + c * (x - _centre(ref)) ** 2


def floor(x: np.ndarray, s: float, dt: float, ref: float | tuple[float, float] = 0.0) -> np.ndarray:
    """:math:`\\max(x, x_{\\min} + s)`; ``ref`` is :math:`x_{\\min}`."""
    return np.maximum(x, _centre(ref) + max(s, 0.0))


def clip_both(
    x: np.ndarray, s: float, dt: float, ref: float | tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Clipped :math:`s` inside both ends of ``ref`` = :math:`(x_{\\min}, x_{\\max})` (at
    most to its middle)."""
    lo, hi = _range(ref)
    s = min(max(s, 0.0), 0.5 * (hi - lo))
    return np.clip(x, lo + s, hi - s)


def level_lag(
    x: np.ndarray, tau_max: float, dt: float, ref: float | tuple[float, float] = (0.0, 1.0)
) -> np.ndarray:
    r"""The lag of the module notes; ``ref`` is :math:`(x_{\min}, x_{\max})`."""
    if tau_max <= 0:
        return x.copy()
    lo, hi = _range(ref)
    span = hi - lo if hi > lo else 1.0
    xs = x.tolist()
    out = np.empty_like(x)
    prev = xs[0]
    out[0] = prev
    for k in range(1, len(xs)):
        tau = tau_max * min(max((prev - lo) / span, 0.0), 1.0)
        prev += (-math.expm1(-dt / tau) if tau > 0 else 1.0) * (xs[k] - prev)
        out[k] = prev
    return out


def clip_levels(
    name: str, theta: float, ref: float | tuple[float, float], reference: str | None = None
) -> tuple[float, float] | None:
    """Where a fitted saturation clips, ``(low, high)`` in channel units (``-inf`` or
    ``inf`` for an open side), rather than its margin; None for other effects. The shape
    is the candidate's ``reference``: ``"max"`` the top, ``"min"`` the bottom, ``"range"``
    both ends."""
    if name != "saturation":
        return None
    s = max(float(theta), 0.0)
    if reference == "min":
        return (_centre(ref) + s, math.inf)
    if reference == "range":
        lo, hi = _range(ref)
        s = min(s, 0.5 * (hi - lo))
        return (lo + s, hi - s)
    return (-math.inf, _centre(ref) - s)
