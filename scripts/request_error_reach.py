"""How much of the linked model's error the request-driven prediction removes, and on a
profile it never saw.

``dy2c`` subtracts :class:`ssme_detect.detect.RequestErrorModel`, fitted on
the benchmark's pilot runs (fault-free, every profile of the quick campaign). This prints,
for each transient profile, the model's error on its noise-free fault-free run (the dy2
residual there) left by the prediction, as a share of the error without it, summed over
the run after the burn-in in units of each sensor's noise variance: fitted on the pilots of
every profile, and fitted on the pilots of the others alone (the profile withheld), which
is what a user's own firings of a new profile would meet (docs/benchmark.md)::

    .venv/bin/python scripts/request_error_reach.py
"""

from __future__ import annotations

import numpy as np

from ssme_detect.bench.campaign import PILOT_RUNS, CampaignSettings, Condition
from ssme_detect.bench.runs import RunArrays, nominal_runs, nominal_truth
from ssme_detect.bench.sources import fit_request_error
from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.residuals.generators import StateSpaceModel
from ssme_detect.ssme.engine_residuals import default_linked_model


def main() -> int:
    settings = CampaignSettings.quick()
    linked = default_linked_model()
    var = np.array([DEFAULT_NOISE[c] ** 2 for c in PAPER_OUTPUTS])
    k = round(settings.burn_in_s / settings.dt)
    pilots: dict[str, list[RunArrays]] = {}
    for i, prof in enumerate(settings.profiles):
        for mode in settings.modes:
            cond = Condition(prof, mode, 1.0)
            seeds = np.arange(PILOT_RUNS) + 1000 * (i + 1) + (0 if mode == "replay" else 500)
            pilots.setdefault(prof, []).append(
                nominal_runs(cond, settings, seeds, nominal_truth(cond, settings))
            )
    print("profile     error left: fitted on every profile | on the others alone")
    for prof in settings.profiles:
        if prof.startswith("steady"):
            continue
        run = pilots[prof][0]
        dy2 = StateSpaceModel(linked).run(run.u[:1], run.y_nominal[None], run.sched[:1])
        err = dy2.residual[0]
        base = float(np.sum(err[k:] ** 2 / var))
        left = []
        for use in (pilots, {p: r for p, r in pilots.items() if p != prof}):
            model = fit_request_error(
                linked, [r for rs in use.values() for r in rs], settings.dt, settings.burn_in_s
            )
            rest = err - model.predict(run.sched[:1], settings.dt)[0]
            left.append(float(np.sum(rest[k:] ** 2 / var)) / base)
        print(f"{prof:11s} {left[0]:.3f} | {left[1]:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
