"""Exception types of ssme-detect, in one place.

Every error raised on bad input names the argument, what was expected and what was
received. The types subclass the built-in exceptions a caller would catch anyway
(``ValueError`` for bad input, ``RuntimeError`` for a computation that failed), so
``except ValueError`` keeps working.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ConfigError",
    "DataError",
    "FaultSpecError",
    "SSMEDetectError",
    "SimulationError",
    "describe",
]


class SSMEDetectError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(SSMEDetectError, ValueError):
    """An argument or parameter is out of range, of the wrong type, or inconsistent."""


class DataError(SSMEDetectError, ValueError):
    """A data file or array is malformed (missing columns, NaN, wrong shape, bad schema)."""


class FaultSpecError(ConfigError):
    """A fault specification string or object cannot be understood."""


class SimulationError(SSMEDetectError, RuntimeError):
    """The engine simulation failed (a steady state was not found, the network diverged)."""


def describe(value: Any, limit: int = 60) -> str:
    """Short, safe ``repr`` of a received value for error messages.

    Parameters
    ----------
    value
        Whatever the caller passed.
    limit
        Longest representation kept; longer ones are cut with an ellipsis.

    Returns
    -------
    str
        ``repr(value)``, cut to ``limit`` characters; the shape and dtype of an array
        (never its values); a numpy scalar as the plain number.
    """
    shape = getattr(value, "shape", None)
    if shape is not None and getattr(value, "dtype", None) is not None:
        if shape == () and callable(getattr(value, "item", None)):
            value = value.item()  # a numpy scalar reads as the number: 0.16, not np.float64(0.16)
        else:
            return f"array of shape {tuple(shape)} and dtype {value.dtype}"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
