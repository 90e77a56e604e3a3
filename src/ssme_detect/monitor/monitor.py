r"""The monitor: many streams of one chain, stepped sample by sample.

:class:`Monitor` keeps every stream's state in the rows of shared arrays
(:class:`~ssme_detect.monitor.rows.StreamRows`) and steps all streams that have a sample
in one call of the generator's and the detector's step
(:meth:`~ssme_detect.residuals.ResidualGenerator.step`,
:meth:`~ssme_detect.detect.SequentialDetector.step_streams`): a test stand's fleet sampled
together costs one vectorised step per tick. Samples that are not simply the next one
follow the :class:`~ssme_detect.monitor.policy.SamplePolicy`; every step is the batch
pipeline's (:meth:`~ssme_detect.monitor.chain.Chain.batch`), so a regular record gives
its alarms and diagnoses exactly.

Latency is the time from a call of :meth:`Monitor.push` (or :meth:`Monitor.push_many`)
to its return, charged to every sample of the call; :meth:`Monitor.heartbeat` reports its
percentiles since the last heartbeat (over the last :data:`LATENCY_WINDOW` samples).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.monitor.chain import Chain
from ssme_detect.monitor.episodes import Episode, Episodes
from ssme_detect.monitor.events import Event
from ssme_detect.monitor.parse import Sample
from ssme_detect.monitor.policy import SamplePolicy
from ssme_detect.monitor.rows import StreamRows
from ssme_detect.monitor.windows import Window

__all__ = ["LATENCY_WINDOW", "Monitor"]

LATENCY_WINDOW = 1_000_000
"""Most sample latencies kept between heartbeats (memory stays bounded without them)."""


@dataclass
class _Stream:
    engine: str
    slot: int
    t0: float
    t_last: float  # last accepted (queued or processed) time
    k: int  # index of the last accepted sample
    origin: int
    episodes: Episodes
    wall0: float | None = None
    samples: int = 0
    alarms: int = 0
    issues: dict[str, int] = field(default_factory=dict)
    skip_until: float | None = None
    skipped: int = 0


@dataclass
class _Step:
    stream: _Stream
    k: int
    t: float
    u: np.ndarray
    y: np.ndarray
    s: np.ndarray
    missing: bool
    fresh: bool


def _event(kind: str, st: _Stream | str, t: float | None, k: int | None, **detail: Any) -> Event:
    return Event(kind, st if isinstance(st, str) else st.engine, t, k, detail)


class Monitor:
    """Run a :class:`~ssme_detect.monitor.chain.Chain` on live streams (module docstring).

    Parameters
    ----------
    chain
        What every stream runs.
    policy
        Tolerances for samples that are not the next one.
    clock
        Wall clock for latency (seconds; :func:`time.perf_counter` by default).
    """

    def __init__(
        self,
        chain: Chain,
        *,
        policy: SamplePolicy | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if not isinstance(chain, Chain):
            raise ConfigError(f"chain must be a Chain; got {describe(chain)}")
        self.chain = chain
        self.policy = policy if policy is not None else SamplePolicy()
        if not isinstance(self.policy, SamplePolicy):
            raise ConfigError(f"policy must be a SamplePolicy; got {describe(policy)}")
        self.clock = clock
        d = chain.diagnoser
        self._m, self._p, self._q = len(chain.inputs), len(chain.outputs), chain.n_schedule
        ring = 1 + (max(d.reach + d.lead, d.length) if d is not None else 1)
        self._rows = self._new_rows(ring)
        self._streams: dict[str, _Stream] = {}
        self._latency: deque[float] = deque(maxlen=LATENCY_WINDOW)

    def _new_rows(self, ring: int, capacity: int = 4) -> StreamRows:
        c = self.chain
        n = c.generator.model.n_states
        return StreamRows(n, self._m, self._p, self._q, c.detector, ring, capacity)

    # -- public -----------------------------------------------------------------------
    @property
    def engines(self) -> tuple[str, ...]:
        """The streams seen, in order of arrival."""
        return tuple(self._streams)

    def status(self, engine: str) -> str:
        """``none`` while healthy, ``pending`` while a window fills, else the last
        diagnosis (``alarm`` without a diagnoser)."""
        return self._stream(engine).episodes.status

    def push(self, sample: Sample, *, arrival: float | None = None) -> list[Event]:
        """One sample; the events it causes. ``arrival`` (wall-clock seconds) enables
        the late-sample check."""
        return self.push_many([sample], arrival=arrival)

    def push_many(self, samples: Sequence[Sample], *, arrival: float | None = None) -> list[Event]:
        """Several samples (typically one tick of a fleet), stepped together."""
        start = self.clock()
        events: list[Event] = []
        queued: dict[int, list[_Step]] = {}
        n_real = 0
        for smp in samples:
            if not isinstance(smp, Sample):
                raise ConfigError(f"samples must be Sample objects; got {describe(smp)}")
            got = self._accept(smp, arrival, events)
            for step in got:
                queued.setdefault(step.stream.slot, []).append(step)
            n_real += bool(got)
        depth = max((len(v) for v in queued.values()), default=0)
        for r in range(depth):
            self._advance([v[r] for v in queued.values() if len(v) > r], events)
        took = self.clock() - start
        self._latency.extend([took] * n_real)
        return events

    def finish(self, engine: str | None = None) -> list[Event]:
        """End a stream (every stream by default): an open window is diagnosed "pending",
        and an ``end`` event gives the stream's counts."""
        names = list(self._streams) if engine is None else [engine]
        events: list[Event] = []
        for name in names:
            st = self._stream(name)
            if st.k >= st.origin:
                events += self._close(st)
            events.append(_event(
                "end", st, st.t_last, st.k, samples=st.samples, alarms=st.alarms,
                status=st.episodes.status, issues=dict(st.issues),
            ))  # fmt: skip
        return events

    def heartbeat(self, t_s: float | None = None) -> Event:
        """Every stream's status and the latency since the last heartbeat [ms]."""
        lat = np.asarray(self._latency) * 1e3
        self._latency.clear()
        stats: dict[str, float] = {"n": int(lat.size)}
        if lat.size:
            stats.update(
                p50=float(np.percentile(lat, 50)),
                p99=float(np.percentile(lat, 99)),
                max=float(lat.max()),
            )
        return Event("heartbeat", None, t_s, None, {
            "streams": len(self._streams),
            "status": {e: s.episodes.status for e, s in self._streams.items()},
            "alarms": sum(s.alarms for s in self._streams.values()),
            "latency_ms": stats,
        })  # fmt: skip

    def latencies(self) -> np.ndarray:
        """The latency [s] of every sample since the last heartbeat (the last
        :data:`LATENCY_WINDOW` of them)."""
        return np.asarray(self._latency)

    # -- the policy -------------------------------------------------------------------
    def _stream(self, engine: str) -> _Stream:
        if engine not in self._streams:
            raise ConfigError(
                f"engine must be one of the streams {list(self._streams)}; got {engine!r}"
            )
        return self._streams[engine]

    def _issue(self, st: _Stream, kind: str) -> None:
        st.issues[kind] = st.issues.get(kind, 0) + 1

    def _schedule(self, t: float, given: np.ndarray) -> np.ndarray:
        if self.chain.schedule_of is not None:
            return np.asarray(self.chain.schedule_of(np.array([t])), float).reshape(-1)
        return given

    def _accept(self, smp: Sample, arrival: float | None, events: list[Event]) -> list[_Step]:
        s = self._schedule(smp.t_s, smp.schedule)
        if smp.u.shape != (self._m,) or smp.y.shape != (self._p,) or s.shape != (self._q,):
            raise ConfigError(
                f"a sample must carry {self._m} inputs, {self._p} outputs and {self._q} "
                f"scheduling variables; got {describe(smp.u)}, {describe(smp.y)}, {describe(s)}"
            )
        lacking = self._lacking(smp.u, smp.y, s)
        st = self._streams.get(smp.engine)
        if st is None:
            return self._first(smp, s, lacking, arrival, events)
        if st.skip_until is not None:  # resumed from a checkpoint
            if smp.t_s <= st.skip_until + self.chain.dt / 2:
                st.skipped += 1
                return []
            events.append(_event("resumed", st, smp.t_s, st.k + 1, already_seen=st.skipped))
            st.skip_until = None
        where, gap = self.policy.place(smp.t_s, st.t_last, self.chain.dt)
        if where in ("duplicate", "out_of_order"):
            self._issue(st, where)
            k = st.k if where == "duplicate" else None
            events.append(_event(where, st, smp.t_s, k, last_t_s=st.t_last, policy="dropped"))
            return []
        steps: list[_Step] = []
        if where == "restart":
            self._issue(st, "restart")
            events += self._close(st)
            st.origin = st.k + gap + 1
            st.episodes = self.chain.episodes(st.origin)
            st.k = st.origin - 1
            events.append(_event(
                "restart", st, smp.t_s, st.origin, missing=gap, max_gap=self.policy.max_gap,
                policy="the stream starts over (fresh state)",
            ))  # fmt: skip
        elif where == "gap":
            self._issue(st, "gap")
            events.append(_event(
                "gap", st, smp.t_s, st.k + 1, missing=gap, policy="held; residual skipped"
            ))  # fmt: skip
            nan_u, nan_y, nan_s = (np.full(n, np.nan) for n in (self._m, self._p, self._q))
            base = st.t_last
            for j in range(1, gap + 1):
                tj = base + j * self.chain.dt
                st.k += 1
                st.t_last = tj
                steps.append(_Step(st, st.k, tj, nan_u, nan_y, self._schedule(tj, nan_s),
                                   True, False))  # fmt: skip
        if lacking:
            self._issue(st, "missing_value")
            events.append(_event(
                "missing_value", st, smp.t_s, st.k + 1, channels=lacking,
                policy="held; residual skipped",
            ))  # fmt: skip
        if arrival is not None and math.isfinite(self.policy.late_after):
            if st.wall0 is None:
                st.wall0 = arrival - (smp.t_s - st.t0)
            late = self.policy.lateness(arrival, st.wall0, smp.t_s, st.t0)
            if late is not None:
                self._issue(st, "late")
                events.append(_event("late", st, smp.t_s, st.k + 1, late_s=late,
                                     policy="processed"))  # fmt: skip
        steps.append(self._step(st, smp, s, fresh=where == "restart"))
        return steps

    def _first(
        self,
        smp: Sample,
        s: np.ndarray,
        lacking: list[str],
        arrival: float | None,
        events: list[Event],
    ) -> list[_Step]:
        if lacking:
            events.append(_event(
                "missing_value", smp.engine, smp.t_s, None, channels=lacking,
                policy="dropped: a stream starts at its first complete sample",
            ))  # fmt: skip
            return []
        slot = len(self._streams)
        self._rows.fit(slot + 1)
        st = _Stream(smp.engine, slot, smp.t_s, smp.t_s, -1, 0, self.chain.episodes(0))
        st.wall0 = arrival
        self._streams[smp.engine] = st
        events.append(_event("start", st, smp.t_s, 0))
        return [self._step(st, smp, s, fresh=True)]

    def _lacking(self, u: np.ndarray, y: np.ndarray, s: np.ndarray) -> list[str]:
        c = self.chain
        names = [*c.inputs, *c.outputs, *c.schedule]
        vals = np.concatenate([u, y, s if c.schedule else np.zeros(0)])
        return [n for n, v in zip(names, vals, strict=True) if math.isnan(v)]

    def _step(self, st: _Stream, smp: Sample, s: np.ndarray, *, fresh: bool) -> _Step:
        st.k += 1
        st.t_last = smp.t_s
        st.samples += 1
        missing = bool(np.isnan(smp.u).any() or np.isnan(smp.y).any() or np.isnan(s).any())
        return _Step(st, st.k, smp.t_s, smp.u, smp.y, s, missing, fresh)

    # -- one vectorised step ----------------------------------------------------------
    def _advance(self, steps: list[_Step], events: list[Event]) -> None:
        c, rows, a = self.chain, self._rows, self._rows.a
        idx = np.array([s.stream.slot for s in steps])
        k = np.array([s.k for s in steps])
        u = np.stack([s.u for s in steps])
        y = np.stack([s.y for s in steps])
        sch = np.stack([s.s for s in steps]) if self._q else np.zeros((len(steps), 0))
        missing = np.array([s.missing for s in steps])
        u = np.where(np.isnan(u), a["last_u"][idx], u)
        fill = a["last_y"][idx] if c.output_fill is None else c.output_fill
        y = np.where(np.isnan(y), fill, y)
        sch = np.where(np.isnan(sch), a["last_s"][idx], sch)
        fresh = np.array([s.fresh for s in steps])
        if fresh.any():  # a new stream, or one that starts over
            fi = idx[fresh]
            a["x"][fi], a["yhat"][fi] = c.generator.initial_state(
                fi.size, sch[fresh] if self._q else None
            )
            for key, val in c.detector.new_state(fi.size).items():
                rows.det[key][fi] = val
        x, yh = a["x"][idx], a["yhat"][idx]
        _, res = c.generator.step(x, yh, u, y, sch if self._q else None)
        a["x"][idx], a["yhat"][idx] = x, yh
        origin = np.array([s.stream.origin for s in steps])
        res = np.where((missing | (k - origin < c.startup))[:, None], np.nan, res)
        a["last_u"][idx], a["last_y"][idx], a["last_s"][idx] = u, y, sch
        before = {key: val[idx] for key, val in rows.det.items()}  # rows gathered: a copy
        # step_streams returns a new state and leaves ``before`` as it was (tests/detect/
        # test_step_streams.py), which alarm_info reads
        new, stat, alarm, _ = c.detector.step_streams(before, res)
        for key, val in new.items():
            rows.det[key][idx] = val
        pos = k % rows.ring
        a["ring_t"][idx, pos] = [s.t for s in steps]
        a["ring_u"][idx, pos], a["ring_y"][idx, pos] = u, y
        a["ring_s"][idx, pos], a["ring_r"][idx, pos] = sch, res
        for i, step in enumerate(steps):
            st = step.stream
            hit = bool(alarm[i])
            if not hit and st.episodes.open is None:
                continue
            st.alarms += hit
            got = st.episodes.advance(step.k, hit, self._onset_fn(st), self._diagnose_fn(st))
            for what, ep in got:
                if what == "open":
                    events.append(_event(
                        "alarm", st, step.t, step.k, statistic=float(stat[i]),
                        detector=c.detector.name, episode=ep.alarm,
                        **c.detector.alarm_info(before, i),
                    ))  # fmt: skip
                elif what != "alarm":  # an alarm in an open episode is counted in it
                    events.append(self._episode_event(st, what, ep, step.k))
            del st.episodes.closed[:-1]

    def _close(self, st: _Stream) -> list[Event]:
        """An open episode of ``st`` closed "pending" (its stream ends or starts over)."""
        got = st.episodes.finish(st.k, self._onset_fn(st))
        return [self._episode_event(st, what, ep, st.k) for what, ep in got]

    def _episode_event(self, st: _Stream, what: str, ep: Episode, k: int) -> Event:
        t = float(self._rows.a["ring_t"][st.slot, k % self._rows.ring])
        common = {"alarm": ep.alarm, "onset": ep.onset, "start": ep.start}
        if what == "onset":
            d = self.chain.diagnoser
            end = ep.start + (d.length if d is not None else 1) - 1
            return _event("onset", st, t, k, **common, window_end=end, status="pending")
        detail = {**common, "complete": ep.complete, "alarms": len(ep.alarms)}
        return _event("diagnosis", st, t, k, **detail, **(ep.diagnosis or {}))

    def _onset_fn(self, st: _Stream) -> Callable[[int], int]:
        d, rows = self.chain.diagnoser, self._rows

        def onset(end: int) -> int:
            if d is None:  # pragma: no cover - an onset is asked only with a diagnoser
                return -1
            first = max(st.origin, end - d.reach + 1)
            r = rows.a["ring_r"][st.slot, rows.positions(first, end)]
            return first + int(d.onset(r, end - first))

        return onset

    def _diagnose_fn(self, st: _Stream) -> Callable[[Episode], dict[str, Any]]:
        d, rows = self.chain.diagnoser, self._rows

        def diagnose(ep: Episode) -> dict[str, Any]:
            pos = rows.positions(ep.start, ep.start + (d.length if d is not None else 1) - 1)
            t, u, y, s, r = (rows.a[n][st.slot, pos] for n in
                             ("ring_t", "ring_u", "ring_y", "ring_s", "ring_r"))  # fmt: skip
            w = Window(t, u, y, s, r, ep.alarm, ep.onset, ep.start, self.chain.dt)
            return self.chain.diagnose(ep, w)

        return diagnose

    # -- checkpoints (monitor.checkpoint reads and writes these) ----------------------
    def state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The monitor's whole state: a JSON document and arrays."""
        streams = []
        for st in self._streams.values():
            ep = st.episodes
            streams.append({
                "engine": st.engine, "slot": st.slot, "t0": st.t0, "t_last": st.t_last,
                "k": st.k, "origin": st.origin, "samples": st.samples, "alarms": st.alarms,
                "issues": st.issues, "open": None if ep.open is None else ep.open.to_json(),
                "last": ep.closed[-1].to_json() if ep.closed else None,
            })  # fmt: skip
        doc = {"streams": streams, "ring": self._rows.ring}
        return doc, self._rows.saved(len(streams))

    def restore(self, doc: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Take the state :meth:`state` gave (checked by :mod:`~ssme_detect.monitor.checkpoint`);
        each stream then skips the samples it had processed."""
        streams = doc["streams"]
        rows = self._new_rows(self._rows.ring, max(4, len(streams)))
        rows.load(arrays, len(streams))
        restored = {}
        for s in streams:
            ep = self.chain.episodes(int(s["origin"]))
            ep.open = None if s["open"] is None else _episode(s["open"])
            ep.closed = [] if s["last"] is None else [_episode(s["last"])]
            st = _Stream(
                str(s["engine"]), int(s["slot"]), float(s["t0"]), float(s["t_last"]),
                int(s["k"]), int(s["origin"]), ep, None, int(s["samples"]), int(s["alarms"]),
                {str(k): int(v) for k, v in s["issues"].items()},
            )  # fmt: skip
            st.skip_until = st.t_last
            restored[st.engine] = st
        self._rows, self._streams = rows, restored


def _episode(d: dict[str, Any]) -> Episode:
    return Episode(
        int(d["alarm"]), int(d["onset"]), int(d["start"]), bool(d["complete"]),
        d["diagnosis"], [int(a) for a in d["alarms"]],
    )  # fmt: skip
