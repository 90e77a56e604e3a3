"""Small argument checks shared by the whole package.

Each check raises :class:`~ssme_detect.core.errors.ConfigError` whose message names the
argument, says what was expected and shows what was received.
"""

from __future__ import annotations

import math
from typing import Any

from ssme_detect.core.errors import ConfigError, describe

__all__ = [
    "check_finite",
    "check_in_range",
    "check_memory",
    "check_positive",
    "check_sample_grid",
    "check_seed",
    "memory_budget",
    "real_array",
]

MEMORY_ENV = "SSME_DETECT_MEMORY_BUDGET"
"""Environment variable that sets the memory budget (bytes, or e.g. ``8GiB``, ``500MB``)."""


def real_array(name: str, value: Any, *, error: type[Exception] = ConfigError) -> Any:
    """``value`` as a float64 numpy array, or ``error`` naming ``name``.

    Numbers, booleans and (nested) sequences of them are accepted; text, objects, ragged
    sequences and complex values are refused, never cast (numpy would drop an imaginary
    part with only a warning, or fail deep inside with its own message).
    """
    import numpy as np

    if isinstance(value, str | bytes):
        raise error(f"{name} must be a number or an array of numbers; got {describe(value)}")
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError):
        raise error(f"{name} must be an array of numbers; got {describe(value)}") from None
    if arr.dtype.kind == "c":
        raise error(f"{name} must be real; got complex values ({describe(value)})")
    if arr.dtype.kind not in "biuf":
        raise error(f"{name} must hold numbers; got {describe(value)}")
    return arr.astype(np.float64, copy=False)


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, bool | str | bytes) or (
        getattr(value, "dtype", None) is not None and (value.dtype.kind == "c")
    ):
        raise ConfigError(f"{name} must be a real number; got {describe(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a real number; got {describe(value)}") from None
    return out


def check_seed(name: str, value: Any, *, below: int | None = None) -> int:
    """Return ``value`` if it is an integer >= 0 (a numpy seed), and ``< below`` if given
    (``2**32`` for a seed that torch or scikit-learn also take), else raise."""
    import numpy as np

    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ConfigError(f"{name} must be an integer >= 0; got {describe(value)}")
    if below is not None and value >= below:
        raise ConfigError(f"{name} must be an integer below {below}; got {describe(value)}")
    return int(value)


_UNITS = {"": 1, "b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
          "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}  # fmt: skip


def _size(n: float) -> str:
    for unit, f in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n:.0f} bytes"


def memory_budget() -> int:
    """Largest allocation the package makes for one request [bytes].

    ``$SSME_DETECT_MEMORY_BUDGET`` if set (``"8GiB"``, ``"500MB"``, ``"2000000000"``), else
    half of this machine's physical memory (4 GiB where it cannot be read).
    """
    import os
    import re

    text = os.environ.get(MEMORY_ENV, "").strip()
    if text:
        m = re.fullmatch(r"([0-9]*\.?[0-9]+)\s*([a-zA-Z]*)", text)
        if m is None or m.group(2).lower() not in _UNITS:
            raise ConfigError(
                f"{MEMORY_ENV} must be a size such as 8GiB or 500MB; got {describe(text)}"
            )
        return int(float(m.group(1)) * _UNITS[m.group(2).lower()])
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 8 * 2**30
    return int(total // 2)


def check_memory(n_bytes: float, what: str) -> None:
    """Raise ConfigError naming ``what`` if ``n_bytes`` exceed :func:`memory_budget`.

    Parameters
    ----------
    n_bytes
        The size the request would allocate.
    what
        The request, as the user gave it (``"--duration 1e8 s at --dt 0.04 s"``).
    """
    budget = memory_budget()
    if not n_bytes <= budget:  # also refuses NaN
        raise ConfigError(
            f"{what} would need about {_size(n_bytes)} of memory, more than the budget of "
            f"{_size(budget)} (half of this machine's memory unless {MEMORY_ENV} says "
            "otherwise); ask for less"
        )


def check_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    out = _as_float(name, value)
    if not math.isfinite(out):
        raise ConfigError(f"{name} must be finite; got {describe(out)}")
    return out


def check_positive(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    out = check_finite(name, value)
    if out <= 0.0:
        raise ConfigError(f"{name} must be > 0; got {describe(out)}")
    return out


def check_in_range(name: str, value: Any, lo: float, hi: float, unit: str = "") -> float:
    """Return ``value`` as a float, or raise unless ``lo <= value <= hi``."""
    out = check_finite(name, value)
    if not lo <= out <= hi:
        u = f" {unit}" if unit else ""
        raise ConfigError(f"{name} must be in [{lo:g}, {hi:g}]{u}; got {out:g}{u}")
    return out


def check_sample_grid(
    duration: Any, dt: Any, *, name: str = "duration", dt_name: str = "dt"
) -> int:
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
    h = check_positive(dt_name, dt)
    ratio = d / h
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"{dt_name} must divide {name}: {name} {d:g} s is {ratio:.6g} samples of "
            f"{dt_name} {h:g} s, not a whole number"
        )
    return int(n)
