"""Detector speed, measured in one run against filterpy on the same 4-output model.

Reports, side by side:

* per-sample streaming cost of CUSUM, SPRT, GLR (window 50) and the chi-square test
  (``update``, input checks included);
* batch throughput on 256 streams x 100,000 samples (``run``), counting each
  stream-sample;
* the streaming step of the deadbeat residual filter + CUSUM against filterpy's
  ``KalmanFilter.predict`` + ``update`` on the same 4-output, 2-input model, and their
  ratio ``stream_speedup_vs_filterpy``.

Targets (issue #4): batch >= 1e7 samples/s for CUSUM and SPRT; the streaming step at
least 2x faster than filterpy's predict+update.

Usage: ``python benchmarks/detect_speed.py [--json FILE] [--samples 100000]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ssme_detect.core.fileio import provenance, write_json
from ssme_detect.detect import CUSUM, GLR, SPRT, GaussianShift, NPThreshold
from ssme_detect.ident.alpha import AlphaStructure, random_alpha_model
from ssme_detect.residuals.generators import StateVariableFilter


def _per_sample(fn, n: int, repeats: int = 3) -> float:  # type: ignore[no-untyped-def]
    """Seconds per call of ``fn(k)``, best of ``repeats`` passes (the machine is shared)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--streams", type=int, default=256)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    cov = np.eye(4)
    shift = GaussianShift(np.full(4, 0.5), cov)
    dets = {
        "cusum": lambda: CUSUM(shift, 5.0),
        "sprt": lambda: SPRT(shift, 0.01, 0.01),
        "glr": lambda: GLR(cov, 20.0, window=50),
        "chi2": lambda: NPThreshold(cov, 1e-3),
    }
    r1 = rng.normal(size=(20_000, 4))
    for make in dets.values():  # compile / load the kernels before timing anything
        make().run(r1[None, :100])
    streaming = {}
    for name, make in dets.items():
        det = make()
        n = 2_000 if name == "glr" else 20_000
        streaming[name] = _per_sample(lambda k, det=det: det.update(r1[k]), n)
    batch = {}
    for name, make in dets.items():
        det = make()
        n = args.samples if name != "glr" else max(args.samples // 50, 1000)
        r = rng.normal(size=(args.streams, n, 4))
        best = float("inf")
        for _ in range(2):  # best of two: the machine is shared
            t0 = time.perf_counter()
            det.run(r)
            best = min(best, time.perf_counter() - t0)
        batch[name] = args.streams * n / best

    model = random_alpha_model(
        AlphaStructure((1, 1, 1, 1), 2), np.random.default_rng(1), spectral_radius=0.8
    )
    u = rng.normal(size=(20_000, 2))
    y = model.simulate(u) + 0.01 * rng.normal(size=(20_000, 4))
    filt = StateVariableFilter(model)
    cus = CUSUM(shift, 5.0)

    def ours(k: int) -> None:
        _, res = filt.update(u[k], y[k])
        cus.update(res)

    t_ours = _per_sample(ours, 20_000)
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=4, dim_z=4, dim_u=2)
    kf.F, kf.B, kf.H = np.array(model.a), np.array(model.b), np.array(model.c)
    kf.Q, kf.R = 0.01 * np.eye(4), 0.01 * np.eye(4)

    def theirs(k: int) -> None:
        kf.predict(u=u[k][:, None])
        kf.update(y[k][:, None])

    t_fp = _per_sample(theirs, 20_000)
    result = {
        "streaming_us_per_sample": {k: v * 1e6 for k, v in streaming.items()},
        "batch_samples_per_s": batch,
        "batch_shape": [args.streams, args.samples],
        "stream_filter_cusum_us": t_ours * 1e6,
        "filterpy_predict_update_us": t_fp * 1e6,
        "stream_speedup_vs_filterpy": t_fp / t_ours,
    }
    for k, v in result.items():
        print(f"{k:32s} {v}")
    if args.json:
        write_json(
            args.json,
            {
                **result,
                "provenance": provenance(
                    {"benchmark": "detect_speed", "samples": args.samples, "streams": args.streams}
                ),
            },
        )


if __name__ == "__main__":
    main()
