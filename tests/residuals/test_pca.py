"""PCA residuals of a plant without a model: the estimator API, the statistics' laws, faults."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2, ncx2, norm
from sklearn.utils.estimator_checks import parametrize_with_checks

from ssme_detect.core.errors import ConfigError
from ssme_detect.detect import NPThreshold
from ssme_detect.residuals import PCAResidual


@parametrize_with_checks([PCAResidual(), PCAResidual(n_components=1, output="both")])
def test_scikit_learn_compatible(estimator, check) -> None:  # type: ignore[no-untyped-def]
    check(estimator)


def _plant(n: int, rng: np.random.Generator) -> np.ndarray:
    """10 correlated measurements of 3 latent factors plus independent noise."""
    mix = np.random.default_rng(0).standard_normal((3, 10))
    return rng.standard_normal((n, 3)) @ mix * 2.0 + 0.3 * rng.standard_normal((n, 10)) + 5.0


def _z(k: int) -> float:
    """Two-sided normal quantile for k simultaneous checks, family-wise false failure 1e-4."""
    return float(norm.isf(1e-4 / (2 * k)))


def _fit_sd(c: float, d: int, lam: float, n_fit: int) -> float:
    """Standard deviation, over fits on ``n_fit`` normal samples, of the probability that a
    fresh sample's whitened coordinates r (d of them, mean m, |m|^2 = lam) give |r|^2 > c.

    Under a fitted model, r = m + N(o, I + D): the error of the training mean gives
    o ~ N(0, I / n_fit), and D = -(W - I), W the training sample covariance of the whitened
    coordinates, a Wishart(n_fit - 1, I) / (n_fit - 1) (the training correlation and a fresh
    sample are standardised by the same training scales, so their error cancels to first
    order). To first order P = ncx2.sf(c, d, lam) moves by g 2 m'o + tr(G D), where
    g = dP/dlam = ncx2.pdf(c, d + 2, lam) and, by symmetry about m, G = g I + b m m' / lam
    (scaling the noise across m by 1 + e moves P by (d - 1) g e, as x f_k(x) = k f_(k+2)(x);
    scaling all of it moves P by (c ncx2.pdf(c, d, lam) - lam g) e = (d g + b) e). Hence
    var = 4 g^2 lam / n_fit + 2 tr(G^2) / (n_fit - 1); at lam = 0, c f_d(c) sqrt(2 / (d n)).
    Second-order terms (a bias of order d^2 / n_fit) are left out: in seeded Monte-Carlo runs
    of these tests' fit -> score pipelines (600 to 4000 fits, not run here) the first-order
    sd matched the replicates' to a few per cent and the bias was 0.1 of the total sd, which
    leaves the false-failure probability of a 3.9-sd check at about 1e-4.
    """
    g = float(ncx2.pdf(c, d + 2, lam))
    b = c * float(ncx2.pdf(c, d, lam)) - lam * g - d * g
    var = 4 * g * g * lam / n_fit + 2 * (d * g * g + 2 * g * b + b * b) / (n_fit - 1)
    return float(np.sqrt(var))


@pytest.mark.slow
def test_the_whitened_coordinates_follow_their_laws_on_fresh_normal_data() -> None:
    rng = np.random.default_rng(1)
    pca = PCAResidual(explained_variance=0.95).fit(_plant(20_000, rng))
    assert pca.n_components_ == 3  # the three factors carry nearly all the variance
    fresh = _plant(20_000, rng)
    t = (  # (only its shape is checked: a smaller fit keeps the test fast)
        PCAResidual(explained_variance=0.95, output="scores")
        .fit(_plant(2_000, rng))
        .transform(fresh)
    )
    r = pca.transform(fresh)
    assert t.shape == (20_000, 3)
    assert r.shape == (20_000, 7)
    # unit variance, uncorrelated: the sample covariance is I + D (D the fit's error, see
    # _fit_sd) within the fresh samples' sampling error; an entry's variance is
    # 2 / (n - 1) on the diagonal and 1 / (n - 1) off it for each of the two (fit, fresh),
    # and the 28 distinct entries are checked together
    n = 20_000
    sd = np.where(np.eye(7, dtype=bool), np.sqrt(4 / (n - 1)), np.sqrt(2 / (n - 1)))
    assert np.all(np.abs(np.cov(r.T) - np.eye(7)) <= _z(28) * sd)
    # a chi-square test at 1 % on the residual subspace alarms on 1 % of fresh samples:
    # binomial sampling error of the n fresh samples and the fit's error (_fit_sd)
    alarms = NPThreshold(np.eye(7), 0.01).run(r).alarm.reshape(-1).mean()
    c7 = float(chi2.ppf(0.99, 7))
    assert abs(alarms - 0.01) <= _z(1) * np.hypot(np.sqrt(0.01 * 0.99 / n), _fit_sd(c7, 7, 0, n))
    # Hotelling's T^2 is the squared length of the whitened scores
    scores = pca.set_params(output="scores").transform(fresh)
    np.testing.assert_allclose(pca.t2(fresh), np.sum(scores**2, axis=1))
    c3 = float(chi2.ppf(0.99, 3))
    t2_alarms = np.mean(pca.t2(fresh) > c3)
    assert abs(t2_alarms - 0.01) <= _z(1) * np.hypot(np.sqrt(0.01 * 0.99 / n), _fit_sd(c3, 3, 0, n))


def test_a_sensor_bias_breaks_the_correlation_and_shows_in_the_residual_subspace() -> None:
    rng = np.random.default_rng(2)
    pca = PCAResidual(n_components=3).fit(_plant(5000, rng))
    x = _plant(2000, rng)
    x[1000:, 4] += 1.5  # a bias of 5 noise sd on one channel, well inside its normal range
    spe = pca.spe(x)
    # E[Q] rises by the bias's squared projection on the residual subspace, |P~' b / s|^2
    b = np.zeros(10)
    b[4] = 1.5
    rise = float(np.sum(((b / pca.scale_) @ pca.components_[:, 3:]) ** 2))
    se = np.hypot(spe[1000:].std(), spe[:1000].std()) / np.sqrt(1000)
    assert abs(spe[1000:].mean() - spe[:1000].mean() - rise) <= 4 * se
    assert rise > 8 * se  # and the rise itself is many standard errors
    # the chi-square test on the whitened residual coordinates has the power of a
    # non-central chi2(7, delta^2), delta^2 the bias's whitened squared length there
    alarm = NPThreshold(np.eye(7), 1e-3).run(pca.transform(x)).alarm.reshape(-1)
    proj = (b / pca.scale_) @ pca.components_[:, 3:]
    delta2 = float(np.sum(proj**2 / pca.explained_variance_[3:]))
    c = float(chi2.ppf(1 - 1e-3, 7))
    power = float(ncx2.sf(c, 7, delta2))
    # the binomial error of the 1000 faulty samples and the fit's error (_fit_sd; 5000 samples)
    sd = np.hypot(np.sqrt(power * (1 - power) / 1000), _fit_sd(c, 7, delta2, 5000))
    assert abs(alarm[1000:].mean() - power) <= _z(1) * sd
    assert power > 0.1  # the bias is seen, many times more often than the 0.1 % of false alarms
    assert alarm[:1000].mean() < 0.01


def test_bad_settings_are_refused_at_fit() -> None:
    x = _plant(100, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="explained_variance must be a number in \\(0, 1\\)"):
        PCAResidual(explained_variance=1.5).fit(x)
    with pytest.raises(ConfigError, match="n_components must be an integer in \\[0, 10\\]"):
        PCAResidual(n_components=11).fit(x)
    with pytest.raises(ConfigError, match="output must be one of residual, scores, both"):
        PCAResidual(output="q").fit(x)
