"""filterpy residual sources: Kalman innovations feed the detectors; MMAE isolates."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect import CUSUM, GaussianShift, KalmanInnovations, NPThreshold, mmae_bank
from ssme_detect.ident.alpha import AlphaModel, AlphaStructure, random_alpha_model


def _simulate(model: AlphaModel, u: np.ndarray, q: float, r: float, rng) -> np.ndarray:  # type: ignore[no-untyped-def]
    x = np.zeros(model.n)
    y = np.empty((u.shape[0], model.p))
    for k in range(u.shape[0]):
        y[k] = model.c @ x + rng.normal(0, np.sqrt(r), model.p)
        x = model.a @ x + model.b @ u[k] + rng.normal(0, np.sqrt(q), model.n)
    return y


@pytest.fixture(scope="module")
def model() -> AlphaModel:
    return random_alpha_model(
        AlphaStructure((1, 1), 1), np.random.default_rng(0), spectral_radius=0.8
    )


def test_innovations_are_white_with_covariance_s(model: AlphaModel) -> None:
    rng = np.random.default_rng(1)
    u = rng.normal(size=(20_000, 1))
    y = _simulate(model, u, 0.01, 0.04, rng)
    res = KalmanInnovations(model, 0.01, 0.04).run(u, y)
    g = res.innovations[200:]
    s = res.steady_covariance
    # whitened innovations have unit covariance: se of a variance estimate ~ sqrt(2/n)
    z = np.linalg.solve(np.linalg.cholesky(s), g.T).T
    n = z.shape[0]
    np.testing.assert_allclose(np.cov(z.T), np.eye(2), atol=4 * np.sqrt(2 / n))
    # and no lag-1 correlation: se 1/sqrt(n)
    lag1 = np.mean(z[1:, 0] * z[:-1, 0])
    assert abs(lag1) <= 4 / np.sqrt(n)
    # they feed the same detectors: NP on the innovations keeps its per-sample alpha
    p_hat = NPThreshold(s, 1e-2).run(g).alarm.mean()
    assert abs(p_hat - 1e-2) <= 4 * np.sqrt(1e-2 * 0.99 / n)


def test_a_sensor_bias_shows_in_the_innovations(model: AlphaModel) -> None:
    rng = np.random.default_rng(2)
    u = rng.normal(size=(3000, 1))
    y = _simulate(model, u, 0.01, 0.04, rng)
    y[1500:, 0] += 1.0  # bias on the first output
    res = KalmanInnovations(model, 0.01, 0.04).run(u, y)
    s = res.steady_covariance
    det = CUSUM(GaussianShift(np.array([0.5, 0.0]), s), 8.0, two_sided=True, restart=False)
    first = det.run(res.innovations).first_alarm[0]
    assert 1500 <= first < 1600


def test_mmae_bank_picks_the_true_hypothesis(model: AlphaModel) -> None:
    rng = np.random.default_rng(3)
    other = AlphaModel(model.structure, model.k, model.h, model.b * 1.8, dt=model.dt)
    u = rng.normal(size=(600, 1))
    y = _simulate(other, u, 0.01, 0.04, rng)
    res = mmae_bank({"nominal": model, "gain fault": other}, u, y, 0.01, 0.04)
    assert res.names[res.decision[-1]] == "gain fault"
    assert res.probability[-1, 1] > 0.99


def test_bad_input(model: AlphaModel) -> None:
    with pytest.raises(ConfigError, match="positive definite"):
        KalmanInnovations(model, -1.0, 0.04)
    with pytest.raises(DataError, match="u must be"):
        KalmanInnovations(model, 0.01, 0.04).run(np.zeros((10, 2)), np.zeros((10, 2)))
    with pytest.raises(ConfigError, match="at least two"):
        mmae_bank({"a": model}, np.zeros((5, 1)), np.zeros((5, 2)), 0.01, 0.04)
