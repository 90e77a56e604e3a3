"""Split-conformal quantiles, the Mahalanobis gate and the severity ensemble, on synthetic data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssme_detect.classify.conformal import conformal_quantile
from ssme_detect.classify.ensemble import SeverityEnsemble
from ssme_detect.classify.openset import MahalanobisGate
from ssme_detect.core.errors import ConfigError, DataError


def test_conformal_quantile_is_the_finite_sample_order_statistic() -> None:
    s = np.arange(1.0, 21.0)  # 20 scores: the ceil(21 * 0.9) = 19th smallest, where
    assert conformal_quantile(s, 0.1) == 19.0  # forgetting the +1 would give the 18th
    with pytest.raises(DataError, match="at least 9 finite values"):
        conformal_quantile(np.arange(8.0), 0.1)
    with pytest.raises(ConfigError, match="alpha must be in"):
        conformal_quantile(s, 0.0)


def test_conformal_quantile_covers_new_scores_at_least_at_its_level() -> None:
    # P(s_new <= q) is Beta-distributed with mean k/(n+1) >= 1 - alpha; averaged over
    # 4000 calibration draws its se is about sqrt(alpha(1-alpha)/n)/sqrt(4000)
    rng = np.random.default_rng(0)
    n, alpha, reps = 40, 0.1, 4000  # k = 37: 0.902; without the +1 it would be 36: 0.878
    q = np.array([conformal_quantile(rng.exponential(size=n), alpha) for _ in range(reps)])
    cover = 1.0 - np.exp(-q)  # exact P(s_new <= q) for exponential scores
    k = math.ceil((n + 1) * (1 - alpha))
    assert cover.mean() == pytest.approx(k / (n + 1), abs=4 * 0.05 / np.sqrt(reps))


def test_gate_keeps_known_classes_and_rejects_a_far_one() -> None:
    rng = np.random.default_rng(1)
    means = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]])

    def draw(n: int) -> tuple[np.ndarray, np.ndarray]:
        y = np.repeat(np.arange(3), n)
        return means[y] + rng.normal(size=(3 * n, 3)), y

    z, y = draw(200)
    zc, yc = draw(100)
    gate = MahalanobisGate(alpha=0.05).fit(z, y, zc, yc)
    zt, _ = draw(1000)
    p_unknown = 1.0 - gate.known(zt).mean()
    # conformal: P(unknown) <= alpha (up to 1/(n_cal+1)), binomial se on 3000 draws
    assert p_unknown <= 0.05 + 3 * np.sqrt(0.05 * 0.95 / 3000)
    far = np.array([0.0, 0.0, 8.0]) + rng.normal(size=(500, 3))
    assert gate.known(far).mean() < 0.02
    with pytest.raises(DataError, match="classes that y does not"):
        MahalanobisGate().fit(z, y, zc, np.full_like(yc, 7))


def test_ensemble_interval_covers_and_the_estimate_is_not_clamped() -> None:
    rng = np.random.default_rng(2)

    def draw(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = rng.normal(size=(n, 3))
        y = 2.0 * x[:, 0] + 0.5 * x[:, 1] ** 2 + rng.normal(0.0, 0.3, size=n)
        return x, y, 1.5 * x[:, 0]  # a base estimate with the wrong slope

    x, y, b = draw(300)
    xc, yc, bc = draw(200)
    ens = SeverityEnsemble(n_members=4, seed=3).fit(x, y, b, xc, yc, bc)
    xt, yt, bt = draw(2000)
    mean, lo, hi = ens.interval(xt, bt)
    cover = np.mean((lo <= yt) & (yt <= hi))
    se = np.sqrt(0.09 / 2000 + 0.09 / 200)  # test draw and calibration draw, independent
    assert 0.9 - 3 * se <= cover <= 0.9 + 1 / 201 + 3 * se
    assert np.mean(np.abs(mean - yt)) < 0.5  # the correction learned the slope
    big = np.array([[6.0, 0.0, 0.0]])  # far outside the training inputs
    assert ens.predict(big, np.array([9.0]))[0][0] > y.max()  # no clamp to the range
    with pytest.raises(DataError, match="one target and one base each"):
        SeverityEnsemble().fit(x, y[:-1], b, xc, yc, bc)
