"""Driving a monitor from lines of text: pacing, heartbeats, checkpoints, event output.

:class:`Runner` parses each line (:class:`~ssme_detect.monitor.parse.Columns`), pushes the
sample, and writes every event as one JSON line. A replay pushes the samples of one time
stamp (a fleet's tick) together and, at a finite ``speed``, waits until the sample's time
divided by the speed has passed on the wall clock. A heartbeat is written every
``heartbeat_s`` seconds of data time, and the checkpoint every ``checkpoint_every``
seconds of wall time and when the runner stops (before the streams are finished, so
that a resumed monitor continues the open windows).
"""

from __future__ import annotations

import heapq
import json
import math
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from ssme_detect.monitor.checkpoint import save_checkpoint
from ssme_detect.monitor.events import Event
from ssme_detect.monitor.monitor import Monitor
from ssme_detect.monitor.parse import Columns, Sample

__all__ = ["Runner"]


class Runner:
    """Lines in, JSON-line events out (module docstring).

    Parameters
    ----------
    monitor
        The monitor to drive.
    write
        Receives each event's JSON line (without the newline).
    speed
        Replay speed (``inf``: as fast as possible).
    heartbeat_s
        Data seconds between heartbeats (None: only at the end).
    checkpoint, checkpoint_every
        Where and how often (wall seconds) to save the state (None: never).
    """

    def __init__(
        self,
        monitor: Monitor,
        write: Callable[[str], None],
        *,
        speed: float = math.inf,
        heartbeat_s: float | None = None,
        checkpoint: Path | None = None,
        checkpoint_every: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.monitor = monitor
        self._write = write
        self.speed = speed
        self.heartbeat_s = heartbeat_s
        self.checkpoint = checkpoint
        self.checkpoint_every = checkpoint_every
        self._clock, self._sleep = clock, sleep
        self._wall0: float | None = None
        self._t0: float | None = None
        self._next_beat: float | None = None
        self._last_save = clock()
        self.counts: dict[str, int] = {}
        self.summary: dict[str, dict[str, Any]] = {}
        self._refused: dict[Columns, int] = {}

    def emit(self, events: Iterable[Event]) -> None:
        """Write events, one JSON line each."""
        for e in events:
            doc = e.to_json()
            self.counts[e.kind] = self.counts.get(e.kind, 0) + 1
            if e.engine is not None and e.kind in ("alarm", "diagnosis", "end"):
                one = self.summary.setdefault(e.engine, {})
                if e.kind == "alarm":
                    one.setdefault("first_alarm", doc)
                else:
                    one[e.kind] = doc
            self._write(json.dumps(doc, allow_nan=False))

    def line(self, columns: Columns, text: str, *, arrival: float | None = None) -> None:
        """One line of a live source: a header, a sample or a malformed line."""
        got = self._parse(columns, text)
        if got is not None:
            self._push([got], arrival)

    def lines(self, columns: Columns, texts: Iterable[str]) -> None:
        """Lines of a recorded run: samples of one time stamp pushed together, paced."""
        self.replay([(columns, texts)])

    def replay(self, sources: Sequence[tuple[Columns, Iterable[str]]]) -> None:
        """Several recorded runs (each with its own columns) merged by time into one fleet:
        the samples of one time stamp pushed together, paced."""
        streams = [self._samples(cols, texts) for cols, texts in sources]
        tick: list[Sample] = []
        for got in heapq.merge(*streams, key=lambda smp: smp.t_s):
            if tick and got.t_s != tick[0].t_s:
                self._push(tick, None)
                tick = []
            tick.append(got)
        if tick:
            self._push(tick, None)

    def _samples(self, columns: Columns, texts: Iterable[str]) -> Iterator[Sample]:
        for text in texts:
            got = self._parse(columns, text)
            if got is not None:
                yield got

    def _parse(self, columns: Columns, text: str) -> Sample | None:
        if not text.strip():
            return None
        if not columns.has_header and not text.lstrip().startswith("{"):
            if columns in self._refused:  # its header was refused: its rows cannot be read
                self._refused[columns] += 1
                return None
            why = columns.header(text)
            if why is not None:
                self._refused[columns] = 0
                bad = {"line": text[:200], "reason": why}
                self.emit([Event("malformed", None, None, None, bad)])
            return None
        got = columns.parse(text)
        if isinstance(got, str):
            self.emit([Event("malformed", None, None, None, {"line": text[:200], "reason": got})])
            return None
        return got

    def _push(self, samples: list[Sample], arrival: float | None) -> None:
        t = samples[0].t_s
        if math.isfinite(self.speed):
            if self._wall0 is None or self._t0 is None:
                self._wall0, self._t0 = self._clock(), t
            wait = self._wall0 + (t - self._t0) / self.speed - self._clock()
            if wait > 0:
                self._sleep(wait)
        events = self.monitor.push_many(samples, arrival=arrival)
        self.emit(events)
        if self.heartbeat_s is not None:
            if self._next_beat is None:
                self._next_beat = t + self.heartbeat_s
            elif t >= self._next_beat:
                self.emit([self.monitor.heartbeat(t)])
                self._next_beat = t + self.heartbeat_s
        if self.checkpoint is not None and self._clock() - self._last_save >= self.checkpoint_every:
            self.save()

    def save(self) -> None:
        """Write the checkpoint now (if there is one)."""
        if self.checkpoint is not None:
            save_checkpoint(self.monitor, self.checkpoint)
            self._last_save = self._clock()

    def close(self) -> None:
        """The input ended: save, finish every stream, write a last heartbeat."""
        self.save()
        for n in self._refused.values():
            if n:
                why = f"{n} lines after a refused header, unreadable without one: dropped"
                self.emit([Event("malformed", None, None, None, {"reason": why, "lines": n})])
        self._refused = {k: 0 for k in self._refused}
        self.emit(self.monitor.finish())
        self.emit([self.monitor.heartbeat()])
