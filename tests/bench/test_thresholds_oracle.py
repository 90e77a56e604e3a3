"""The screened calibration is the full bisection's answer; the oracle meets its rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssme_detect.bench.campaign import CampaignSettings
from ssme_detect.bench.detectors import DetectorDesign
from ssme_detect.bench.oracle import cusum_path, oracle_delays
from ssme_detect.bench.thresholds import (
    allowed_alarms,
    calibrate_threshold,
    firing_threshold,
    run_maxima,
    top_runs,
)
from ssme_detect.core.errors import ConfigError


def _ar_noise(rng: np.random.Generator, shape: tuple[int, int, int]) -> np.ndarray:
    # correlated residuals, as the model residuals are
    e = rng.standard_normal(shape)
    out = np.empty_like(e)
    out[:, 0] = e[:, 0]
    for k in range(1, shape[1]):
        out[:, k] = 0.6 * out[:, k - 1] + e[:, k]
    return out


def _design(test: str, r: np.ndarray) -> tuple[DetectorDesign, float, float]:
    """A design of ``test`` on residuals ``r``, their hours, and a target of 20 alarms."""
    cov = np.cov(r.reshape(-1, 2).T)
    sig = np.broadcast_to(np.eye(2), (10, 2, 2)).copy()
    shifts = (np.array([0.8, 0.0]), np.array([0.0, 0.8]))
    d = DetectorDesign(f"{test}/x", test, "x", cov, shifts if test in ("cusum", "sprt") else (),
                       sig if test == "glr" else None)  # fmt: skip
    hours = r.shape[0] * r.shape[1] * 0.04 / 3600
    return d, hours, 20.0 / hours  # 20 alarms allowed


@pytest.mark.parametrize("test", ["np", "chi2", "cusum", "sprt", "glr"])
def test_threshold_is_the_smallest_with_at_most_k_alarms(test: str) -> None:
    rng = np.random.default_rng(3)
    r = _ar_noise(rng, (300, 200, 2))
    d, hours, target = _design(test, r)
    k = allowed_alarms(target, hours)
    parts = np.array_split(np.arange(r.shape[0]), 3)
    maxima = [run_maxima(d, r[p]) for p in parts]
    cands = [r[p][top_runs(m, k)] for p, m in zip(parts, maxima, strict=True)]
    th = calibrate_threshold(d, np.concatenate(maxima), cands, target_per_hour=target, hours=hours)
    total = int(d.build(th.value).run(r).n_alarms.sum())  # over every run, not the candidates
    assert total == th.count <= k
    below = th.value * (1 - 1e-6)
    assert int(d.build(below).run(r).n_alarms.sum()) > k


@pytest.mark.parametrize("test", ["np", "chi2", "cusum", "sprt", "glr"])
def test_per_firing_threshold_is_the_smallest_with_at_most_k_runs_alarmed(test: str) -> None:
    rng = np.random.default_rng(5)
    r = _ar_noise(rng, (300, 200, 2))
    # a persistent excursion in 5 runs (fewer than the 20 allowed), as the model's error
    # in a transient: restarted, each of them alarms again and again at a threshold set
    # in the noise's tail, so the two counts differ
    r[::60, 40:190, 0] += 2.0
    d, hours, target = _design(test, r)
    k = allowed_alarms(target, hours)
    th = calibrate_threshold(d, run_maxima(d, r), [], target_per_hour=target, hours=hours,
                             per_firing=True)  # fmt: skip
    alarmed = int(np.count_nonzero(d.build(th.value).run(r).n_alarms))
    assert alarmed == th.count <= k
    below = th.value * (1 - 1e-6)
    assert int(np.count_nonzero(d.build(below).run(r).n_alarms)) > k
    if test in ("cusum", "sprt", "glr"):
        # the restarted count at the same threshold is larger: the clusters
        assert int(d.build(th.value).run(r).n_alarms.sum()) > alarmed


def test_firing_threshold_edges() -> None:
    m = np.array([3.0, 1.0, 2.0, -np.inf, 2.0])
    h, n = firing_threshold(m, 1)
    assert (h, n) == (np.nextafter(2.0, np.inf), 1)
    h, n = firing_threshold(m, 2)  # a tie at the cut: both tied runs drop out
    assert (h, n) == (np.nextafter(2.0, np.inf), 1)
    assert firing_threshold(m, 5) == (1e-9, 4)  # every run may alarm: the floor
    assert firing_threshold(np.full(4, -np.inf), 1) == (1e-9, 0)


def test_campaign_refuses_an_unknown_false_alarm_count() -> None:
    with pytest.raises(
        ConfigError, match=r"false_alarms must be one of \['firing', 'restart'\]; got 'every'"
    ):
        CampaignSettings(false_alarms="every")


def test_cusum_path_restarts() -> None:
    s = np.array([[1.0, 1.0, 1.0, -5.0, np.nan, 2.0, 2.0]])
    stat, alarm = cusum_path(s, 2.0)
    np.testing.assert_array_equal(alarm[0], [False, True, False, False, False, True, True])
    np.testing.assert_allclose(stat[0], [1, 2, 1, 0, 0, 2, 2])


def test_the_oracle_meets_its_false_alarm_rate_and_detects_a_step() -> None:
    rng = np.random.default_rng(11)
    n_runs, n, p, dt = 12, 400, 4, 0.04
    var = np.array([36.0, 3e-4, 1200.0, 500.0])
    bind = np.full(n_runs, 100)
    sig = np.zeros((n_runs, n, p))
    sig[:, 100:] = np.sqrt(var) * np.array([0.5, 0.0, 0.3, 0.0])  # a 0.58-sigma step
    noise = rng.standard_normal((n_runs, n, p)) * np.sqrt(var)
    seeds = np.arange(n_runs)
    # fault-free data: every alarm is false; over 12 runs x 20 calibrations-worth of hours
    free = oracle_delays(noise, sig, bind, var, dt=dt, target_per_hour=20.0,
                         nominal_hours=2.0, seeds=seeds)  # fmt: skip
    # counting: each run's threshold was set for 20/h over 2 h of null draws; on these
    # 12 runs x 300 post-binding samples (0.04 h) the expected count is at most 0.8
    hours = n_runs * n * dt / 3600
    lam = 20.0 * hours
    n_alarms = int((free.first_alarm >= 0).sum())
    assert n_alarms <= lam + 3 * math.sqrt(lam) + 1
    hit = oracle_delays(noise + sig, sig, bind, var, dt=dt, target_per_hour=20.0,
                        nominal_hours=2.0, seeds=seeds)  # fmt: skip
    assert (hit.first_alarm >= 100).all()
    delay = (hit.first_alarm - 100) * dt
    # K = 0.17 nats/sample; the threshold is of order ln(ARL0) ~ 8: about 2 s
    assert 0.3 < np.median(delay) < 4.0
    assert np.isfinite(hit.asymptotic_s).all()
    # one alarm per null run: the threshold can only be lower (fewer alarms to count)
    once = oracle_delays(noise + sig, sig, bind, var, dt=dt, target_per_hour=20.0,
                         nominal_hours=2.0, seeds=seeds, per_firing=True)  # fmt: skip
    assert (once.threshold <= hit.threshold).all()
    assert (once.first_alarm >= 100).all()


def test_first_sample_power_is_the_one_sample_neyman_pearson_power() -> None:
    from scipy.stats import norm

    from ssme_detect.bench.oracle import first_sample_power

    dt, rate = 0.04, 1.0
    z = norm.isf(rate * dt / 3600.0)  # 4.24: one fault-free sample's level at 1/h
    var = np.array([36.0, 4e-4, 900.0])
    n, b = 30, 10
    sig = np.zeros((3, n, 3))
    step = np.array([1.0, 0.0, 2.0])
    step *= z / np.sqrt(np.sum(step**2 / var))  # d = z on the first sample: power 1/2
    sig[0, b + 1 :] = step  # binds at b, shows one sample later (a stuck valve's lag)
    sig[1, b + 1 :] = 2 * step
    d, p1 = first_sample_power(sig, np.array([b, b, -1]), var, dt=dt, target_per_hour=rate)
    np.testing.assert_allclose(d[:2], [z, 2 * z])
    np.testing.assert_allclose(p1[:2], [0.5, norm.cdf(z)])
    assert np.isnan(d[2])
    assert np.isnan(p1[2])
    # the test it describes, by Monte Carlo: the matched statistic on the first sample
    rng = np.random.default_rng(4)
    e = step + rng.standard_normal((20_000, 3)) * np.sqrt(var)
    stat = e @ (step / var) / z
    # binomial se of a share of 1/2 on 20 000 draws is 0.0035: 4 se
    assert abs(np.mean(stat > z) - 0.5) < 0.014


@pytest.mark.parametrize(("cal_hours", "lo", "hi"), [(10.0, 0.08, 1.0), (40.0, 0.0, 0.07)])
def test_four_times_the_hours_keep_the_count_within_its_garwood_interval(
    cal_hours: float, lo: float, hi: float
) -> None:
    # The campaign's rule on a continuous statistic: the threshold lies just above the
    # (k+1)-th largest of the calibration runs' maxima, k = floor(1/h x cal_hours); the
    # false alarms are then counted on 10 h of other runs (16 s runs, as the quick
    # campaign's). Only the maxima's ranks matter, so uniform maxima stand for any.
    from ssme_detect.bench.metrics import garwood_rate

    rng = np.random.default_rng(8)
    runs_per_hour = 3600.0 / 15.6  # valid seconds per run after the burn-in
    n_cal, n_cnt = round(cal_hours * runs_per_hour), round(10.0 * runs_per_hour)
    k = allowed_alarms(1.0, cal_hours)
    misses = []
    for _ in range(600):
        h, _count = firing_threshold(rng.random(n_cal), k)
        n = int(np.sum(rng.random(n_cnt) >= h))
        r = garwood_rate(n, 10.0)
        misses.append(not r.lo <= 1.0 <= r.hi)
    share = float(np.mean(misses))
    # measured 0.117 at 10 h and 0.044 at 40 h (a Poisson count at the exact rate: 0.024);
    # binomial se on 600 draws <= 0.013: the bounds sit 3 se from those values
    assert lo <= share <= hi
