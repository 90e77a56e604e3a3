"""A fault-free engine-hour on the monitor: the false alarms it raises against its calibration.

Calibrates the shipped diagnoser's GLR to ``--rate`` false alarms per hour on ``--hours``
hours of fault-free runs of random profiles (18 s each, seed ``--seed``), then replays
``--test-hours`` of other fault-free runs (seed ``--test-seed``) as a fleet, one engine per
run, through the monitor, and prints the count, the exposure and the 95 % Garwood interval
of the rate. tests/monitor/test_monitor_ssme.py checks the same through the command line.

Usage: ``python scripts/monitor_engine_hour.py [--rate 20] [--hours 3] [--test-hours 1]``.
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from ssme_detect.bench.metrics import garwood_rate
from ssme_detect.engine.channels import COMMAND_INPUTS, PAPER_OUTPUTS
from ssme_detect.ident.linked import ExtrapolationWarning
from ssme_detect.monitor import Monitor, Sample
from ssme_detect.ssme.diagnoser_training import default_diagnoser
from ssme_detect.ssme.monitor import calibrate_monitor_detector, ssme_chain
from ssme_detect.ssme.scenarios import draw_cases, simulate_cases

DURATION = 18.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--hours", type=float, default=3.0)
    ap.add_argument("--test-hours", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--test-seed", type=int, default=12)
    args = ap.parse_args()
    warnings.simplefilter("ignore", ExtrapolationWarning)
    diag = default_diagnoser()
    det = calibrate_monitor_detector(diag, rate=args.rate, hours=args.hours, seed=args.seed)
    cal = det.calibration
    print(
        f"calibrated: threshold {cal['threshold']:.4g} (the front end's "
        f"{diag.front_end_.threshold:.4g}), {cal['alarms']} alarms in {cal['exposure']:.3g} h "
        f"(allowed {cal['allowed']})"
    )
    n = int(np.ceil(args.test_hours * 3600.0 / DURATION))
    cases = draw_cases(["none"], n, seed=args.test_seed, duration=DURATION)
    runs, _ = simulate_cases(cases, diag.linked_, duration=DURATION)
    u = runs.select(list(COMMAND_INPUTS))
    y = runs.select(list(PAPER_OUTPUTS))
    sched = np.stack([np.stack(c.profile.at(runs.t_s), axis=-1) for c in cases])
    chain = ssme_chain(diag, detector=det, schedule=("power_request_pct", "mr_request"))
    mon = Monitor(chain)
    for k, t in enumerate(runs.t_s):
        mon.push_many([Sample(f"e{i}", float(t), u[i, k], y[i, k], sched[i, k]) for i in range(n)])
    ends = [e for e in mon.finish() if e.kind == "end"]
    count = sum(int(e.detail["alarms"]) for e in ends)
    hours = n * runs.t_s.size * chain.dt / 3600.0
    est = garwood_rate(count, hours)
    print(
        f"fresh: {count} false alarms in {hours:.3g} engine-hours ({n} engines) = "
        f"{est.per_hour:.3g}/h, 95 % Garwood [{est.lo:.3g}, {est.hi:.3g}]; target "
        f"{args.rate:g}/h {'inside' if est.lo <= args.rate <= est.hi else 'OUTSIDE'}"
    )


if __name__ == "__main__":
    main()
