"""Engine runs to residuals through the linked model, and detectors calibrated on them."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.detect import CUSUM, GaussianShift, calibrate_rate, false_alarm_rate
from ssme_detect.engine import steady_profile
from ssme_detect.engine.simulate import Scenario, simulate, simulate_batch
from ssme_detect.ssme.engine_residuals import default_linked_model, engine_residuals, schedule_of
from ssme_detect.ssme.identification import evaluate_on_profile


@pytest.fixture(scope="module")
def linked():  # type: ignore[no-untyped-def]
    return default_linked_model()


def test_residuals_match_the_identification_scores(linked, model) -> None:  # type: ignore[no-untyped-def]
    # a plumbing check: the inputs, outputs and schedule engine_residuals feeds the
    # generators are the ones the identification scored (the generators themselves are
    # tested in tests/residuals/test_generators.py)
    from ssme_detect.engine import paper_profile

    run = simulate("paper", noise="none", model=model)
    res = engine_residuals(run, linked)
    ev = evaluate_on_profile(linked, paper_profile(), model)
    np.testing.assert_allclose(res.dy2[0], ev.y - ev.y_model, atol=1e-9)
    np.testing.assert_allclose(res.dy1[0], ev.y - ev.y_filter, atol=1e-9)
    assert res.channel("mr") == 1


def test_a_stuck_valve_stands_out_of_the_noise(linked, model) -> None:  # type: ignore[no-untyped-def]
    runs = simulate_batch(
        [Scenario("paper", seed=1), Scenario("paper", faults=("opov-stuck:45",), seed=1)],
        model=model,
    )
    res = engine_residuals(runs, linked)
    pc = res.channel("pc_psia")
    late = slice(100, None)  # the fault binds at 1.04 s; look at the last 4 s
    nominal = res.dy2[0, late, pc].std()  # about the 6 psia sensor noise
    assert nominal < 10.0
    assert np.abs(res.dy2[1, late, pc]).mean() > 5 * nominal


def test_rate_calibration_on_engine_residuals(linked, model) -> None:  # type: ignore[no-untyped-def]
    # a two-sided CUSUM on the deadbeat Pc residual of nominal noisy runs at 100% RPL,
    # calibrated for a rate per hour on one set of seeds and checked on another; each
    # rate is a Poisson count, se sqrt(n)/T, so the two agree within 3 sqrt(2) se
    prof = steady_profile(100.0, 6.0, 8.0)
    target, n_runs = 240.0, 120  # 120 runs of 8 s = 0.267 h, ~64 expected alarms each
    batches = [
        simulate_batch(
            [Scenario(prof, seed=s) for s in range(k * n_runs, (k + 1) * n_runs)], model=model
        )
        for k in range(2)
    ]
    cal, test = (engine_residuals(b, linked, prof).dy1[:, 10:, :1] for b in batches)
    sigma = float(cal.std())
    shift = GaussianShift(np.array([sigma]), np.array([[sigma**2]]))
    fit = calibrate_rate(lambda h: CUSUM(shift, h, two_sided=True), cal, 0.04, target, 0.5, 50.0)
    rate, n, hours = false_alarm_rate(fit.detector, test, 0.04)
    assert n >= 30
    se = np.sqrt(target / hours)
    assert abs(rate - target) <= 3 * np.sqrt(2) * se


def test_bad_input(linked) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match="linked must be a LinkedModel"):
        engine_residuals(simulate("paper", noise="none"), "model.json")  # type: ignore[arg-type]
    prof = steady_profile(100.0, 6.0, 2.0)
    run = simulate(prof, noise="none")
    with pytest.raises(ConfigError, match="profile is needed"):
        engine_residuals(run, linked)
    assert schedule_of(prof, np.array([0.0, 1.0])).shape == (2, 2)


def test_streaming_the_linked_model_equals_batch(linked, model) -> None:  # type: ignore[no-untyped-def]
    from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter

    res = engine_residuals(simulate("paper", seed=3, model=model), linked)
    for cls, batch in ((StateVariableFilter, res.dy1[0]), (StateSpaceModel, res.dy2[0])):
        gen = cls(linked)
        streamed = np.array(
            [gen.update(res.u[0, k], res.y[0, k], res.r[0, k])[1] for k in range(res.u.shape[1])]
        )
        np.testing.assert_allclose(streamed, batch, rtol=1e-12, atol=1e-9)


def test_one_profile_per_run_schedules_each_run_on_its_own(linked, model) -> None:  # type: ignore[no-untyped-def]
    a, b = steady_profile(100.0, 6.0, 4.0), steady_profile(104.0, 5.8, 4.0)
    runs = simulate_batch([Scenario(a, seed=1), Scenario(b, seed=2)], model=model)
    both = engine_residuals(runs, linked, profile=[a, b])
    for i, p in enumerate((a, b)):
        alone = engine_residuals(runs[i], linked, profile=p)
        np.testing.assert_allclose(both.dy2[i], alone.dy2[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(both.r[i], alone.r[0])
    with pytest.raises(ConfigError, match="one per run"):
        engine_residuals(runs, linked, profile=[a])
