"""CUSUM: run lengths against the exact integral equation and Siegmund's approximation.

Reference values (../shared/reference/detection-theory.md; Basseville & Nikiforov 1993):
tabular CUSUM k = 0.5, h = 5 (the LLR CUSUM of a 1-sigma shift): ARL0 930.9, delay 10.38;
Siegmund: 938 and 10.34.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect import CUSUM, GaussianShift, llr_cusum_arl, siegmund_arl
from ssme_detect.detect.arl import threshold_for_arl0


def test_integral_equation_reproduces_the_published_values() -> None:
    assert llr_cusum_arl(5.0, 1.0, fault=False) == pytest.approx(930.9, abs=0.05)
    assert llr_cusum_arl(5.0, 1.0, fault=True) == pytest.approx(10.38, abs=0.005)
    assert siegmund_arl(5.0, 1.0, fault=False) == pytest.approx(938.0, abs=0.5)
    assert siegmund_arl(5.0, 1.0, fault=True) == pytest.approx(10.34, abs=0.005)
    assert threshold_for_arl0(930.887, 1.0) == pytest.approx(5.0, abs=1e-4)


def _run_lengths(
    det: CUSUM,
    mean: float,
    sigma: float,
    n_runs: int,
    max_len: int,
    rng: np.random.Generator,
    chunk: int = 1000,
) -> np.ndarray:
    """First-alarm run lengths (samples up to and including the alarm) of n_runs streams."""
    det.reset()
    first = np.full(n_runs, -1)
    done = 0
    while done < max_len and np.any(first < 0):
        r = rng.normal(mean, sigma, size=(n_runs, chunk, 1))
        res = det.run(r, carry=True)
        hit = res.first_alarm
        new = (first < 0) & (hit >= 0)
        first[new] = done + hit[new] + 1
        done += chunk
    return first


@pytest.mark.parametrize("b", [0.5, 1.0, 2.0])
def test_arl0_and_delay_match_the_markov_chain(b: float) -> None:
    rng = np.random.default_rng(int(b * 100))
    det = CUSUM.from_arl0(GaussianShift.scalar(b), 930.9, restart=False)
    exact0 = llr_cusum_arl(det.h, b, fault=False)
    exact1 = llr_cusum_arl(det.h, b, fault=True)
    # ARL0: run lengths are close to geometric, so sd ~ mean; 6,000 runs give a standard
    # error of 1/sqrt(6000) = 1.3% of the mean: 5% is about 3.9 standard errors
    n0 = 6000
    rl0 = _run_lengths(det, 0.0, 1.0, n0, 20 * 931, rng)
    assert np.all(rl0 > 0)  # none censored
    se0 = rl0.std() / np.sqrt(n0)
    assert abs(rl0.mean() - exact0) <= 0.05 * exact0
    assert 0.05 * exact0 >= 3 * se0  # the tolerance is at least three standard errors
    # delay (zero-state ARL1): 4,000 runs, se from the sample sd (a few % of the mean at most)
    n1 = 4000
    rl1 = _run_lengths(det, b, 1.0, n1, 2000, rng, chunk=200)
    se1 = rl1.std() / np.sqrt(n1)
    assert abs(rl1.mean() - exact1) <= 0.05 * exact1
    assert 0.05 * exact1 >= 3 * se1  # the tolerance is at least three standard errors
    # Siegmund's approximation within 10% (deterministic comparison)
    assert siegmund_arl(det.h, b, fault=False) == pytest.approx(exact0, rel=0.10)
    assert siegmund_arl(det.h, b, fault=True) == pytest.approx(exact1, rel=0.10)


def test_two_sided_arl0_combines_the_sides() -> None:
    # symmetric two-sided CUSUM: 1/ARL = 1/ARL+ + 1/ARL-, so each side gets 2 x ARL0
    shift = GaussianShift.scalar(1.0)
    det = CUSUM.from_arl0(shift, 500.0, two_sided=True, restart=False)
    assert llr_cusum_arl(det.h, 1.0, fault=False) == pytest.approx(1000.0, rel=1e-6)
    rng = np.random.default_rng(7)
    rl = _run_lengths(det, 0.0, 1.0, 4000, 20_000, rng)
    # se ~ 500/sqrt(4000) = 1.6%; 6% is ~3.8 se (the sides are not exactly independent
    # renewal processes, hence no exact formula: the combination rule is the reference)
    assert rl.mean() == pytest.approx(500.0, rel=0.06)


def test_vector_shift_reduces_to_its_llr() -> None:
    cov = np.array([[2.0, 0.3], [0.3, 1.0]])
    shift = GaussianShift(np.array([1.0, -0.5]), cov)
    det = CUSUM(shift, 4.0, restart=False)
    r = np.random.default_rng(1).multivariate_normal([0, 0], cov, size=300)
    g, out = 0.0, []
    for s in shift.llr(r):
        g = max(0.0, g + s)
        out.append(g)
    np.testing.assert_allclose(det.run(r).statistic[0], out, rtol=1e-12, atol=1e-12)


def test_streaming_chunks_and_batch_agree() -> None:
    rng = np.random.default_rng(2)
    r = rng.normal(0.3, 1.0, size=(3, 500, 1))
    det = CUSUM(GaussianShift.scalar(1.0), 3.0, two_sided=True)
    batch = det.run(r)
    det.reset()
    parts = [det.run(r[:, a:b], carry=True) for a, b in ((0, 123), (123, 400), (400, 500))]
    np.testing.assert_array_equal(
        np.concatenate([p.statistic for p in parts], axis=1), batch.statistic
    )
    np.testing.assert_array_equal(np.concatenate([p.alarm for p in parts], axis=1), batch.alarm)
    det.reset()
    alarms = [det.update(x) for x in r[1, :, 0]]
    idx = [a.index for a in alarms if a is not None]
    assert idx == list(np.nonzero(batch.alarm[1])[0])


def test_missing_samples_are_skipped_and_flagged() -> None:
    r = np.random.default_rng(3).normal(size=(1, 50, 1))
    r[0, [5, 6, 20]] = np.nan
    res = CUSUM(GaussianShift.scalar(1.0), 100.0).run(r)
    assert list(np.nonzero(res.skipped[0])[0]) == [5, 6, 20]
    assert res.statistic[0, 5] == res.statistic[0, 4] == res.statistic[0, 6]
    clean = CUSUM(GaussianShift.scalar(1.0), 100.0).run(r[:, ~np.isnan(r[0, :, 0])])
    np.testing.assert_allclose(res.statistic[0, ~res.skipped[0]], clean.statistic[0])


def test_dropouts_leave_the_false_alarm_rate_per_valid_sample_unchanged() -> None:
    rng = np.random.default_rng(4)
    det = CUSUM.from_arl0(GaussianShift.scalar(1.0), 200.0)
    r = rng.normal(size=(200, 5000, 1))
    base = det.run(r).n_alarms.sum() / r[..., 0].size
    drop = r.copy()
    drop[rng.random(drop.shape) < 0.01] = np.nan
    res = det.run(drop)
    rate = res.n_alarms.sum() / (~res.skipped).sum()
    # alarms are ~Poisson: ~5,000 of them, se of a rate ~ rate/sqrt(5000) = 1.4%; 5.6% = 4 se
    assert rate == pytest.approx(base, rel=0.056)


def test_bad_input() -> None:
    with pytest.raises(ConfigError, match="positive definite"):
        GaussianShift(np.array([1.0, 0.0]), np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(ConfigError, match="nu must be"):
        GaussianShift(np.array([1.0]), np.eye(2))
    with pytest.raises(ConfigError, match="h must be > 0"):
        CUSUM(GaussianShift.scalar(1.0), -1.0)
    with pytest.raises(DataError, match="residuals must have shape"):
        CUSUM(GaussianShift.scalar(1.0), 1.0).run(np.zeros((2, 10, 3)))


def test_brook_evans_markov_chain_matches_the_integral_equation() -> None:
    # the Markov chain of Brook & Evans (1972) converges as N^-2 to the integral
    # equation's solution; with a Richardson step at N = 200 the two agree to 1e-5
    # (reference: ARL0 930.9 and delay 10.38 for k = 0.5, h = 5)
    from ssme_detect.detect.arl import brook_evans_arl, cusum_arl

    for mean in (-0.5, 0.0, 0.5, 1.5):
        exact = cusum_arl(5.0, mean, 1.0)
        assert abs(brook_evans_arl(5.0, mean, 1.0) / exact - 1.0) < 1e-5
    plain = brook_evans_arl(5.0, -0.5, 1.0, richardson=False)
    assert 1e-5 < abs(plain / cusum_arl(5.0, -0.5, 1.0) - 1.0) < 1e-3
    assert abs(brook_evans_arl(5.0, -0.5, 1.0) - 930.9) < 0.05
    h = threshold_for_arl0(930.9, 1.0, method="brook-evans")
    assert abs(h - 5.0) < 1e-3


def test_a_dropout_right_after_an_alarm_holds_the_restarted_statistic() -> None:
    # restart policy (detect/base.py): after an alarm the state is fresh, so a skipped
    # sample that follows shows the fresh statistic 0, in run and in update alike
    det = CUSUM(GaussianShift.scalar(1.0), 3.0)
    r = np.array([5.0, np.nan, 0.2])[:, None]
    res = det.run(r)
    assert res.alarm[0].tolist() == [True, False, False]
    assert res.statistic[0, 1] == 0.0
    assert res.skipped[0, 1]
    alarms = [det.update(x) for x in r]
    assert alarms[0] is not None
    assert alarms[0].statistic == pytest.approx(4.5)
    assert alarms[1] is None
    assert det._state is not None
    assert det._state["stat"][0] == 0.0


@pytest.mark.parametrize("b", [7.6, 8.7, 10.0, 15.0, 40.0])
def test_from_arl0_serves_any_shift_size(b: float) -> None:
    """Above about 7.5 sigma scipy's bracket failed; now the threshold is the floor or a root,
    and the mean time to false alarm is never below the target."""
    from ssme_detect.detect.arl import H_FLOOR, achieved_arl0

    for target in (9.0e4, 1.0e7):
        det = CUSUM.from_arl0(GaussianShift.scalar(b), target)
        assert det.h >= H_FLOOR
        got = achieved_arl0(det.h, b)
        if det.h > H_FLOOR:
            assert got == pytest.approx(target, rel=1e-6)
        else:  # the one-sample test: 1 / Phi(-b/2) at least the target
            assert got >= target


def test_the_floor_threshold_alarms_at_the_one_sample_rate() -> None:
    """b = 6 asks for ARL0 = 500 but 1/Phi(-3) = 741 samples already: a floor threshold whose
    false-alarm rate per sample, counted on 2e6 samples, is Phi(-3) (binomial error)."""
    from scipy.stats import norm

    from ssme_detect.detect.arl import H_FLOOR

    det = CUSUM.from_arl0(GaussianShift.scalar(6.0), 500.0)
    assert det.h == H_FLOOR
    rng = np.random.default_rng(11)
    n = 2_000_000
    alarms = int(det.run(rng.standard_normal((n, 1))).alarm.sum())
    p = float(norm.sf((H_FLOOR + 18.0) / 6.0))  # P(one-sample LLR >= h) from the zero state
    assert abs(alarms - n * p) <= 4.0 * np.sqrt(n * p * (1 - p))
