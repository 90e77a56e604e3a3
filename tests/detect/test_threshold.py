"""Neyman-Pearson threshold tests: realised false-alarm probability per sample."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect import NPThreshold
from ssme_detect.ident.alpha import AlphaStructure, random_alpha_model
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter

COV = np.array(
    [[4.0, 1.2, 0.0, 0.3], [1.2, 1.0, 0.1, 0.0], [0.0, 0.1, 2.0, 0.5], [0.3, 0.0, 0.5, 1.5]]
)


@pytest.mark.parametrize("alpha", [1e-2, 1e-3])
def test_chi2_false_alarm_probability_on_iid_gaussian(alpha: float) -> None:
    rng = np.random.default_rng(int(1 / alpha))
    n = 1_000_000
    r = rng.multivariate_normal(np.zeros(4), COV, size=n)
    p_hat = NPThreshold(COV, alpha).run(r).alarm.mean()
    se = np.sqrt(alpha * (1 - alpha) / n)  # binomial standard error
    assert abs(p_hat - alpha) <= 4 * se


@pytest.mark.parametrize("alpha", [1e-2, 1e-3])
def test_channel_mode_is_exact_for_independent_channels(alpha: float) -> None:
    rng = np.random.default_rng(3)
    sig = np.array([2.0, 1.0, 0.5])
    n = 1_000_000
    r = rng.normal(size=(n, 3)) * sig
    p_hat = NPThreshold(np.diag(sig**2), alpha, mode="channel").run(r).alarm.mean()
    assert abs(p_hat - alpha) <= 4 * np.sqrt(alpha * (1 - alpha) / n)


def test_moving_average_correlated_residuals() -> None:
    # deadbeat residuals are moving-average correlated; the marginal false-alarm
    # probability is still alpha, but successive exceedances are dependent, so the
    # standard error comes from batch means (batches of 1,000 >> the MA order 2)
    rng = np.random.default_rng(9)
    n, alpha = 1_000_000, 1e-2
    e = rng.normal(size=(n + 2, 2))
    r = (e[2:] + 0.8 * e[1:-1] + 0.5 * e[:-2]) / np.sqrt(1 + 0.64 + 0.25)
    alarms = NPThreshold(np.eye(2), alpha).run(r).alarm[0]
    batches = alarms.reshape(1000, -1).mean(axis=1)
    se = batches.std(ddof=1) / np.sqrt(batches.size)
    assert se > np.sqrt(alpha * (1 - alpha) / n)  # the correlation inflates the error
    assert abs(alarms.mean() - alpha) <= 4 * se


def test_distribution_free_threshold_covers_at_its_confidence() -> None:
    # the order-statistic threshold has true exceedance probability <= alpha in at least
    # `confidence` of repeated calibrations; 300 repetitions give se sqrt(.95*.05/300) = .013
    rng = np.random.default_rng(11)
    alpha, conf, reps = 1e-2, 0.95, 300
    ok = 0
    for _ in range(reps):
        det = NPThreshold.from_samples(rng.normal(size=(5000, 2)), alpha, confidence=conf)
        # true exceedance of the threshold for N(0, I): chi2 tail, up to the small error of
        # the estimated covariance used to whiten (same for every repetition on average)
        ok += chi2.sf(float(det.threshold), 2) <= alpha * 1.05
    assert ok / reps >= conf - 3 * np.sqrt(conf * (1 - conf) / reps)


def test_bad_input() -> None:
    with pytest.raises(ConfigError, match="alpha must be strictly inside"):
        NPThreshold(np.eye(2), 1.5)
    with pytest.raises(ConfigError, match="positive definite"):
        NPThreshold(-np.eye(2), 0.01)
    with pytest.raises(DataError, match="too few"):
        NPThreshold.from_samples(
            np.zeros((50, 2)) + np.random.default_rng(0).normal(size=(50, 2)), 1e-3
        )
    with pytest.raises(DataError, match="residuals must have shape"):
        NPThreshold(np.eye(2), 0.01).run(np.zeros((10, 3)))


def test_streaming_chunked_and_batch_agree() -> None:
    rng = np.random.default_rng(12)
    r = rng.multivariate_normal(np.zeros(4), COV, size=(2, 3000))
    det = NPThreshold(COV, 1e-2)
    batch = det.run(r)
    det.reset()
    parts = [det.run(r[:, a:b], carry=True) for a, b in ((0, 1000), (1000, 3000))]
    np.testing.assert_array_equal(np.concatenate([p.alarm for p in parts], axis=1), batch.alarm)
    det.reset()
    idx = [a.index for a in (det.update(x) for x in r[0]) if a is not None]
    assert idx == list(np.nonzero(batch.alarm[0])[0])


@pytest.mark.parametrize("alpha", [1e-2, 1e-3])
def test_on_deadbeat_filter_residuals(alpha: float) -> None:
    # the residual of the deadbeat filter (eq. 11) of an exact model with white
    # measurement noise v is the moving average dy1(n) = v(n) - sum_{i=1}^{mu} M_i v(n-i),
    # M_i = C A0^(i-1) L, so its covariance is S = s^2 (I + sum_i M_i M_i'); the
    # exceedance indicators are mu-dependent, so the variance of their mean is
    # (gamma_0 + 2 sum_{k=1}^{mu} gamma_k) / n, with the gammas estimated from the run
    model = random_alpha_model(AlphaStructure((2, 1, 1), 2), 7, spectral_radius=0.8)
    mu, sigma, n = model.structure.mu, 0.05, 1_000_000
    rng = np.random.default_rng(int(1 / alpha) + 1)
    u = rng.normal(size=(n, 2))
    y = StateSpaceModel(model).run(u, np.zeros((n, 3))).prediction
    y += sigma * rng.normal(size=y.shape)
    res = StateVariableFilter(model).run(u, y).residual[mu:]
    m_i = [model.c @ np.linalg.matrix_power(model.a0, i - 1) @ model.l for i in range(1, mu + 1)]
    s = sigma**2 * (np.eye(3) + sum(m @ m.T for m in m_i))
    # variance of a sample covariance of a mu-dependent Gaussian series:
    # sum_{|k|<=mu} (g_ii(k) g_jj(k) + g_ij(k) g_ji(k)) / n <= (2 mu + 1) 2 S_ii S_jj / n
    # (Cauchy-Schwarz on each lag)
    d = np.diag(s)
    se_cov = np.sqrt(2 * np.outer(d, d) * (2 * mu + 1) / res.shape[0])
    assert np.all(np.abs(np.cov(res.T) - s) <= 4 * se_cov)
    alarms = NPThreshold(s, alpha).run(res).alarm[0].astype(float)
    dev = alarms - alarms.mean()
    gam = [np.mean(dev[k:] * dev[: dev.size - k]) for k in range(mu + 1)]
    se = np.sqrt((gam[0] + 2 * sum(gam[1:])) / alarms.size)
    assert abs(alarms.mean() - alpha) <= 4 * se
