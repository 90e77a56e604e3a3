"""The monitor's latency and capacity, measured in one run against a filterpy peer.

The chain is the SSME's whole one: the shipped diagnoser's linked model (the state-space
model, eq. 12, scheduled on the requests), its front end's GLR as the detector, and the
diagnosis of every alarm's window. The peer runs the same chain with the residual from
filterpy's ``KalmanFilter`` (``predict`` + ``update`` on the linked model's matrices at
each sample's schedule), one filter object per stream, as a filterpy user would.

Reports, for both:

* per-sample latency on one stream (p50, p99, max over a fault-free and a faulty run: the
  max is the diagnosis sample);
* the number of concurrent streams one core sustains at the chain's rate (25 Hz for the
  SSME): the largest fleet whose tick (one sample of every stream) has p99 below one
  sample interval (40 ms), found by doubling then bisection;

and their ratios. Targets (issue 20): p99 < 1 ms on one stream, >= 200 streams per core.
BLAS and numba are held to one thread, so "per core" is one core.

Usage: ``python benchmarks/monitor_latency.py [--json FILE] [--ticks 100]``.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from ssme_detect.core.fileio import provenance, write_json  # noqa: E402


class PeerStream:
    """One stream of the peer chain: filterpy's KalmanFilter, then the same GLR and
    diagnoser (its onset and window from a plain list of the recent samples)."""

    def __init__(self, chain: Any) -> None:
        from filterpy.kalman import KalmanFilter

        from ssme_detect.detect import GLR

        self.chain = chain
        lm = chain.generator.model
        self.kf = KalmanFilter(dim_x=lm.n_states, dim_z=lm.n_outputs, dim_u=lm.n_inputs)
        self.kf.Q *= 1e-9
        det = chain.detector
        self.glr = GLR(det._chol @ det._chol.T, det.threshold, window=det.window)
        self.track = chain.episodes()
        self.keep = 1 + max(chain.diagnoser.reach + chain.diagnoser.lead, chain.diagnoser.length)
        self.rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.k = -1

    def push(self, t: float, u: np.ndarray, y: np.ndarray, s: np.ndarray) -> None:
        from ssme_detect.monitor.windows import Window

        mats = self.chain.generator.model.scheduled(s[None])
        kf = self.kf
        kf.F = mats.a0 + mats.gain[0] @ mats.c[0]
        kf.B, kf.H = mats.b[0], mats.c[0]
        kf.predict(u=(u - mats.u0[0]).reshape(-1, 1))
        kf.update((y - mats.y0[0]).reshape(-1, 1))
        res = np.asarray(kf.y, dtype=float).reshape(-1)
        self.k += 1
        self.rows.append((t, u, y, s, res))
        if len(self.rows) > self.keep:
            del self.rows[0]
        alarm = self.glr.update(res) is not None
        if alarm or self.track.open is not None:
            d = self.chain.diagnoser
            base = self.k - len(self.rows) + 1

            def onset(end: int) -> int:
                first = max(0, end - d.reach + 1)
                r = np.stack([row[4] for row in self.rows[first - base : end - base + 1]])
                return first + d.onset(r, end - first)

            def diagnose(ep: Any) -> dict[str, Any]:
                part = self.rows[ep.start - base : ep.start - base + d.length]
                cols = [np.stack([row[j] for row in part]) for j in range(5)]
                w = Window(cols[0], cols[1], cols[2], cols[3], cols[4], ep.alarm, ep.onset,
                           ep.start, self.chain.dt)  # fmt: skip
                return self.chain.diagnose(ep, w)

            self.track.advance(self.k, alarm, onset, diagnose)


def _records(diag: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Four 18 s runs (three fault-free, one stuck OPOV): t, u, y, schedule."""
    from ssme_detect.engine import Scenario, parse_faults, simulate_batch
    from ssme_detect.ssme.scenarios import draw_cases

    cases = draw_cases(["none"], 3, seed=5, duration=18.0)
    scen = [c.scenario() for c in cases]
    profiles = [c.profile for c in cases]
    scen.append(Scenario(profiles[0], parse_faults("opov-stuck:47.5@4"), seed=9))
    profiles.append(profiles[0])
    runs = simulate_batch(scen, duration=18.0)
    t = runs.t_s
    u = runs.select(["opov_cmd_deg", "fpov_cmd_deg"])
    y = runs.select(["pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm"])
    s = np.stack([np.stack(p.at(t), axis=-1) for p in profiles])
    return t, u, y, s


def _one_stream(
    push: Any, t: np.ndarray, u: np.ndarray, y: np.ndarray, s: np.ndarray
) -> np.ndarray:
    lat = []
    for run in (0, 3):  # a fault-free run, then the faulty one (its diagnosis)
        for k in range(t.size):
            t0 = time.perf_counter()
            push(run, k)
            lat.append(time.perf_counter() - t0)
    return np.asarray(lat) * 1e3


def _tick_p99(make: Any, n: int, ticks: int) -> float:
    """p99 [ms] of one tick of ``n`` streams over ``ticks`` ticks (after 5 of warm-up)."""
    tick = make(n)
    out = []
    for k in range(ticks + 5):
        t0 = time.perf_counter()
        tick(k)
        out.append(time.perf_counter() - t0)
    return float(np.percentile(np.asarray(out[5:]) * 1e3, 99))


def _capacity(make: Any, budget_ms: float, ticks: int) -> tuple[int, dict[int, float]]:
    seen: dict[int, float] = {}
    n, good = 25, 0
    while True:
        seen[n] = _tick_p99(make, n, ticks)
        if seen[n] >= budget_ms or n >= 6400:
            break
        good, n = n, 2 * n
    bad = n if seen[n] >= budget_ms else 2 * n
    while bad - good > max(5, good // 20):
        mid = (good + bad) // 2
        seen[mid] = _tick_p99(make, mid, ticks)
        good, bad = (mid, bad) if seen[mid] < budget_ms else (good, mid)
    return good, dict(sorted(seen.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--ticks", type=int, default=100, help="ticks timed per fleet size")
    args = ap.parse_args()
    from ssme_detect.ident.linked import ExtrapolationWarning
    from ssme_detect.monitor import Monitor, Sample
    from ssme_detect.ssme.diagnoser_training import default_diagnoser
    from ssme_detect.ssme.monitor import ssme_chain

    warnings.simplefilter("ignore", ExtrapolationWarning)
    diag = default_diagnoser()
    chain = ssme_chain(diag, schedule=("power_request_pct", "mr_request"))
    t, u, y, s = _records(diag)
    n_t = t.size
    samples = [[Sample("0", float(t[k]), u[r, k], y[r, k], s[r, k]) for k in range(n_t)]
               for r in range(4)]  # fmt: skip

    def ours_one() -> Any:
        mon = Monitor(chain)
        streams: dict[int, str] = {}

        def push(run: int, k: int) -> None:
            smp = samples[run][k]
            name = streams.setdefault(run, f"run{run}")
            mon.push(Sample(name, smp.t_s, smp.u, smp.y, smp.schedule))

        return push

    def peer_one() -> Any:
        peers: dict[int, PeerStream] = {}

        def push(run: int, k: int) -> None:
            p = peers.setdefault(run, PeerStream(chain))
            p.push(float(t[k]), u[run, k], y[run, k], s[run, k])

        return push

    _one_stream(ours_one(), t, u, y, s)  # compile and warm everything
    _one_stream(peer_one(), t, u, y, s)
    lat = {"ssme-detect": _one_stream(ours_one(), t, u, y, s),
           "filterpy": _one_stream(peer_one(), t, u, y, s)}  # fmt: skip

    def ours_fleet(n: int) -> Any:
        mon = Monitor(chain)
        names = [f"e{i}" for i in range(n)]

        def tick(k: int) -> None:
            j = k % n_t
            mon.push_many([
                Sample(names[i], float(t[j]) + 18.0 * (k // n_t), samples[i % 4][j].u,
                       samples[i % 4][j].y, samples[i % 4][j].schedule)
                for i in range(n)
            ])  # fmt: skip

        return tick

    def peer_fleet(n: int) -> Any:
        peers = [PeerStream(chain) for _ in range(n)]

        def tick(k: int) -> None:
            j = k % n_t
            for i, p in enumerate(peers):
                p.push(float(t[j]), u[i % 4, j], y[i % 4, j], s[i % 4, j])

        return tick

    budget = chain.dt * 1e3
    cap = {"ssme-detect": _capacity(ours_fleet, budget, args.ticks),
           "filterpy": _capacity(peer_fleet, budget, args.ticks)}  # fmt: skip
    rows = {}
    for who in ("ssme-detect", "filterpy"):
        x = lat[who]
        rows[who] = {
            "latency_ms": {
                "p50": float(np.percentile(x, 50)),
                "p99": float(np.percentile(x, 99)),
                "max": float(x.max()),
                "n": int(x.size),
            },
            "streams_per_core": cap[who][0],
            "tick_p99_ms": {str(k): v for k, v in cap[who][1].items()},
        }
    a, b = rows["ssme-detect"], rows["filterpy"]
    ratios = {
        "p99_latency_filterpy_over_ours": b["latency_ms"]["p99"] / a["latency_ms"]["p99"],
        "streams_ours_over_filterpy": a["streams_per_core"] / max(b["streams_per_core"], 1),
    }
    print(f"chain: SSME shipped diagnoser, GLR front end, one sample every {budget:g} ms")
    print(f"{'':14s}{'p50 ms':>9s}{'p99 ms':>9s}{'max ms':>9s}{'streams/core':>14s}")
    for who, r in rows.items():
        lm = r["latency_ms"]
        print(
            f"{who:14s}{lm['p50']:9.3f}{lm['p99']:9.3f}{lm['max']:9.2f}{r['streams_per_core']:14d}"
        )
    print(f"p99 latency, filterpy / ours: {ratios['p99_latency_filterpy_over_ours']:.2f}")
    print(f"streams per core, ours / filterpy: {ratios['streams_ours_over_filterpy']:.2f}")
    ok = a["latency_ms"]["p99"] < 1.0 and a["streams_per_core"] >= 200
    print(f"targets (p99 < 1 ms, >= 200 streams per core): {'met' if ok else 'NOT met'}")
    if args.json:
        cfg = {"benchmark": "monitor_latency", "ticks": args.ticks}
        write_json(args.json, {"results": rows, "ratios": ratios, "targets_met": ok,
                               "provenance": provenance(cfg)})  # fmt: skip


if __name__ == "__main__":
    main()
