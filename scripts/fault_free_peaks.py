"""Where a bank's fault-free statistic peaks, with and without the request-driven prediction.

A CUSUM bank's threshold is shared by every condition, so the condition whose fault-free
statistic climbs highest sets it for all. This prints, per condition of the quick
campaign, the largest statistic of the multi-deficit CUSUM bank (restarted never) over
``--runs`` calibration runs, and when it peaked: on ``dy2c`` with the cells alone, on
``dy2c`` as the benchmark builds it (less the request-driven prediction of the model's
error, then the cells), and on the exact residual (``cusum/oracle``), for reference
(docs/benchmark.md)::

    .venv/bin/python scripts/fault_free_peaks.py [--seed 196300] [--runs 40]
"""

from __future__ import annotations

import argparse

import numpy as np

from ssme_detect.bench.campaign import CampaignSettings, nominal_seeds
from ssme_detect.bench.detectors import DetectorDesign
from ssme_detect.bench.runs import nominal_runs
from ssme_detect.bench.sources import residual_sources
from ssme_detect.bench.steps import design_detectors_per_level, design_level, simulate_runs
from ssme_detect.ssme.engine_residuals import default_linked_model


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=196300)
    parser.add_argument("--runs", type=int, default=40)
    args = parser.parse_args()
    settings = CampaignSettings.quick(args.seed)
    linked = default_linked_model()
    conds = settings.conditions()
    sims = simulate_runs(settings, {c.key: [] for c in conds}, n_jobs=1)
    level = settings.noise_levels[0]
    designed = design_detectors_per_level(linked, sims, settings)
    full = designed.models[level]
    pilots = [s.pilot for s in sims if s.condition.noise == level]
    cells, cell_designs = design_level(linked, pilots, full.kalman, settings, request_error=False)

    def named(designs: list[DetectorDesign], name: str) -> DetectorDesign:
        return next(d for d in designs if d.name == name)

    variants = {
        "cells": (cells, named(cell_designs, "cusum/dy2c")),
        "cells + request": (full, named(designed.designs[level], "cusum/dy2c")),
        "exact residual": (full, named(designed.designs[level], "cusum/oracle")),
    }
    print(f"seed {args.seed}, {args.runs} calibration runs per condition: peak (at s)")
    print(f"{'condition':22s}" + "".join(f"{v:>22s}" for v in variants))
    for sim in sims:
        seeds = nominal_seeds(settings, "calibration", sim.index)[: args.runs]
        runs = nominal_runs(sim.condition, settings, seeds, sim.truth)
        cols = []
        for models, design in variants.values():
            src = residual_sources(runs, models, settings.dt, settings.burn_in_s)
            stat = design.build(1e9, restart=False).run(src[design.source]).statistic
            stat = np.where(np.isfinite(stat), stat, -np.inf)
            r, k = np.unravel_index(int(np.argmax(stat)), stat.shape)
            cols.append(f"{stat[r, k]:10.1f} ({k * settings.dt:5.2f} s)")
        print(f"{sim.condition.key:22s}" + "".join(f"{c:>22s}" for c in cols))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
