"""PLS residuals of a static (or FIR) input-output plant: the estimator API and their laws."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2, norm
from sklearn.utils.estimator_checks import parametrize_with_checks

from ssme_detect.core.errors import ConfigError
from ssme_detect.detect import NPThreshold
from ssme_detect.residuals import PLSResidual


@parametrize_with_checks([PLSResidual(), PLSResidual(n_components=1)])
def test_scikit_learn_compatible(estimator, check) -> None:  # type: ignore[no-untyped-def]
    check(estimator)


def _plant(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """6 outputs, a linear function of 4 inputs and the previous sample's, plus noise."""
    g0 = np.random.default_rng(0).standard_normal((4, 6))
    g1 = 0.5 * np.random.default_rng(1).standard_normal((4, 6))
    u = rng.standard_normal((n, 4))
    prev = np.concatenate([u[:1], u[:-1]])
    y = u @ g0 + prev @ g1 + 0.1 * rng.standard_normal((n, 6)) + 3.0
    return u, y


def test_the_whitened_errors_of_fresh_normal_data_alarm_at_the_design_rate() -> None:
    rng = np.random.default_rng(3)
    pls = PLSResidual(n_components=8, lags=1).fit(*_plant(20_000, rng))
    u, y = _plant(20_000, rng)
    r = pls.residual(u, y)
    # With all 8 components PLS is least squares on the 8 regressors and a mean (q = 9).
    # On fresh data r has covariance I + D: S is a Wishart(n - q) / (n - 1) of the errors, so
    # to first order D = -(the whitened S - I), with entry variances 2 / (n - q) on the
    # diagonal and 1 / (n - q) off it; the coefficients' error adds O(q / n) to the
    # covariance, second order. np.cov of the n fresh samples adds 2 / (n - 1) and
    # 1 / (n - 1). The 21 distinct entries are checked together, family-wise false failure
    # 1e-4 (two-sided Bonferroni).
    n, q = 20_000, 9
    var = 1 / (n - q) + 1 / (n - 1)
    sd = np.where(np.eye(6, dtype=bool), np.sqrt(2 * var), np.sqrt(var))
    assert np.all(np.abs(np.cov(r.T) - np.eye(6)) <= norm.isf(1e-4 / (2 * 21)) * sd)
    # The false-alarm rate of a chi-square test at 1 %: the binomial error of the n fresh
    # samples and the fit's, which to first order moves the rate by c f_6(c) tr(D) / 6
    # (sd c f_6(c) sqrt(2 / (6 (n - q))); tests/residuals/test_pca.py::_fit_sd has the
    # derivation; in a seeded 600-fit Monte-Carlo of this pipeline, not run here, the
    # replicates' sd was 8 % below the first-order sd and their bias 0.1 of it).
    alarms = NPThreshold(np.eye(6), 0.01).run(r).alarm.reshape(-1).mean()
    c = float(chi2.ppf(0.99, 6))
    fit_sd = c * float(chi2.pdf(c, 6)) * np.sqrt(2 / (6 * (n - q)))
    assert abs(alarms - 0.01) <= norm.isf(1e-4 / 2) * np.hypot(np.sqrt(0.01 * 0.99 / n), fit_sd)
    # without the lag the regression misses the dynamics: its errors are larger
    static = PLSResidual(n_components=4).fit(*_plant(20_000, np.random.default_rng(4)))
    err_static = np.mean((y - static.predict(u)) ** 2)
    err_fir = np.mean((y - pls.predict(u)) ** 2)
    assert err_fir < 0.5 * err_static


def test_a_sensor_bias_is_seen_in_the_whitened_errors() -> None:
    rng = np.random.default_rng(5)
    pls = PLSResidual(n_components=8, lags=1).fit(*_plant(5000, rng))
    u, y = _plant(2000, rng)
    y[1000:, 2] += 0.6  # six noise standard deviations on one output
    alarm = NPThreshold(np.eye(6), 1e-3).run(pls.residual(u, y)).alarm.reshape(-1)
    assert alarm[:1000].mean() < 0.01
    assert alarm[1000:].mean() > 0.9


def test_bad_settings_are_refused_at_fit() -> None:
    u, y = _plant(100, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="lags must be an integer >= 0"):
        PLSResidual(lags=-1).fit(u, y)
    with pytest.raises(ConfigError, match="n_components must be an integer >= 1"):
        PLSResidual(n_components=0).fit(u, y)
