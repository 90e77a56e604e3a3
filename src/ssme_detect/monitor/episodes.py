"""One stream's alarm episodes: alarm, onset, window, diagnosis; shared by stream and batch.

An alarm opens an *episode* when none is open: its onset is estimated ``delay`` samples
later, its window runs ``length`` samples from ``max(origin, onset - lead)``, and its
diagnosis is made on the window's last sample. Alarms while an episode is open are
reported but open no second one. :class:`Episodes` is that state machine for one stream;
:meth:`~ssme_detect.monitor.chain.Chain.batch` and :class:`~ssme_detect.monitor.Monitor`
both drive it, so a record gives the same episodes whether it is streamed or not.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Episode", "Episodes"]


@dataclass
class Episode:
    """An alarm and what followed it (sample indices of the stream; -1 where not yet).

    Attributes
    ----------
    alarm, onset, start
        Alarm, onset estimate, first sample of the window.
    complete
        Whether the window was complete when it was diagnosed.
    diagnosis
        The diagnoser's answer (``{"label": "pending"}`` for an incomplete window; None
        until then, and without a diagnoser).
    """

    alarm: int
    onset: int = -1
    start: int = -1
    complete: bool = False
    diagnosis: dict[str, Any] | None = None
    alarms: list[int] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """The episode as plain JSON types."""
        return {
            "alarm": self.alarm,
            "onset": self.onset,
            "start": self.start,
            "complete": self.complete,
            "diagnosis": self.diagnosis,
            "alarms": list(self.alarms),
        }


OnsetFn = Callable[[int], int]
DiagnoseFn = Callable[[Episode], dict[str, Any]]


class Episodes:
    """The episode state machine of one stream (module docstring).

    Parameters
    ----------
    length, lead, delay
        The diagnoser's window (``length = 0``: no diagnoser, alarms only).
    origin
        The stream's first sample (windows never start before it).
    """

    def __init__(self, length: int, lead: int, delay: int, origin: int = 0) -> None:
        self.length, self.lead, self.delay, self.origin = length, lead, delay, origin
        self.open: Episode | None = None
        self.closed: list[Episode] = []

    @property
    def status(self) -> str:
        """``none`` (no episode yet), ``pending`` (one open) or the last diagnosis' label
        (``alarm`` without a diagnoser)."""
        if self.open is not None:
            return "pending"
        if not self.closed:
            return "none"
        last = self.closed[-1].diagnosis
        return "alarm" if last is None else str(last.get("label", "alarm"))

    def advance(
        self, k: int, alarmed: bool, onset: OnsetFn, diagnose: DiagnoseFn
    ) -> list[tuple[str, Episode]]:
        """Sample ``k`` (alarmed or not); returns ``(what, episode)`` for what happened:
        ``"open"``, ``"alarm"`` (in an open episode), ``"onset"``, ``"diagnosis"``."""
        out: list[tuple[str, Episode]] = []
        ep = self.open
        if alarmed:
            if ep is None:
                if self.length == 0:
                    done = Episode(k, alarms=[k])
                    self.closed.append(done)
                    return [("open", done)]
                ep = self.open = Episode(k, alarms=[k])
                out.append(("open", ep))
            else:
                ep.alarms.append(k)
                out.append(("alarm", ep))
        if ep is None:
            return out
        if ep.onset < 0 and k == ep.alarm + self.delay:
            self._place(ep, onset(k))
            out.append(("onset", ep))
        if ep.onset >= 0 and k >= ep.start + self.length - 1:
            ep.complete = True
            ep.diagnosis = diagnose(ep)
            self.closed.append(ep)
            self.open = None
            out.append(("diagnosis", ep))
        return out

    def finish(self, last: int, onset: OnsetFn) -> list[tuple[str, Episode]]:
        """The stream ended at sample ``last``: an open episode is placed (if it was not
        yet, from the residual up to ``last``) and closed as "pending"."""
        ep = self.open
        if ep is None:
            return []
        out: list[tuple[str, Episode]] = []
        if ep.onset < 0:
            self._place(ep, onset(last))
            out.append(("onset", ep))
        ep.diagnosis = {"label": "pending"}
        self.closed.append(ep)
        self.open = None
        out.append(("diagnosis", ep))
        return out

    def _place(self, ep: Episode, onset: int) -> None:
        ep.onset = int(onset)
        ep.start = max(self.origin, ep.onset - self.lead)
