"""How often an onset-blind detector can alarm on a stuck valve's first sample.

The benchmark's oracle knows when a fault starts; on the largest stuck valves it alarms on
the first sample that carries the fault. A detector that holds the campaign's false-alarm
rate over every sample cannot do better, on that one sample, than the one-sample test of
the known signature at the per-sample level
(:func:`ssme_detect.bench.oracle.first_sample_power`). This prints, for the quick
campaign's stuck valves, that sample's Mahalanobis distance, the test's median power and
the first-sample alarms it would raise on average (the sum of the powers), per deficit and
valve; where fewer than half the runs of a deficit can be expected to alarm on their first
sample, a detector's median delay there is two samples or more against the oracle's one
(docs/benchmark.md)::

    .venv/bin/python scripts/first_sample_bound.py [--seed 0]
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from ssme_detect.bench.campaign import CampaignSettings, fault_cases
from ssme_detect.bench.oracle import first_sample_power
from ssme_detect.bench.scoring import noise_variance
from ssme_detect.bench.steps import cases_by_condition, simulate_runs


def main() -> int:
    """Print the table; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    ap.add_argument("--jobs", type=int, default=-1, help="joblib workers (default: every core)")
    args = ap.parse_args()
    s = CampaignSettings.quick(args.seed)
    by = cases_by_condition(s, fault_cases(s))
    sims = simulate_runs(s, by, n_jobs=args.jobs)
    rows: dict[tuple[float, str], list[tuple[float, float]]] = collections.defaultdict(list)
    for x in sims:
        cases = by[x.condition.key]
        if x.faults is None:
            continue
        d, p1 = first_sample_power(
            x.faults.y_true - x.faults.y_nominal[None],
            x.faults.bind,
            noise_variance(x.condition.noise),
            dt=s.dt,
            target_per_hour=s.target_per_hour,
        )
        for i, c in enumerate(cases):
            if c.is_stuck and np.isfinite(d[i]):
                rows[(c.severity, c.label)].append((float(d[i]), float(p1[i])))
    print(f"quick campaign, seed {args.seed}, target {s.target_per_hour:g} false alarm(s) per hour")
    print(
        "| deficit | valve | runs | first-sample d (min-max) | power P1 (median) "
        "| first-sample alarms expected |"
    )
    print("|---|---|---|---|---|---|")
    for (sev, label), v in sorted(rows.items()):
        d, p1 = np.array(v).T
        print(
            f"| {sev:g} deg | {label.split('-')[0].upper()} | {d.size} "
            f"| {d.min():.2f}-{d.max():.2f} | {np.median(p1):.2f} "
            f"| {p1.sum():.1f} of {d.size} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
