"""The benchmark's residual sources (``bench.sources``)."""

from __future__ import annotations

import numpy as np

from ssme_detect.bench.campaign import CampaignSettings, Condition
from ssme_detect.bench.runs import nominal_runs, nominal_truth
from ssme_detect.bench.sources import fit_request_error
from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.residuals.generators import StateSpaceModel


def test_on_the_engine_it_removes_most_of_the_transient_error() -> None:
    # fitted on 4 noisy fault-free replays of the paper profile, checked on the noise-free
    # one (the linked model's error alone), over the power-down 109 -> 90 % at 5-6 s and
    # the 1.5 s after it, where the model errs most. Measured (seeds 11-14): its mean
    # square falls to 0.18, 0.73, 0.10 and 0.06 of dy2's on Pc, MR, HPFT and HPOT speed,
    # and to 0.11 summed in units of each sensor's noise variance, as the tests see it.
    from ssme_detect.ssme.engine_residuals import default_linked_model

    settings = CampaignSettings.quick()
    cond = Condition("paper", "replay", 1.0)
    truth = nominal_truth(cond, settings)
    runs = nominal_runs(cond, settings, np.arange(4) + 11, truth)
    linked = default_linked_model()
    err = fit_request_error(linked, [runs], settings.dt, settings.burn_in_s)
    sched = runs.sched[:1]
    dy2 = StateSpaceModel(linked).run(runs.u[:1], runs.y_nominal[None], sched).residual[0]
    window = slice(round(5.0 / settings.dt), round(7.5 / settings.dt))
    before = np.mean(dy2[window] ** 2, axis=0)
    after = np.mean((dy2 - err.predict(sched, settings.dt)[0])[window] ** 2, axis=0)
    # in units of the sensor noise, as the detectors see it
    var = np.array([DEFAULT_NOISE[c] ** 2 for c in PAPER_OUTPUTS])
    assert np.all(after < before), after / before
    assert (after / var).sum() < 0.25 * (before / var).sum(), after / before
