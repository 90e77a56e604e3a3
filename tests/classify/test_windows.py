"""The classifier's window: alarm, GLR onset and window placement, and their guarantees."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.classify.windows import AlarmWindows
from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.engine.profiles import steady_profile
from ssme_detect.ssme.scenarios import draw_cases, simulate_cases

COV = np.array([[1.0, 0.4], [0.4, 2.0]])


def _records(rng: np.random.Generator, n: int, length: int) -> np.ndarray:
    return rng.multivariate_normal([0.0, 0.0], COV, size=(n, length))


def test_calibrated_threshold_meets_its_false_alarm_probability() -> None:
    # the threshold is the (1 - alpha) order statistic of n_cal record maxima, so its
    # true per-record false-alarm probability F is random with sd ~ sqrt(a(1-a)/n_cal);
    # the fresh-record estimate adds binomial se sqrt(a(1-a)/n_test)
    rng = np.random.default_rng(0)
    alpha, n_cal, n_test = 0.05, 400, 1000
    aw = AlarmWindows.calibrate(_records(rng, n_cal, 300), alpha=alpha, length=100)
    sel = aw.select(_records(rng, n_test, 300))
    p_hat = sel.alarmed.mean()
    se = np.sqrt(alpha * (1 - alpha) * (1 / n_cal + 1 / n_test))
    assert abs(p_hat - alpha) <= 3 * se
    np.testing.assert_allclose(aw.cov, COV, rtol=0.02)  # 120,000 samples: se ~ 0.4%


def test_windows_start_a_lead_before_the_estimated_onset() -> None:
    rng = np.random.default_rng(1)
    n, length = 200, 400
    r = _records(rng, n, length)
    onsets = rng.integers(100, 150, size=n)
    for i, k in enumerate(onsets):
        r[i, k:] += [3.0, 4.0]  # about 3 sigma per channel
    aw = AlarmWindows(COV, 30.0, glr_window=25, length=200, lead=10, delay=10)
    sel = aw.select(r)
    assert sel.alarmed.all()
    assert sel.complete.all()
    err = sel.onset - onsets
    assert np.median(np.abs(err)) <= 1  # a 3-sigma step: the ML onset is sharp
    np.testing.assert_array_equal(sel.start, sel.onset - 10)
    w = aw.extract(r, sel)
    assert w.shape == (n, 200, 2)
    np.testing.assert_array_equal(w[3], r[3, sel.start[3] : sel.start[3] + 200])


def test_no_alarm_is_none_and_a_late_alarm_is_pending() -> None:
    rng = np.random.default_rng(2)
    r = _records(rng, 2, 300)
    r[1, 250:] += 5.0
    aw = AlarmWindows(COV, 60.0, length=200)
    sel = aw.select(r)
    assert sel.alarm[0] == -1
    assert sel.onset[0] == -1
    assert not sel.complete[0]
    assert sel.alarm[1] >= 250
    assert not sel.complete[1]
    assert aw.extract(r, sel).shape == (0, 200, 2)


def test_engine_windows_align_with_the_stuck_valve_binding(linked_model) -> None:  # type: ignore[no-untyped-def]
    # at 109 % and MR 6.5 the OPOV is commanded at 51.2 deg, so a valve stuck at 45-50
    # deg binds at the onset and is driven down at the actuator's rate
    prof = steady_profile(109.0, 6.5, 12.0)
    nominal = draw_cases(["none"], 100, seed=5, duration=12.0, profiles=[prof])
    _, rn = simulate_cases(nominal, linked_model, duration=12.0)
    aw = AlarmWindows.calibrate(rn.dy2, alpha=0.02)
    cases = draw_cases(["opov-stuck"], 20, seed=6, duration=12.0, profiles=[prof])
    runs, res = simulate_cases(cases, linked_model, duration=12.0)
    sel = aw.select(res.dy2)
    assert sel.complete.all()
    bind = np.array([runs[i].meta["faults"][0]["bind_s"] for i in range(20)]) / 0.04
    err = sel.onset - bind
    assert np.median(np.abs(err)) <= 3  # samples (0.12 s)


def test_bad_inputs_are_clear_errors() -> None:
    rng = np.random.default_rng(3)
    with pytest.raises(ConfigError, match="alpha must be in"):
        AlarmWindows.calibrate(_records(rng, 50, 50), alpha=1.5)
    with pytest.raises(DataError, match="at least 1/alpha"):
        AlarmWindows.calibrate(_records(rng, 50, 50), alpha=0.01)
    aw = AlarmWindows(COV, 30.0)
    with pytest.raises(DataError, match=r"dy must be \(n_runs, n_samples, p=2\)"):
        aw.select(np.zeros((4, 100, 3)))
    with pytest.raises(ConfigError, match="lead must be < length"):
        AlarmWindows(COV, 30.0, length=10, lead=10)
