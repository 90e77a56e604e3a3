"""PCA residuals of a plant without a model: the estimator API, the statistics' laws, faults."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2, ncx2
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


@pytest.mark.slow
def test_the_whitened_coordinates_follow_their_laws_on_fresh_normal_data() -> None:
    rng = np.random.default_rng(1)
    pca = PCAResidual(explained_variance=0.95).fit(_plant(20_000, rng))
    assert pca.n_components_ == 3  # the three factors carry nearly all the variance
    fresh = _plant(20_000, rng)
    t = (
        PCAResidual(explained_variance=0.95, output="scores")
        .fit(_plant(20_000, rng))
        .transform(fresh)
    )
    r = pca.transform(fresh)
    assert t.shape == (20_000, 3)
    assert r.shape == (20_000, 7)
    # unit variance, uncorrelated: the sample covariance is I within its sampling error
    # (sd of a sample variance of N(0, 1) is sqrt(2 / n) ~ 0.01; of a covariance 1/sqrt(n))
    np.testing.assert_allclose(np.cov(r.T), np.eye(7), atol=5 * np.sqrt(2 / 20_000) + 0.02)
    # a chi-square test at 1 % on the residual subspace alarms on 1 % of fresh samples
    alarms = NPThreshold(np.eye(7), 0.01).run(r).alarm.reshape(-1).mean()
    assert abs(alarms - 0.01) <= 4 * np.sqrt(0.01 * 0.99 / 20_000) + 0.002  # + fit error
    # Hotelling's T^2 is the squared length of the whitened scores
    scores = pca.set_params(output="scores").transform(fresh)
    np.testing.assert_allclose(pca.t2(fresh), np.sum(scores**2, axis=1))
    assert np.mean(pca.t2(fresh) > chi2.ppf(0.99, 3)) == pytest.approx(0.01, abs=0.004)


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
    power = float(ncx2.sf(chi2.ppf(1 - 1e-3, 7), 7, delta2))
    assert abs(alarm[1000:].mean() - power) <= 4 * np.sqrt(power * (1 - power) / 1000) + 0.02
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
