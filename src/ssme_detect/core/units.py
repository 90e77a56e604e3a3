r"""Units of real test data, converted to the model's.

Each unit belongs to a dimension and converts to that dimension's canonical unit (the
model's) by :math:`x_c = a\,x + b`; accepted units, with :math:`a` (and :math:`b`):

- pressure, canonical ``psia``: ``psi`` (1), ``psig`` (1, +14.696), ``kPa`` (1/6.894757),
  ``MPa`` (1000/6.894757), ``bar`` (100/6.894757), ``Pa`` (0.001/6.894757);
- speed, ``rpm``: ``rad/s`` (60/2 pi), ``Hz`` (60, revolutions per second);
- angle, ``deg``: ``rad`` (180/pi);
- ratio, ``-``;
- temperature, ``K``: ``degC`` (1, +273.15), ``degR`` (5/9);
- mass flow, ``lb/s``: ``kg/s`` (1/0.45359237);
- power, ``hp``: ``kW`` (1/0.7456999);
- time, ``s``: ``ms`` (0.001), ``min`` (60).

Factors from NIST SP 811 (2008), appendix B.8: 1 psi = 6.894757 kPa, 1 lb = 0.45359237 kg,
1 hp (550 ft lbf/s) = 0.7456999 kW; standard atmosphere 14.696 psia.
"""

from __future__ import annotations

import math

import numpy as np

from ssme_detect.core.errors import ConfigError, describe

__all__ = ["UNITS", "convert", "dimension"]

#: ``unit -> (dimension, factor, offset)`` to the dimension's canonical unit.
UNITS: dict[str, tuple[str, float, float]] = {
    "psia": ("pressure", 1.0, 0.0),
    "psi": ("pressure", 1.0, 0.0),
    "psig": ("pressure", 1.0, 14.696),
    "kPa": ("pressure", 1.0 / 6.894757, 0.0),
    "MPa": ("pressure", 1000.0 / 6.894757, 0.0),
    "bar": ("pressure", 100.0 / 6.894757, 0.0),
    "Pa": ("pressure", 1e-3 / 6.894757, 0.0),
    "rpm": ("speed", 1.0, 0.0),
    "rad/s": ("speed", 60.0 / (2.0 * math.pi), 0.0),
    "Hz": ("speed", 60.0, 0.0),
    "deg": ("angle", 1.0, 0.0),
    "rad": ("angle", 180.0 / math.pi, 0.0),
    "-": ("ratio", 1.0, 0.0),
    "K": ("temperature", 1.0, 0.0),
    "degC": ("temperature", 1.0, 273.15),
    "degR": ("temperature", 5.0 / 9.0, 0.0),
    "lb/s": ("mass flow", 1.0, 0.0),
    "kg/s": ("mass flow", 1.0 / 0.45359237, 0.0),
    "hp": ("power", 1.0, 0.0),
    "kW": ("power", 1.0 / 0.7456999, 0.0),
    "s": ("time", 1.0, 0.0),
    "ms": ("time", 1e-3, 0.0),
    "min": ("time", 60.0, 0.0),
}


def dimension(unit: str) -> str:
    """The dimension of ``unit``."""
    try:
        return UNITS[unit][0]
    except KeyError:
        raise ConfigError(f"unit must be one of {sorted(UNITS)}; got {describe(unit)}") from None


def convert(values: np.ndarray, from_unit: str, to_unit: str) -> np.ndarray:
    """``values`` in ``from_unit`` expressed in ``to_unit`` (same dimension)."""
    d_from, d_to = dimension(from_unit), dimension(to_unit)
    if d_from != d_to:
        raise ConfigError(
            f"cannot convert {from_unit!r} ({d_from}) to {to_unit!r} ({d_to}): different dimensions"
        )
    _, a1, b1 = UNITS[from_unit]
    _, a2, b2 = UNITS[to_unit]
    canonical = np.asarray(values, dtype=np.float64) * a1 + b1
    return (canonical - b2) / a2
