"""GLR for a jump of unknown magnitude: statistics, estimates and the Cramér-Rao interval."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect.glr import GLR


def test_fixed_onset_statistic_is_chi_square_without_a_fault() -> None:
    # window 1 leaves one candidate onset, so the statistic is d'C^-1 d ~ chi2_p exactly
    cov = np.array([[2.0, 0.4], [0.4, 1.0]])
    rng = np.random.default_rng(0)
    n = 200_000
    r = rng.multivariate_normal([0, 0], cov, size=n)
    stat = GLR(cov, 1e9, window=1).run(r).statistic[0]
    p_hat = np.mean(stat > chi2.ppf(0.99, 2))
    assert abs(p_hat - 0.01) <= 4 * np.sqrt(0.01 * 0.99 / n)  # binomial se


def test_magnitude_interval_covers_at_its_nominal_rate_after_a_delay() -> None:
    rng = np.random.default_rng(1)
    n, length, onset, nu, delay = 1500, 300, 100, 1.0, 20
    r = rng.normal(size=(n, length, 1))
    r[:, onset:, 0] += nu
    det = GLR(np.eye(1), 12.0, window=60, restart=False)
    first = det.run(r).first_alarm
    ok = (first >= onset) & (first + delay < length)
    hits, hits0, onset_err = [], [], []
    for i in np.nonzero(ok)[0]:
        # a fixed delay after the alarm, and a guard of 10 samples after the estimated
        # onset so the magnitude rests on post-fault samples (see GLR.estimate)
        late = det.estimate(r[i], int(first[i]) + delay, guard=10)
        lo, hi = late.interval(0.95)
        hits.append(lo[0] <= nu <= hi[0])
        lo0, hi0 = det.estimate(r[i], int(first[i])).interval(0.95)
        hits0.append(lo0[0] <= nu <= hi0[0])
        onset_err.append(late.onset - onset)
    m = len(hits)
    assert m > 1000
    se = np.sqrt(0.95 * 0.05 / m)  # binomial se of a coverage near 95%
    assert abs(np.mean(hits) - 0.95) <= 3 * se
    # at the alarm itself the estimate is biased by selection and under-covers
    assert np.mean(hits0) < 0.95 - 3 * se
    # onset estimates: centred near the truth, spread a few samples (reported here)
    err = np.asarray(onset_err)
    assert abs(np.median(err)) <= 2
    assert np.percentile(np.abs(err), 90) <= 15


def test_vector_step_in_a_given_direction() -> None:
    cov = np.eye(3)
    g = np.array([[1.0], [0.5], [0.0]])  # one fault component, seen in two channels
    rng = np.random.default_rng(2)
    r = rng.normal(size=(400, 3))
    r[200:] += 2.0 * g[:, 0]
    det = GLR(cov, 15.0, window=80, signature=g, restart=False)
    first = int(det.run(r).first_alarm[0])
    assert 200 <= first < 230
    est = det.estimate(r, min(first + 40, 399))
    assert est.magnitude.shape == (1,)
    lo, hi = est.interval(0.999)
    assert lo[0] <= 2.0 <= hi[0]


def test_streaming_chunked_and_batch_agree() -> None:
    rng = np.random.default_rng(3)
    r = rng.normal(size=(2, 300, 2))
    r[:, 150:] += 0.8
    det = GLR(np.eye(2), 10.0, window=30)
    batch = det.run(r)
    det.reset()
    parts = [det.run(r[:, a:b], carry=True) for a, b in ((0, 77), (77, 300))]
    np.testing.assert_allclose(
        np.concatenate([p.statistic for p in parts], axis=1), batch.statistic, rtol=1e-12
    )
    det.reset()
    idx = [a.index for a in (det.update(x) for x in r[0]) if a is not None]
    assert idx == list(np.nonzero(batch.alarm[0])[0])


def test_bad_input() -> None:
    with pytest.raises(ConfigError, match="window must be"):
        GLR(np.eye(1), 5.0, window=0)
    with pytest.raises(ConfigError, match="signature must be"):
        GLR(np.eye(2), 5.0, window=5, signature=np.ones((3, 1)))
    with pytest.raises(ConfigError, match="positive definite"):
        GLR(np.zeros((2, 2)), 5.0)
    det = GLR(np.eye(1), 5.0, window=5)
    with pytest.raises(DataError, match="end must index"):
        det.estimate(np.zeros((10, 1)), 10)


def test_estimate_without_dropouts_matches_the_masked_path() -> None:
    # the compiled scan and the dropout-aware path are two implementations of one
    # estimator: on a window without dropouts they must agree
    rng = np.random.default_rng(7)
    cov = np.array([[1.0, 0.3], [0.3, 2.0]])
    r = rng.multivariate_normal([0, 0], cov, size=80)
    r[50:] += [1.5, -1.0]
    det = GLR(cov, 10.0, window=40)
    fast = det.estimate(r, 75, guard=3)
    seg = r[36:76]
    slow = det._estimate_masked(seg, np.ones(40, dtype=bool), 75, 3)
    assert fast.onset == slow.onset
    np.testing.assert_allclose(fast.magnitude, slow.magnitude, rtol=1e-10)
    np.testing.assert_allclose(fast.covariance, slow.covariance, rtol=1e-10)
    assert fast.statistic == pytest.approx(slow.statistic, rel=1e-10)


def test_estimate_leaves_dropouts_out_of_magnitude_and_covariance() -> None:
    # a scalar step: the ML magnitude after a known onset is the mean of the samples
    # present, with variance sigma^2 / n_present; zero-filled dropouts would bias the
    # mean toward 0 and count in n
    rng = np.random.default_rng(8)
    sigma, nu, onset, end = 0.5, 3.0, 60, 99
    r = rng.normal(0.0, sigma, size=(100, 1))
    r[onset:] += nu
    gone = np.arange(onset + 5, end, 4)
    r[gone] = np.nan
    est = GLR(np.eye(1) * sigma**2, 10.0, window=60).estimate(r, end)
    assert est.onset == onset  # a 6-sigma step: the onset is found exactly
    present = r[onset : end + 1, 0]
    present = present[np.isfinite(present)]
    assert est.magnitude[0] == pytest.approx(present.mean(), rel=1e-12)
    assert est.covariance[0, 0] == pytest.approx(sigma**2 / present.size, rel=1e-12)


def test_estimate_of_an_all_dropout_window_is_a_clear_error() -> None:
    r = np.full((30, 1), np.nan)
    with pytest.raises(DataError, match="no usable sample"):
        GLR(np.eye(1), 10.0, window=20).estimate(r, 29)


def test_an_ill_conditioned_covariance_keeps_every_window_and_the_fast_path() -> None:
    """Condition 1.7e8 over 22 channels: singularity was judged against the window's
    largest C, so windows 1-8 were dropped and a step left its fast projection path."""
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.standard_normal((22, 22)))
    ev = np.logspace(0, np.log10(1.7e8), 22)[::-1] * 1e-6
    cov = (q * ev) @ q.T
    glr = GLR(cov, 30.0, window=50)
    assert glr._first == 0
    assert glr._is_step
    r = rng.multivariate_normal(np.zeros(22), cov, size=600)
    # a jump of 6 standard deviations along the least-noisy direction, from sample 300
    r[300:] += 6.0 * np.sqrt(ev[-1]) * q[:, -1]
    fast = glr.run(r)
    general = GLR(cov, 30.0, window=50)
    general._is_step = False  # the aligned-sum path, exact for any signature
    np.testing.assert_allclose(fast.statistic, general.run(r).statistic, rtol=1e-6, atol=1e-6)
    first = (
        int(np.argmax(fast.alarm[0, 300:]))
        if fast.alarm.ndim == 2
        else int(np.argmax(fast.alarm[300:]))
    )
    assert 0 <= first <= 5  # 2 ln Lambda grows by 36 a sample: over 30 within a few samples
