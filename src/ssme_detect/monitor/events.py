"""The events a monitor emits, one JSON object per line.

=================  ===============================================================
``start``          a stream's first sample (its engine id and time)
``alarm``          the detector alarmed and opened an episode (sample, statistic, the
                   detector's detail); alarms while an episode is open are counted in
                   its diagnosis (``alarms``), not reported one by one
``onset``          the onset estimate and the window it selects ("pending" until full)
``diagnosis``      the diagnoser's answer on the complete window (or "pending" at the
                   end of a stream whose window never completed)
``gap``            samples missing between two samples: held and skipped (policy)
``restart``        a gap longer than the policy allows: the stream starts over
``duplicate``      a sample at the time of the last one: dropped
``out_of_order``   a sample older than the last one: dropped
``late``           a sample that arrived later than its time says: processed
``malformed``      a line or value that is not a sample: dropped
``missing_value``  an input or output absent from a sample: held, the residual skipped
``resumed``        a stream continued from a checkpoint (samples already seen skipped)
``heartbeat``      every stream's status and the latency of the samples since the last
``end``            a stream's last sample
=================  ===============================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ssme_detect.core.fileio import to_jsonable

__all__ = ["KINDS", "Event"]

KINDS = (
    "start",
    "alarm",
    "onset",
    "diagnosis",
    "gap",
    "restart",
    "duplicate",
    "out_of_order",
    "late",
    "malformed",
    "missing_value",
    "resumed",
    "heartbeat",
    "end",
    "listening",
)


@dataclass(frozen=True)
class Event:
    """One event.

    Attributes
    ----------
    kind
        One of :data:`KINDS`.
    engine
        The stream's id (None for events of no stream: heartbeats, malformed lines).
    t_s
        The sample time the event belongs to (None where there is none).
    sample
        The sample index in the stream (None where there is none).
    detail
        Everything else, JSON-able.
    """

    kind: str
    engine: str | None = None
    t_s: float | None = None
    sample: int | None = None
    detail: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The JSON object of the event (non-finite numbers as null)."""
        out: dict[str, Any] = {"event": self.kind}
        if self.engine is not None:
            out["engine"] = self.engine
        if self.t_s is not None:
            out["t_s"] = self.t_s
        if self.sample is not None:
            out["sample"] = self.sample
        out.update(self.detail)
        return dict(to_jsonable(out))
