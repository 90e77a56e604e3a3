"""Saving/loading calibrated detectors, and calibration to a false-alarm rate per hour."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect import (
    CUSUM,
    GLR,
    SPRT,
    GaussianShift,
    NPThreshold,
    calibrate_rate,
    false_alarm_rate,
    load_detector,
    save_detector,
)
from ssme_detect.detect.arl import llr_cusum_arl
from ssme_detect.detect.store import SCHEMA

COV = np.array([[1.5, 0.2], [0.2, 0.8]])
SHIFT = GaussianShift(np.array([0.7, -0.4]), COV)
DETECTORS = [
    CUSUM(SHIFT, 4.2, two_sided=True),
    SPRT(SHIFT, 0.01, 0.02),
    NPThreshold(COV, 1e-3, mode="channel"),
    GLR(COV, 11.0, window=12, signature=np.array([[1.0], [0.3]])),
]


@pytest.mark.parametrize("det", DETECTORS, ids=lambda d: d.name)
def test_round_trip_gives_the_same_detector(det, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    f = save_detector(det, tmp_path / "det.sdm")
    assert [p.name for p in tmp_path.iterdir()] == ["det.sdm"]
    back = load_detector(f)
    r = np.random.default_rng(0).multivariate_normal([0.3, 0.0], COV, size=(3, 400))
    a, b = det.run(r), back.run(r)
    np.testing.assert_allclose(a.statistic, b.statistic, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.alarm, b.alarm)
    # tampering with the settings (the case of issue 16: h 5 -> 1e9) is refused
    blob = f.read_bytes()
    # the document is JSON inside the safetensors header's JSON, so its quotes are escaped
    key = next(k for k in (b'\\"h\\":', b'\\"alpha\\":', b'\\"threshold\\":') if k in blob)
    at = blob.index(key) + len(key)
    f.write_bytes(blob[:at] + b"9" + blob[at + 1 :])
    with pytest.raises(DataError, match="SHA-256"):
        load_detector(f)


def test_unknown_kind_bad_values_and_wrong_schema(tmp_path: Path, reencode) -> None:  # type: ignore[no-untyped-def]
    f = save_detector(DETECTORS[0], tmp_path / "d.sdm")
    reencode(f, SCHEMA, lambda d, a: d.update(kind="oracle"))
    with pytest.raises(DataError, match="entry 'kind' must be one of"):
        load_detector(f)
    f = save_detector(DETECTORS[0], tmp_path / "d.sdm")
    reencode(f, SCHEMA, lambda d, a: d.update(h="5"))
    with pytest.raises(DataError, match="entry 'h' must be float; got '5'"):
        load_detector(f)
    f = save_detector(DETECTORS[0], tmp_path / "d.sdm")
    reencode(f, SCHEMA, lambda d, a: a.update(cov=np.eye(3)))
    with pytest.raises(DataError, match="invalid detector"):
        load_detector(f)
    f = save_detector(DETECTORS[0], tmp_path / "d.sdm")
    reencode(f, SCHEMA, lambda d, a: d.update(schema="x/0"))
    with pytest.raises(DataError, match="holds 'x/0', not 'ssme-detect/detector/2'"):
        load_detector(f)


def test_rate_calibration_on_correlated_residuals() -> None:
    # moving-average residuals at 25 Hz: the i.i.d. ARL no longer gives the rate per hour,
    # the calibration does. 40 records x 9,000 samples at 25 Hz = 4 engine-hours, so the
    # target of 10 per hour is about 40 alarms (Poisson se ~ 16% of the rate)
    dt = 0.04
    rng = np.random.default_rng(3)
    e = rng.normal(size=(40, 9002, 1))
    r = (e[:, 2:] + 0.9 * e[:, 1:-1] + 0.4 * e[:, :-2]) / np.sqrt(1 + 0.81 + 0.16)
    shift = GaussianShift.scalar(1.0)
    target = 10.0  # alarms per hour
    cal = calibrate_rate(lambda h: CUSUM(shift, h), r, dt, target, 1.0, 20.0)
    assert cal.rate_per_hour <= target
    # the i.i.d. formula would have set a lower threshold and too many alarms: the
    # threshold that gives ARL0 = 1 h / target for white residuals
    iid_h = next(
        h
        for h in np.arange(1.0, 20.0, 0.05)
        if llr_cusum_arl(h, 1.0, fault=False) >= 3600 / dt / target
    )
    assert cal.threshold > iid_h
    rate_iid, n_iid, hours = false_alarm_rate(CUSUM(shift, iid_h), r, dt)
    # the excess is many Poisson standard errors, not noise
    assert rate_iid - target > 4 * np.sqrt(n_iid) / hours


def test_rate_calibration_refuses_short_records_and_bad_brackets() -> None:
    r = np.random.default_rng(0).normal(size=(1, 100, 1))
    with pytest.raises(DataError, match="fewer than 3 expected alarms"):
        calibrate_rate(lambda h: CUSUM(GaussianShift.scalar(1.0), h), r, 0.04, 1.0, 1.0, 9.0)
    r = np.random.default_rng(0).normal(size=(10, 20000, 1))  # 2.2 h
    with pytest.raises(ConfigError, match="raise hi"):
        calibrate_rate(lambda h: CUSUM(GaussianShift.scalar(1.0), h), r, 0.04, 5.0, 0.1, 0.2)


def test_per_sample_calibration_without_a_bracket_is_minimal_and_holds_on_fresh_records() -> None:
    """1 % per sample on white chi-square residuals: the threshold is the smallest with at
    most floor(0.01 n) alarms, and fresh records alarm at 1 % within the binomial error."""
    rng = np.random.default_rng(21)
    cov = np.diag([1.0, 2.0, 0.5])
    chol = np.linalg.cholesky(cov)
    train = rng.standard_normal((20, 1000, 3)) @ chol.T
    cal = calibrate_rate(
        lambda h: NPThreshold(cov, 0.5, threshold=h), train, per="sample", target=0.01
    )
    assert cal.per == "sample"
    assert cal.allowed == 200
    assert cal.n_alarms <= 200
    lower = NPThreshold(cov, 0.5, threshold=cal.threshold * (1 - 1e-6))
    assert int(lower.run(train).alarm.sum()) > 200  # minimal: just below, too many
    fresh = rng.standard_normal((50, 1000, 3)) @ chol.T
    rate, _, exposure = false_alarm_rate(cal.detector, fresh, per="sample")
    assert exposure == 50_000
    # the calibrated threshold is the 99 % quantile of 20,000 samples: its own sampling
    # error (sd of a quantile ~ sqrt(p(1-p)/n)) adds to the binomial error of the check
    se = np.sqrt(0.01 * 0.99 / 50_000) + np.sqrt(0.01 * 0.99 / 20_000)
    assert abs(rate - 0.01) <= 4 * se


def test_a_scoring_window_counts_only_its_samples_and_the_detector_warms_up_before_it() -> None:
    rng = np.random.default_rng(5)
    r = rng.standard_normal((30, 600, 1))
    r[:, :100] += 3.0  # a start-up transient, outside the scored range
    make = lambda h: CUSUM(GaussianShift.scalar(1.0), h)  # noqa: E731
    whole = calibrate_rate(make, r, 0.04, 0.02, per="sample")
    scored = calibrate_rate(make, r, 0.04, 0.02, per="sample", samples=(100, 600))
    assert scored.exposure == 30 * 500
    assert scored.threshold < whole.threshold  # the transient no longer sets it
    rate, _, _ = false_alarm_rate(scored.detector, r, per="sample", samples=(100, 600))
    assert rate <= 0.02
    with pytest.raises(ConfigError, match="samples must select a non-empty range"):
        calibrate_rate(make, r, 0.04, 0.02, per="sample", samples=(500, 100))
    with pytest.raises(ConfigError, match="per must be 'sample' or 'hour'"):
        calibrate_rate(make, r, 0.04, 0.02, per="minute")


def test_a_make_whose_statistic_depends_on_the_threshold_is_refused() -> None:
    r = np.random.default_rng(0).standard_normal((5, 2000, 1))
    with pytest.raises(ConfigError, match="make\\(h\\) must change only the threshold"):
        calibrate_rate(lambda h: CUSUM(GaussianShift.scalar(h), 5.0), r, 0.04, 0.01, per="sample")
