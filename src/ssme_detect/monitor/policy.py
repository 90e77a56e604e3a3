"""What a monitor does with samples that are not simply the next one.

Every stream is expected to bring one sample every ``dt`` seconds. A sample's time
:math:`t` is compared with the stream's last accepted time :math:`t_\\text{last}`, with a
tolerance of half an interval (:meth:`SamplePolicy.place`):

=============================  ==========================================================
:math:`t \\approx t_\\text{last} + dt`  the next sample: processed
:math:`|t - t_\\text{last}| < dt/2`    **duplicate**: dropped, event ``duplicate``
:math:`t < t_\\text{last} - dt/2`      **out of order**: dropped, event ``out_of_order``
                                       (the recursion cannot go back in time)
:math:`g` samples missing              **gap**, :math:`g \\le` ``max_gap``: the missing
                                       samples are stepped with the last inputs and outputs
                                       held, their residual is NaN (the detectors skip
                                       them, as they skip a dropout), event ``gap``
:math:`g >` ``max_gap``                **restart**: the stream starts over at this sample
                                       (fresh state, open windows closed as "pending"),
                                       event ``restart``
=============================  ==========================================================

A sample whose arrival (wall clock) is more than ``late_after`` seconds behind the time
its timestamp implies (the stream's first arrival plus :math:`t - t_0`) is processed and
reported **late**. A missing or non-numeric input or output is a **missing value**: the
last value is held and the sample's residual is NaN. A line that is no sample (bad CSV,
bad JSON, no time, a non-numeric time) is **malformed**: dropped, event ``malformed``.
None of them stops the monitor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ssme_detect.core.errors import ConfigError, describe

__all__ = ["SamplePolicy"]


@dataclass(frozen=True)
class SamplePolicy:
    """Tolerances of the policy above.

    Attributes
    ----------
    max_gap
        Most missing samples stepped over before a stream restarts.
    late_after
        Seconds of lateness before a sample is reported late (``inf``: never).
    """

    max_gap: int = 25
    late_after: float = math.inf

    def __post_init__(self) -> None:
        if isinstance(self.max_gap, bool) or not isinstance(self.max_gap, int) or self.max_gap < 0:
            raise ConfigError(f"max_gap must be an integer >= 0; got {describe(self.max_gap)}")
        if not (isinstance(self.late_after, int | float) and self.late_after > 0):
            raise ConfigError(f"late_after must be a number > 0; got {describe(self.late_after)}")

    def place(self, t: float, t_last: float, dt: float) -> tuple[str, int]:
        """Where a sample at ``t`` falls after one at ``t_last``: ``("next", 0)``,
        ``("duplicate", 0)``, ``("out_of_order", 0)``, ``("gap", g)`` or ``("restart", g)``
        with ``g`` the samples missing between them."""
        d = t - t_last
        if abs(d) < dt / 2:
            return "duplicate", 0
        if d < 0:
            return "out_of_order", 0
        g = round(d / dt) - 1
        if g == 0:
            return "next", 0
        return ("restart" if g > self.max_gap else "gap"), g

    def lateness(self, arrival: float, wall0: float, t: float, t0: float) -> float | None:
        """Seconds a sample arriving at ``arrival`` is late, if beyond ``late_after``
        (the stream's first sample, time ``t0``, arrived at ``wall0``)."""
        late = arrival - (wall0 + (t - t0))
        return late if late > self.late_after else None
