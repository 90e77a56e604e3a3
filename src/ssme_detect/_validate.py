"""Small argument checks shared by the whole package.

Each check raises :class:`~ssme_detect.errors.ConfigError` whose message names the
argument, says what was expected and shows what was received.
"""

from __future__ import annotations

import math
from typing import Any

from .errors import ConfigError, describe

__all__ = ["check_finite", "check_in_range", "check_positive", "check_sample_grid", "check_seed"]


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be a real number; got {describe(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a real number; got {describe(value)}") from None
    return out


def check_seed(name: str, value: Any) -> int:
    """Return ``value`` if it is an integer >= 0 (a numpy seed), else raise."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(f"{name} must be an integer >= 0; got {value!r}")
    return value


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    out = _as_float(name, value)
    if not math.isfinite(out):
        raise ConfigError(f"{name} must be finite; got {out!r}")
    return out


def check_positive(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    out = check_finite(name, value)
    if out <= 0.0:
        raise ConfigError(f"{name} must be > 0; got {out!r}")
    return out


def check_in_range(name: str, value: Any, lo: float, hi: float, unit: str = "") -> float:
    """Return ``value`` as a float, or raise unless ``lo <= value <= hi``."""
    out = check_finite(name, value)
    if not lo <= out <= hi:
        u = f" {unit}" if unit else ""
        raise ConfigError(f"{name} must be in [{lo:g}, {hi:g}]{u}; got {out:g}{u}")
    return out


def check_sample_grid(duration: Any, dt: Any, *, name: str = "duration") -> int:
    """Number of samples ``duration / dt``, or raise unless ``dt`` divides ``duration``.

    Parameters
    ----------
    duration, dt
        Positive times in seconds. ``dt`` must divide ``duration`` to within
        1e-9 of a sample.

    Returns
    -------
    int
        ``round(duration / dt)``, the number of samples ``t = 0, dt, ..., duration - dt``.
    """
    d = check_positive(name, duration)
    h = check_positive("dt", dt)
    ratio = d / h
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"dt must divide {name}: {name}={d:g} s is {ratio:.6g} samples of dt={h:g} s, "
            "not a whole number"
        )
    return int(n)
