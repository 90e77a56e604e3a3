r"""The monitor: many streams of one chain, stepped sample by sample.

:class:`Monitor` keeps every stream's state in rows of shared arrays (the generator's
:math:`x, \hat y`, the detector's statistic, a ring of the last samples for the onset and
the window) and steps all streams that have a sample in one call of the generator's
and the detector's step (:meth:`~ssme_detect.residuals.ResidualGenerator.step`,
:meth:`~ssme_detect.detect.SequentialDetector.step_streams`): a test stand's fleet
sampled together costs one vectorised step per tick. Samples that are not simply the
next one follow the :class:`~ssme_detect.monitor.policy.SamplePolicy`; every step is the
batch pipeline's (:meth:`~ssme_detect.monitor.chain.Chain.batch`), so a regular record
gives its alarms and diagnoses exactly.

Latency is the time from a call of :meth:`Monitor.push` (or :meth:`Monitor.push_many`)
to its return, charged to every sample of the call; :meth:`Monitor.heartbeat` reports
its percentiles since the last heartbeat (over the last :data:`LATENCY_WINDOW` samples).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.monitor.chain import Chain
from ssme_detect.monitor.episodes import Episode, Episodes
from ssme_detect.monitor.events import Event
from ssme_detect.monitor.parse import Sample
from ssme_detect.monitor.policy import SamplePolicy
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
        gen, d = chain.generator, chain.diagnoser
        self._m, self._p, self._q = len(chain.inputs), len(chain.outputs), chain.n_schedule
        self._n = gen.model.n_states
        self._ring = 1 + (max(d.reach + d.lead, d.length) if d is not None else 1)
        self._streams: dict[str, _Stream] = {}
        self._cap = 0
        self._alloc(4)
        self._latency: deque[float] = deque(maxlen=LATENCY_WINDOW)

    # -- state arrays -----------------------------------------------------------------
    def _alloc(self, cap: int) -> None:
        old = self._cap
        c, m, p, q, n = self._ring, self._m, self._p, self._q, self._n

        def grow(a: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
            out = np.zeros((cap, *shape))
            if a is not None and old:
                out[:old] = a
            return out

        g = getattr
        self._x = grow(g(self, "_x", None), (n,))
        self._yhat = grow(g(self, "_yhat", None), (p,))
        self._last_u = grow(g(self, "_last_u", None), (m,))
        self._last_y = grow(g(self, "_last_y", None), (p,))
        self._last_s = grow(g(self, "_last_s", None), (q,))
        self._ring_t = grow(g(self, "_ring_t", None), (c,))
        self._ring_u = grow(g(self, "_ring_u", None), (c, m))
        self._ring_y = grow(g(self, "_ring_y", None), (c, p))
        self._ring_s = grow(g(self, "_ring_s", None), (c, q))
        self._ring_r = grow(g(self, "_ring_r", None), (c, p))
        fresh = self.chain.detector.new_state(cap)
        det = getattr(self, "_det", None)
        if det is not None and old:
            for key in fresh:
                fresh[key][:old] = det[key]
        self._det = fresh
        self._cap = cap

    # -- public -----------------------------------------------------------------------
    @property
    def engines(self) -> tuple[str, ...]:
        """The streams seen, in order of arrival."""
        return tuple(self._streams)

    def status(self, engine: str) -> str:
        """``none`` while healthy, ``pending`` while a window fills, else the last
        diagnosis (``alarm`` without a diagnoser)."""
        if engine not in self._streams:
            raise ConfigError(
                f"engine must be one of the streams {list(self._streams)}; got {engine!r}"
            )
        return self._streams[engine].episodes.status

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
            st = self._streams.get(name)
            if st is None:
                raise ConfigError(
                    f"engine must be one of the streams {list(self._streams)}; got {name!r}"
                )
            if st.k >= st.origin:
                for what, ep in st.episodes.finish(st.k, self._onset_fn(st)):
                    events.append(self._episode_event(st, what, ep, st.k))
            events.append(
                Event(
                    "end",
                    st.engine,
                    st.t_last,
                    st.k,
                    {
                        "samples": st.samples,
                        "alarms": st.alarms,
                        "status": st.episodes.status,
                        "issues": dict(st.issues),
                    },
                )
            )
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
        return Event(
            "heartbeat",
            None,
            t_s,
            None,
            {
                "streams": len(self._streams),
                "status": {e: s.episodes.status for e, s in self._streams.items()},
                "alarms": sum(s.alarms for s in self._streams.values()),
                "latency_ms": stats,
            },
        )

    def latencies(self) -> np.ndarray:
        """The latency [s] of every sample since the last heartbeat (the last
        :data:`LATENCY_WINDOW` of them)."""
        return np.asarray(self._latency)

    # -- the policy -------------------------------------------------------------------
    def _issue(self, st: _Stream, kind: str) -> None:
        st.issues[kind] = st.issues.get(kind, 0) + 1

    def _new_stream(self, smp: Sample) -> _Stream:
        slot = len(self._streams)
        if slot >= self._cap:
            self._alloc(2 * self._cap)
        st = _Stream(smp.engine, slot, smp.t_s, smp.t_s, -1, 0, self.chain.episodes(0))
        self._streams[smp.engine] = st
        return st

    def _schedule(self, smp: Sample) -> np.ndarray:
        if self.chain.schedule_of is not None:
            return np.asarray(self.chain.schedule_of(np.array([smp.t_s])), float).reshape(-1)
        return smp.schedule

    def _accept(self, smp: Sample, arrival: float | None, events: list[Event]) -> list[_Step]:
        dt = self.chain.dt
        s = self._schedule(smp)
        if smp.u.shape != (self._m,) or smp.y.shape != (self._p,) or s.shape != (self._q,):
            raise ConfigError(
                f"a sample must carry {self._m} inputs, {self._p} outputs and {self._q} "
                f"scheduling variables; got {describe(smp.u)}, {describe(smp.y)}, {describe(s)}"
            )
        lacking = self._lacking(smp.u, smp.y, s)
        st = self._streams.get(smp.engine)
        if st is None:
            if lacking:
                events.append(
                    Event(
                        "missing_value",
                        smp.engine,
                        smp.t_s,
                        None,
                        {
                            "channels": lacking,
                            "policy": "dropped: a stream starts at its first complete sample",
                        },
                    )
                )
                return []
            st = self._new_stream(smp)
            if arrival is not None:
                st.wall0 = arrival
            events.append(Event("start", st.engine, smp.t_s, 0, {}))
            return [self._step(st, smp, s, fresh=True)]
        if st.skip_until is not None:
            if smp.t_s <= st.skip_until + dt / 2:
                st.skipped += 1
                return []
            events.append(
                Event(
                    "resumed",
                    st.engine,
                    smp.t_s,
                    st.k + 1,
                    {
                        "already_seen": st.skipped,
                    },
                )
            )
            st.skip_until = None
        d = smp.t_s - st.t_last
        if abs(d) < dt / 2:
            self._issue(st, "duplicate")
            events.append(Event("duplicate", st.engine, smp.t_s, st.k, {"policy": "dropped"}))
            return []
        if d < 0:
            self._issue(st, "out_of_order")
            events.append(
                Event(
                    "out_of_order",
                    st.engine,
                    smp.t_s,
                    None,
                    {
                        "last_t_s": st.t_last,
                        "policy": "dropped",
                    },
                )
            )
            return []
        steps: list[_Step] = []
        gap = round(d / dt) - 1
        if gap > self.policy.max_gap:
            self._issue(st, "restart")
            for what, ep in st.episodes.finish(st.k, self._onset_fn(st)):
                events.append(self._episode_event(st, what, ep, st.k))
            st.origin = st.k + gap + 1
            st.episodes = self.chain.episodes(st.origin)
            st.k = st.origin - 1
            events.append(
                Event(
                    "restart",
                    st.engine,
                    smp.t_s,
                    st.origin,
                    {
                        "missing": gap,
                        "max_gap": self.policy.max_gap,
                        "policy": "the stream starts over (fresh state)",
                    },
                )
            )
            fresh = True
        else:
            if gap > 0:
                self._issue(st, "gap")
                events.append(
                    Event(
                        "gap",
                        st.engine,
                        smp.t_s,
                        st.k + 1,
                        {
                            "missing": gap,
                            "policy": "held; residual skipped",
                        },
                    )
                )
                nan_u, nan_y = np.full(self._m, np.nan), np.full(self._p, np.nan)
                for j in range(1, gap + 1):
                    tj = st.t_last + j * dt
                    sj = (
                        self._schedule(
                            Sample(st.engine, tj, nan_u, nan_y, np.full(self._q, np.nan))
                        )
                        if self.chain.schedule_of is not None
                        else np.full(self._q, np.nan)
                    )
                    steps.append(self._synthetic(st, tj, nan_u, nan_y, sj))
            fresh = False
        if lacking:
            self._issue(st, "missing_value")
            events.append(
                Event(
                    "missing_value",
                    st.engine,
                    smp.t_s,
                    st.k + 1,
                    {
                        "channels": lacking,
                        "policy": "held; residual skipped",
                    },
                )
            )
        if arrival is not None and math.isfinite(self.policy.late_after):
            if st.wall0 is None:
                st.wall0 = arrival - (smp.t_s - st.t0)
            late = arrival - (st.wall0 + (smp.t_s - st.t0))
            if late > self.policy.late_after:
                self._issue(st, "late")
                events.append(
                    Event(
                        "late",
                        st.engine,
                        smp.t_s,
                        st.k + 1,
                        {
                            "late_s": late,
                            "policy": "processed",
                        },
                    )
                )
        steps.append(self._step(st, smp, s, fresh=fresh))
        return steps

    def _lacking(self, u: np.ndarray, y: np.ndarray, s: np.ndarray) -> list[str]:
        c = self.chain
        names = [*c.inputs, *c.outputs, *(c.schedule if c.schedule else ())]
        vals = np.concatenate([u, y, s if c.schedule else np.zeros(0)])
        return [n for n, v in zip(names, vals, strict=True) if math.isnan(v)]

    def _synthetic(
        self, st: _Stream, t: float, u: np.ndarray, y: np.ndarray, s: np.ndarray
    ) -> _Step:
        st.k += 1
        st.t_last = t
        return _Step(st, st.k, t, u, y, s, True, False)

    def _step(self, st: _Stream, smp: Sample, s: np.ndarray, *, fresh: bool) -> _Step:
        st.k += 1
        st.t_last = smp.t_s
        st.samples += 1
        missing = bool(np.isnan(smp.u).any() or np.isnan(smp.y).any() or np.isnan(s).any())
        return _Step(st, st.k, smp.t_s, smp.u, smp.y, s, missing, fresh)

    # -- one vectorised step ----------------------------------------------------------
    def _advance(self, steps: list[_Step], events: list[Event]) -> None:
        c = self.chain
        idx = np.array([s.stream.slot for s in steps])
        k = np.array([s.k for s in steps])
        u = np.stack([s.u for s in steps])
        y = np.stack([s.y for s in steps])
        sch = np.stack([s.s for s in steps]) if self._q else np.zeros((len(steps), 0))
        missing = np.array([s.missing for s in steps])
        u = np.where(np.isnan(u), self._last_u[idx], u)
        if c.output_fill is None:
            y = np.where(np.isnan(y), self._last_y[idx], y)
        else:
            y = np.where(np.isnan(y), c.output_fill, y)
        sch = np.where(np.isnan(sch), self._last_s[idx], sch)
        fresh = np.array([s.fresh for s in steps])
        if fresh.any():
            fi = idx[fresh]
            x0, y0 = c.generator.initial_state(fi.size, sch[fresh] if self._q else None)
            self._x[fi], self._yhat[fi] = x0, y0
            new = c.detector.new_state(fi.size)
            for key, val in new.items():
                self._det[key][fi] = val
        x, yh = self._x[idx], self._yhat[idx]
        _, res = c.generator.step(x, yh, u, y, sch if self._q else None)
        self._x[idx], self._yhat[idx] = x, yh
        origin = np.array([s.stream.origin for s in steps])
        res = np.where((missing | (k - origin < c.startup))[:, None], np.nan, res)
        self._last_u[idx], self._last_y[idx], self._last_s[idx] = u, y, sch
        before = {key: val[idx] for key, val in self._det.items()}
        new_state, stat, alarm, _ = c.detector.step_streams(
            {key: val.copy() for key, val in before.items()}, res
        )
        for key, val in new_state.items():
            self._det[key][idx] = val
        pos = k % self._ring
        t = np.array([s.t for s in steps])
        self._ring_t[idx, pos] = t
        self._ring_u[idx, pos], self._ring_y[idx, pos] = u, y
        self._ring_s[idx, pos], self._ring_r[idx, pos] = sch, res
        for i, step in enumerate(steps):
            st = step.stream
            hit = bool(alarm[i])
            if not hit and st.episodes.open is None:
                continue
            if hit:
                st.alarms += 1
            got = st.episodes.advance(step.k, hit, self._onset_fn(st), self._diagnose_fn(st))
            for what, ep in got:
                if what == "alarm":
                    continue  # an alarm inside an open episode: counted in its diagnosis
                if what == "open":
                    info = c.detector.alarm_info(before, i)
                    events.append(
                        Event(
                            "alarm",
                            st.engine,
                            step.t,
                            step.k,
                            {
                                "statistic": float(stat[i]),
                                "detector": c.detector.name,
                                "episode": ep.alarm,
                                **info,
                            },
                        )
                    )
                else:
                    events.append(self._episode_event(st, what, ep, step.k))
            if len(st.episodes.closed) > 1:
                del st.episodes.closed[:-1]

    def _episode_event(self, st: _Stream, what: str, ep: Episode, k: int) -> Event:
        t = float(self._ring_t[st.slot, k % self._ring])
        d = self.chain.diagnoser
        if what == "onset":
            end = ep.start + (d.length if d is not None else 1) - 1
            return Event(
                "onset",
                st.engine,
                t,
                k,
                {
                    "alarm": ep.alarm,
                    "onset": ep.onset,
                    "start": ep.start,
                    "window_end": end,
                    "status": "pending",
                },
            )
        detail: dict[str, Any] = {
            "alarm": ep.alarm,
            "onset": ep.onset,
            "start": ep.start,
            "complete": ep.complete,
            "alarms": len(ep.alarms),
        }
        detail.update(ep.diagnosis or {})
        return Event("diagnosis", st.engine, t, k, detail)

    def _rows(self, st: _Stream, first: int, last: int) -> np.ndarray:
        return np.arange(first, last + 1) % self._ring

    def _onset_fn(self, st: _Stream) -> Callable[[int], int]:
        d = self.chain.diagnoser

        def onset(end: int) -> int:
            if d is None:  # pragma: no cover - an onset is asked only with a diagnoser
                return -1
            first = max(st.origin, end - d.reach + 1)
            rows = self._ring_r[st.slot, self._rows(st, first, end)]
            return first + int(d.onset(rows, end - first))

        return onset

    def _diagnose_fn(self, st: _Stream) -> Callable[[Episode], dict[str, Any]]:
        def diagnose(ep: Episode) -> dict[str, Any]:
            d = self.chain.diagnoser
            length = d.length if d is not None else 1
            rows = self._rows(st, ep.start, ep.start + length - 1)
            j = st.slot
            w = Window(
                self._ring_t[j, rows],
                self._ring_u[j, rows],
                self._ring_y[j, rows],
                self._ring_s[j, rows],
                self._ring_r[j, rows],
                ep.alarm,
                ep.onset,
                ep.start,
                self.chain.dt,
            )
            return self.chain.diagnose(ep, w)

        return diagnose

    # -- checkpoints (monitor.checkpoint reads and writes these) ----------------------
    def state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The monitor's whole state: a JSON document and arrays."""
        streams = []
        for st in self._streams.values():
            ep = st.episodes
            last = ep.closed[-1].to_json() if ep.closed else None
            streams.append(
                {
                    "engine": st.engine,
                    "slot": st.slot,
                    "t0": st.t0,
                    "t_last": st.t_last,
                    "k": st.k,
                    "origin": st.origin,
                    "samples": st.samples,
                    "alarms": st.alarms,
                    "issues": st.issues,
                    "open": None if ep.open is None else ep.open.to_json(),
                    "last": last,
                }
            )
        doc = {"streams": streams, "ring": self._ring, "capacity": self._cap}
        n = len(self._streams)
        arrays = {
            name: getattr(self, f"_{name}")[:n]
            for name in (
                "x",
                "yhat",
                "last_u",
                "last_y",
                "last_s",
                "ring_t",
                "ring_u",
                "ring_y",
                "ring_s",
                "ring_r",
            )
        }
        arrays.update(
            {f"det.{k}": np.asarray(v[:n], dtype=np.float64) for k, v in self._det.items()}
        )
        return doc, arrays

    def restore(self, doc: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Take the state :meth:`state` gave (checked by :mod:`~ssme_detect.monitor.checkpoint`)."""
        streams = doc["streams"]
        n = len(streams)
        self._streams = {}
        self._cap = 0
        for name in (
            "_x",
            "_yhat",
            "_last_u",
            "_last_y",
            "_last_s",
            "_ring_t",
            "_ring_u",
            "_ring_y",
            "_ring_s",
            "_ring_r",
            "_det",
        ):
            if hasattr(self, name):
                delattr(self, name)
        self._alloc(max(4, n))
        for name in (
            "x",
            "yhat",
            "last_u",
            "last_y",
            "last_s",
            "ring_t",
            "ring_u",
            "ring_y",
            "ring_s",
            "ring_r",
        ):
            getattr(self, f"_{name}")[:n] = arrays[name]
        for key in self._det:
            self._det[key][:n] = arrays[f"det.{key}"].astype(self._det[key].dtype)
        for s in streams:
            ep = self.chain.episodes(int(s["origin"]))
            if s["open"] is not None:
                ep.open = _episode(s["open"])
            if s["last"] is not None:
                ep.closed = [_episode(s["last"])]
            st = _Stream(
                str(s["engine"]),
                int(s["slot"]),
                float(s["t0"]),
                float(s["t_last"]),
                int(s["k"]),
                int(s["origin"]),
                ep,
                None,
                int(s["samples"]),
                int(s["alarms"]),
                {str(k): int(v) for k, v in s["issues"].items()},
            )
            st.skip_until = st.t_last
            self._streams[st.engine] = st


def _episode(d: dict[str, Any]) -> Episode:
    return Episode(
        int(d["alarm"]),
        int(d["onset"]),
        int(d["start"]),
        bool(d["complete"]),
        d["diagnosis"],
        [int(a) for a in d["alarms"]],
    )


def replay(monitor: Monitor, samples: Iterable[Sample]) -> list[Event]:
    """Every event of ``samples`` pushed one by one, then the streams finished."""
    out: list[Event] = []
    for smp in samples:
        out.extend(monitor.push(smp))
    out.extend(monitor.finish())
    return out
