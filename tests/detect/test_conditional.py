"""Residual statistics scheduled on the operating condition: bias and covariance per cell."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect.conditional import ConditionalStats, condition_features

DT = 0.04


def _record(rng: np.random.Generator, n_runs: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """A hold at 70, a ramp to 100, a hold at 100; the residual's law is set by the
    sample's cell of (level, rate over 1 s): held low, bias +1 and sd 1; rising, sd 5
    and correlated; held high, bias -2 and sd 0.5."""
    level = np.r_[np.full(2000, 70.0), np.linspace(70.0, 100.0, 1000), np.full(2000, 100.0)]
    rho = condition_features(level[None, :, None], DT, 1.0)
    rising = rho[0, :, 1] > 0.5
    low = ~rising & (rho[0, :, 0] < 85.0)
    high = ~rising & (rho[0, :, 0] >= 85.0)
    r = rng.normal(size=(n_runs, level.size, 2))
    r[:, low] += 1.0
    mix = np.array([[5.0, 0.0], [3.0, 4.0]])
    r[:, rising] = r[:, rising] @ mix.T
    r[:, high] = 0.5 * r[:, high] - 2.0
    return r, rho


def _stats() -> ConditionalStats:
    return ConditionalStats([[85.0], [-0.5, 0.5]], min_samples=200)


def test_condition_features_are_the_schedule_and_its_rate_over_the_window() -> None:
    s = np.arange(10.0)[:, None] * 2.0  # 2 units per sample = 50 per second at 0.04 s
    f = condition_features(s, DT, 0.12)  # m = 3 samples
    np.testing.assert_array_equal(f[:, 0], s[:, 0])
    # before the window is full the start is held: (s_k - s_0) / (3 dt)
    np.testing.assert_allclose(f[:3, 1], np.arange(3) * 2.0 / (3 * DT))
    np.testing.assert_allclose(f[3:, 1], 50.0)
    three = condition_features(np.stack([s, s]), DT, 0.12)
    assert three.shape == (2, 10, 2)
    np.testing.assert_array_equal(three[1], f)


def test_each_cell_is_whitened_by_its_own_bias_and_covariance() -> None:
    rng = np.random.default_rng(0)
    r, rho = _record(rng)
    st = _stats().fit(r, rho)
    z = st.transform(*_record(np.random.default_rng(1)))
    # fresh draws: in each stretch (well inside its cell) z has mean 0 and covariance I
    # to Monte-Carlo precision. The cells' estimates come from >= 4 x 900 samples, so
    # their own error (~1/sqrt(3600) relative) adds to the test's (~1/sqrt(n))
    for sl in (slice(100, 1900), slice(2100, 2900), slice(3200, 4900)):
        x = z[:, sl].reshape(-1, 2)
        se = 1.0 / np.sqrt(x.shape[0]) + 1.0 / np.sqrt(3600.0)
        np.testing.assert_allclose(x.mean(axis=0), 0.0, atol=4 * se)
        np.testing.assert_allclose(np.cov(x.T), np.eye(2), atol=4 * np.sqrt(2) * se)
    # the pooled whitening would leave the steady holds far from N(0, I)
    pooled = ConditionalStats([[], []]).fit(r, rho)
    assert pooled.n_cells == 1
    zp = pooled.transform(r, rho)
    assert zp[:, 3200:4900].std() < 0.3


def test_a_cell_with_too_few_samples_takes_the_pooled_estimate() -> None:
    rng = np.random.default_rng(2)
    r, rho = _record(rng, n_runs=1)
    st = ConditionalStats([[85.0], [-0.5, 0.5]], min_samples=1500).fit(r, rho)
    # the ramp cells hold fewer than 1500 samples: they keep the pooled bias
    flat = r.reshape(-1, 2)
    small = np.flatnonzero(st.counts_ < 1500)
    assert small.size >= 1
    for c in small:
        np.testing.assert_allclose(st.bias_[c], flat.mean(axis=0))
    big = np.flatnonzero(st.counts_ >= 1500)
    assert big.size == 2  # the two steady holds
    assert not np.allclose(st.bias_[big[0]], st.bias_[big[1]])


def test_whitened_maps_a_shift_into_the_cells_coordinates() -> None:
    rng = np.random.default_rng(3)
    r, rho = _record(rng)
    st = _stats().fit(r, rho)
    steady_100 = np.array([100.0, 0.0])
    nu = np.array([1.0, 0.0])
    w = st.whitened(nu, steady_100)
    c = int(st.cells(steady_100[None])[0])
    np.testing.assert_allclose(st.chol_[c] @ w, nu, atol=1e-12)
    # and the same for a stack of vectors (a signature)
    stack = np.stack([nu, 2 * nu, -nu])
    np.testing.assert_allclose(st.whitened(stack, steady_100), np.stack([w, 2 * w, -w]))


def test_missing_samples_and_conditions_are_left_out_and_stay_missing() -> None:
    rng = np.random.default_rng(5)
    r, rho = _record(rng, n_runs=2)
    full = _stats().fit(r, rho)
    holed, cond = r.copy(), np.broadcast_to(rho, (*r.shape[:2], 2)).copy()
    holed[0, 10] = np.nan  # a missing residual
    cond[1, 20, 0] = np.nan  # a missing condition
    st = _stats().fit(holed, cond)
    assert st.counts_.sum() == full.counts_.sum() - 2
    z = st.transform(holed, cond)
    assert np.isnan(z[0, 10]).all()
    assert np.isnan(z[1, 20]).all()
    assert np.isfinite(np.delete(z.reshape(-1, 2), [10, r.shape[1] + 20], axis=0)).all()


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ConfigError, match=r"edges\[0\] must be finite and strictly increasing"):
        ConditionalStats([[2.0, 1.0]])
    with pytest.raises(ConfigError, match="min_samples must be an integer >= 2; got 1"):
        ConditionalStats([[1.0]], min_samples=1)
    with pytest.raises(ConfigError, match="edges must give the bins"):
        ConditionalStats([])
    with pytest.raises(ConfigError, match=r"edges\[0\] must be a sequence of bin edges"):
        ConditionalStats([85.0])  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="edges must be a list of bin edges"):
        ConditionalStats(85.0)  # type: ignore[arg-type]
    st = _stats()
    r, rho = _record(np.random.default_rng(4), n_runs=1)
    with pytest.raises(ConfigError, match="must be fitted before transform"):
        st.transform(r, rho)
    with pytest.raises(DataError, match="condition must have 2 variables"):
        st.fit(r, rho[..., :1])
    with pytest.raises(DataError, match=r"condition must be \(R, N, c\) or \(1, N, c\)"):
        st.fit(r, rho[:, :10])
    with pytest.raises(DataError, match="residual has 3 finite samples"):
        st.fit(r[:, :3], rho[:, :3])
    st.fit(r, rho)
    with pytest.raises(DataError, match="residual must have 2 channels; got 3"):
        st.transform(np.zeros((1, r.shape[1], 3)), rho)
    with pytest.raises(DataError, match="vector must be finite with 2 channels"):
        st.whitened(np.ones(3), np.array([100.0, 0.0]))
    with pytest.raises(DataError, match="condition must be one finite point of 2 variables"):
        st.whitened(np.ones(2), np.array([100.0]))
    with pytest.raises(DataError, match="sched must be a finite"):
        condition_features(np.full((3, 1), np.nan), DT, 1.0)
    with pytest.raises(ConfigError, match="memory_s"):
        condition_features(np.zeros((3, 1)), DT, -1.0)
