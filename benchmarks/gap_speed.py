"""The gap tool on a 610 Hz real record: the whole diagnosis, and its steady/transient split
against the change-point segmentation of 0.3.

Issue 18: on the Silverbox arrow test cut into six pieces of 6,766 samples, with a linear
model of the plant identified on its multisines, ``ssme-detect gap`` ran for 12-19 minutes,
most of it in 0.3's PELT segmentation (``ruptures``), whose cost grew as the cube of a run.
This benchmark measures, in one run:

* the whole :func:`~ssme_detect.gap.diagnose_gap` on those six pieces (target: under 60 s
  on a 2-core machine), stage by stage;
* the steady/transient split of today (:func:`~ssme_detect.gap.where.segments`, running
  maxima) against 0.3's (PELT on the standardised first differences, reproduced here as
  it was) on the same prefixes of the six pieces, of 500, 1,000 and 2,000 samples, and the
  ratio of the two; 0.3's at the full 6,766 samples is extrapolated from the power law of
  those three (it would take tens of minutes), and marked so.

Usage: ``python benchmarks/gap_speed.py [--data ../shared/data/silverbox] [--json FILE]``
(0.3's split needs ``pip install ruptures``, the ``bench`` extra). Needs the Silverbox data
set; without it the benchmark says so and exits 0.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

FS = 1e7 / 2**14
ARROW_END = 40_600
MULTISINE_START = 40_650
N_MULTISINE = 10
PIECES = 6


def _pelt_segments_03(u: np.ndarray, y_sim: np.ndarray, penalty: float = 0.3) -> int:
    """0.3's change points: PELT (l2) on the standardised first differences of the inputs
    and simulated outputs, penalty ``penalty * c * ln N``; returns the number of segments."""
    import ruptures as rpt

    x = np.concatenate([u, y_sim], axis=1)
    d = np.diff(x, axis=0)
    sd = d.std(axis=0)
    z = d / np.where(sd > 0, sd, 1.0)
    n, c = z.shape
    return len(rpt.Pelt(model="l2", min_size=5, jump=1).fit(z).predict(pen=penalty * c * np.log(n)))


def _write(data: Path, folder: Path) -> tuple[Path, Path]:
    import pandas as pd

    raw = pd.read_csv(data / "SNLS80mV.csv", usecols=["V1", "V2"])
    u, y = raw["V1"].to_numpy(), raw["V2"].to_numpy()
    train, arrow = folder / "train", folder / "arrow"
    train.mkdir()
    arrow.mkdir()

    def piece(path: Path, a: int, n: int) -> None:
        frame = {"t_s": np.arange(n) / FS, "force_v": u[a : a + n], "displacement_v": y[a : a + n]}
        pd.DataFrame(frame).to_csv(path, index=False)

    length = (u.size - MULTISINE_START) // N_MULTISINE
    for k in range(4):
        piece(train / f"m{k}.csv", MULTISINE_START + k * length, length)
    n = ARROW_END // PIECES
    for i in range(PIECES):
        piece(arrow / f"arrow{i}.csv", i * n, n)
    return train, arrow


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/silverbox"))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    if not (args.data / "SNLS80mV.csv").is_file():
        print(f"no Silverbox data at {args.data} (SNLS80mV.csv): nothing to measure")
        return 0
    from ssme_detect.core.fileio import provenance, write_json
    from ssme_detect.core.intake import read_runs
    from ssme_detect.core.progress import TextReporter, reporting
    from ssme_detect.gap import diagnose_gap
    from ssme_detect.gap.where import segments
    from ssme_detect.workflow import identify_records, read_records

    out: dict[str, object] = {"machine": platform.platform(), "cpus": os.cpu_count(),
                              "load_1min": os.getloadavg()[0]}  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        train, arrow = _write(args.data, Path(tmp))
        model = identify_records(
            read_records(train, inputs=["force_v"], outputs=["displacement_v"])
        )
        real = read_runs(arrow, inputs=["force_v"], outputs=["displacement_v"])
        y_sim = model.simulate(real.u)
        lines: list[str] = []
        t0 = time.perf_counter()
        with reporting(TextReporter(lines.append)):
            res = diagnose_gap(real, simulator=model)
        whole = time.perf_counter() - t0
    out["diagnosis_s"] = whole
    out["verdict"] = [res.attribution.verdict, res.attribution.verdict_channel]
    out["where"] = res.where.localisation["text"]
    out["stages"] = lines
    rows: list[dict[str, Any]] = []
    for n in (500, 1000, 2000, real.y.shape[1]):
        t0 = time.perf_counter()
        for i in range(real.n_runs):
            segments(real.u[i, :n], y_sim[i, :n], real.dt)
        new = time.perf_counter() - t0
        old: float | None = None
        if n <= 2000:
            try:
                t0 = time.perf_counter()
                for i in range(real.n_runs):
                    _pelt_segments_03(real.u[i, :n], y_sim[i, :n])
                old = time.perf_counter() - t0
            except ImportError:
                old = None
        rows.append({"samples": n, "new_s": new, "pelt_03_s": old,
                     "ratio": None if old is None else old / new})  # fmt: skip
    fit = [(r["samples"], r["pelt_03_s"]) for r in rows if r["pelt_03_s"]]
    if len(fit) >= 2:
        k, c = np.polyfit(np.log([f[0] for f in fit]), np.log([f[1] for f in fit]), 1)
        full = rows[-1]
        full["pelt_03_s_extrapolated"] = float(np.exp(c) * full["samples"] ** k)
        full["ratio_extrapolated"] = full["pelt_03_s_extrapolated"] / full["new_s"]
        out["pelt_03_exponent"] = float(k)
    out["segments"] = rows
    print(f"load average (1 min) at the start: {out['load_1min']:.2f} on {out['cpus']} cores")
    print(f"diagnose_gap, six pieces of {real.y.shape[1]} samples at {1 / real.dt:.2f} Hz: "
          f"{whole:.1f} s (target < 60 s); verdict {out['verdict']}")  # fmt: skip
    print(f"where: {out['where']}")
    print("steady/transient split of six runs: today vs 0.3's PELT")
    for r in rows:
        old_s = "-" if r["pelt_03_s"] is None else f"{r['pelt_03_s']:.3f} s"
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.0f}x"
        extra = ""
        if "pelt_03_s_extrapolated" in r:
            extra = (
                f" (0.3 extrapolated, exponent {out['pelt_03_exponent']:.2f}: "
                f"{r['pelt_03_s_extrapolated']:.0f} s, {r['ratio_extrapolated']:.0f}x)"
            )
        print(f"  {r['samples']:>5} samples: {r['new_s']:.4f} s vs {old_s}, {ratio}{extra}")
    if args.json is not None:
        write_json(args.json, {**out, "provenance": provenance({"benchmark": "gap_speed"})})
    return 0


if __name__ == "__main__":
    sys.exit(main())
