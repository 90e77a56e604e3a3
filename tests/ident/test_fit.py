"""Identification of alpha-canonical models: recovery, consistency, identifiability, errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident import (
    AlphaModel,
    AlphaStructure,
    fit_alpha,
    identifiability_rank,
    output_jacobian,
    random_alpha_model,
    select_indices,
    similarity_transform,
)

PROPS = settings(derandomize=True, max_examples=60, deadline=None)


@st.composite
def cases(draw: st.DrawFn) -> tuple[AlphaStructure, int, bool]:
    """A structure with n <= 10, a seed and the input kind (PRBS or Gaussian)."""
    p = draw(st.integers(1, 4))
    idx = tuple(draw(st.integers(1, 4)) for _ in range(p))
    if sum(idx) > 10:
        idx = tuple(min(v, max(1, 10 // p)) for v in idx)
    s = AlphaStructure(idx, draw(st.integers(1, 3)))
    return s, draw(st.integers(0, 2**32 - 1)), draw(st.booleans())


def excitation(rng: np.random.Generator, n_samples: int, m: int, prbs: bool) -> np.ndarray:
    if prbs:
        return rng.choice([-1.0, 1.0], size=(n_samples, m))
    return rng.standard_normal((n_samples, m))


def simulate_ss(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, u: np.ndarray, x0: np.ndarray
) -> np.ndarray:
    """Plain state recursion of any (A, B, C), independent of AlphaModel.simulate."""
    x = x0.copy()
    y = np.empty((u.shape[0], c.shape[0]))
    for t in range(u.shape[0]):
        y[t] = c @ x
        x = a @ x + b @ u[t]
    return y


def innovations_data(
    model: AlphaModel, u: np.ndarray, sigma: float, rng: np.random.Generator
) -> np.ndarray:
    """Records ``(R, N, p)`` of the innovations form with the deadbeat gain as Kalman gain.

    ``y = C x + e`` and ``x(n+1) = A0 x + L y + B u``, with ``e = H^{-1} w`` and ``w``
    white with independent components: output i's equation error is then ``w_i``,
    uncorrelated with every regressor (past data and the current ``y_j``, ``j < i``, whose
    noise holds only ``w_q``, ``q <= j``), so least squares is consistent. (With white
    measurement noise instead, the equation error is coloured and least squares is biased.)
    """
    n_rec, n_samples, _ = u.shape
    h_inv = model.c[:, model.n - model.p :]
    w = sigma * rng.standard_normal((n_rec, n_samples, model.p))
    e = w @ h_inv.T
    x = np.zeros((n_rec, model.n))
    y = np.empty((n_rec, n_samples, model.p))
    for t in range(n_samples):
        y[:, t] = x @ model.c.T + e[:, t]
        x = x @ model.a0.T + y[:, t] @ model.l.T + u[:, t] @ model.b.T
    return y


def markov_error(fitted: AlphaModel, truth: AlphaModel) -> float:
    ref = truth.markov(2 * truth.n)
    return float(np.max(np.abs(fitted.markov(2 * truth.n) - ref)) / np.max(np.abs(ref)))


# -- noise-free recovery ---------------------------------------------------------------------
@PROPS
@given(cases())
def test_noise_free_fit_recovers_markov_parameters_and_is_deadbeat(
    case: tuple[AlphaStructure, int, bool],
) -> None:
    s, seed, prbs = case
    rng = np.random.default_rng(seed)
    truth = random_alpha_model(s, rng)
    n_samples = 10 * s.n_params + 100
    u = excitation(rng, n_samples, s.m, prbs)
    y = truth.simulate(u, rng.standard_normal(s.n))
    fit = fit_alpha(u, y, s.indices)
    assert markov_error(fit.model, truth) <= 1e-8
    assert fit.rank == fit.n_regressors
    assert fit.n_samples_used == n_samples - s.mu
    # (A - L C)^mu = 0 and (A - L C)^(mu-1) != 0 for the identified model
    dead = fit.model.a - fit.model.l @ fit.model.c
    scale = max(1.0, float(np.max(np.abs(fit.model.a))))
    assert np.max(np.abs(np.linalg.matrix_power(dead, s.mu))) <= 1e-12 * scale**s.mu
    if s.mu > 1:
        assert np.max(np.abs(np.linalg.matrix_power(dead, s.mu - 1))) > 0.5
    # the fitted model is the true one: same free parameters
    np.testing.assert_allclose(
        fit.model.params(), truth.params(), atol=1e-7 * np.max(np.abs(truth.params()))
    )


@PROPS
@given(cases())
def test_fit_is_invariant_to_the_state_coordinates_of_the_data(
    case: tuple[AlphaStructure, int, bool],
) -> None:
    s, seed, prbs = case
    rng = np.random.default_rng(seed)
    truth = random_alpha_model(s, rng)
    q, _ = np.linalg.qr(rng.standard_normal((s.n, s.n)))
    t = q * rng.uniform(0.5, 2.0, s.n)  # well-conditioned, far from the identity
    a, b, c = similarity_transform(truth, t)
    u = excitation(rng, 10 * s.n_params + 100, s.m, prbs)
    y = simulate_ss(a, b, c, u, rng.standard_normal(s.n))
    fit = fit_alpha(u, y, s.indices)
    assert markov_error(fit.model, truth) <= 1e-8


def test_several_records_and_an_operating_point() -> None:
    s = AlphaStructure((2, 1), 2)
    rng = np.random.default_rng(3)
    truth = random_alpha_model(s, rng, dt=0.04)
    y0, u0 = np.array([3000.0, 6.0]), np.array([60.0, 70.0])
    du = rng.standard_normal((3, 40, 2))
    dy = np.stack([truth.simulate(du[r], rng.standard_normal(3)) for r in range(3)])
    fit = fit_alpha(du + u0, dy + y0, (2, 1), dt=0.04, y0=y0, u0=u0)
    assert fit.n_samples_used == 3 * (40 - 2)
    assert markov_error(fit.model, truth) <= 1e-8
    np.testing.assert_array_equal(fit.model.y0, y0)
    assert fit.model.dt == 0.04
    # one record alone is too short for these 12 parameters, three stacked are enough
    with pytest.raises(DataError, match="need at least"):
        fit_alpha(du[0, :8] + u0, dy[0, :8] + y0, (2, 1), y0=y0, u0=u0)


# -- noise: consistency at the 1/sqrt(N) rate --------------------------------------------------
@pytest.mark.parametrize(("idx", "m"), [((2, 1), 1), ((1, 1), 2), ((2, 2, 1), 1)])
def test_markov_error_shrinks_like_one_over_root_n(idx: tuple[int, ...], m: int) -> None:
    s = AlphaStructure(idx, m)
    truth = random_alpha_model(s, 5)
    ref = truth.markov(2 * s.n)
    sigma, n_rep = 0.1, 32
    errs, stds = [], []
    for j, n_samples in enumerate((500, 2000, 8000)):
        rng = np.random.default_rng(1000 + j)
        u = rng.standard_normal((n_rep, n_samples, m))
        y = innovations_data(truth, u, sigma, rng)
        sq = []
        for r in range(n_rep):
            fit = fit_alpha(u[r], y[r], idx)
            sq.append(np.sum((fit.model.markov(2 * s.n) - ref) ** 2))
            stds.append(fit.residual_std)
        errs.append(math.sqrt(np.mean(sq)))
    # Least squares is consistent here with error covariance ~ 1/N, so the RMS Markov error
    # over the replicates falls by sqrt(4) = 2 per quadrupling of N. With 32 replicates its
    # sampling spread is about 10 % per length (ratios seen over 45 other seeds: 1.66-2.6),
    # so 1.4 rejects a stalled (biased) estimator without flaking.
    assert errs[0] / errs[1] >= 1.4
    assert errs[1] / errs[2] >= 1.4
    # the regression residual is the equation error w, whose std is sigma
    np.testing.assert_allclose(np.mean(stds, axis=0), sigma, rtol=0.05)


# -- identifiability ---------------------------------------------------------------------------
@settings(derandomize=True, max_examples=15, deadline=None)
@given(cases())
def test_the_structure_is_identifiable(case: tuple[AlphaStructure, int, bool]) -> None:
    s, seed, prbs = case
    rng = np.random.default_rng(seed)
    model = random_alpha_model(s, rng)
    u = excitation(rng, 2 * s.n_params + 4 * s.n, s.m, prbs)
    assert identifiability_rank(model, u) == s.n_params
    assert identifiability_rank(model, np.zeros_like(u)) == 0


def test_output_jacobian_matches_central_differences() -> None:
    s = AlphaStructure((2, 1, 1), 2)
    rng = np.random.default_rng(9)
    model = random_alpha_model(s, rng)
    u = rng.standard_normal((40, 2))
    x0 = rng.standard_normal(s.n)
    jac = output_jacobian(model, u, x0)
    theta, step = model.params(), 1e-6
    fd = np.empty_like(jac)
    for k in range(theta.size):
        dp, dm = theta.copy(), theta.copy()
        dp[k] += step
        dm[k] -= step
        yp = AlphaModel.from_params(s, dp).simulate(u, x0)
        ym = AlphaModel.from_params(s, dm).simulate(u, x0)
        fd[:, k] = (yp - ym).ravel() / (2 * step)
    # central differences: truncation ~ step^2, rounding ~ eps / step ~ 1e-10 relative
    np.testing.assert_allclose(jac, fd, atol=1e-8 * np.max(np.abs(jac)))


# -- order selection -------------------------------------------------------------------------
@pytest.mark.parametrize("criterion", ["bic", "holdout"])
@pytest.mark.parametrize(("idx", "m", "seed"), [((2, 1), 1, 0), ((1, 1), 2, 1), ((2, 2, 1), 1, 2)])
def test_select_indices_finds_the_true_indices(
    idx: tuple[int, ...], m: int, seed: int, criterion: str
) -> None:
    rng = np.random.default_rng(seed)
    truth = random_alpha_model(AlphaStructure(idx, m), rng)
    u = rng.choice([-1.0, 1.0], size=(600, m))
    y = truth.simulate(u, rng.standard_normal(truth.n))
    sel = select_indices(u, y, max_index=3, criterion=criterion)
    assert sel.best == idx
    assert sel.criterion == criterion
    assert sel.scores[idx] == min(sel.scores.values())
    assert len(sel.scores) == 3 ** len(idx)
    assert markov_error(sel.fit.model, truth) <= 1e-8
    assert all(math.isinf(sel.scores[c]) for c in sel.rejected)


def test_select_indices_with_noise_and_given_candidates() -> None:
    s = AlphaStructure((2, 1), 1)
    truth = random_alpha_model(s, 4)
    rng = np.random.default_rng(4)
    u = rng.standard_normal((1, 3000, 1))
    y = innovations_data(truth, u, 0.05, rng)
    sel = select_indices(u[0], y[0], candidates=[(1, 1), (2, 1), (1, 2), (2, 2), (3, 1)])
    assert sel.best == (2, 1)
    assert set(sel.scores) == {(1, 1), (2, 1), (1, 2), (2, 2), (3, 1)}
    with pytest.raises(ConfigError, match="criterion must be 'bic' or 'holdout'"):
        select_indices(u[0], y[0], criterion="aic")
    with pytest.raises(ConfigError, match="candidates must have 2 indices"):
        select_indices(u[0], y[0], candidates=[(1,)])


# -- bad input -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def data() -> tuple[AlphaModel, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    model = random_alpha_model(AlphaStructure((2, 1), 1), rng)
    u = rng.standard_normal((200, 1))
    return model, u, model.simulate(u)


def test_too_few_samples(data: tuple[AlphaModel, np.ndarray, np.ndarray]) -> None:
    _, u, y = data
    # output 0 of (2, 1) with m = 1 has 5 regressors: need 2 + 5 + 1 = 8 samples
    with pytest.raises(DataError, match=r"7 samples per record .* need at least 8"):
        fit_alpha(u[:7], y[:7], (2, 1))
    fit_alpha(u[:8], y[:8], (2, 1))


def test_no_excitation_is_rank_deficient(data: tuple[AlphaModel, np.ndarray, np.ndarray]) -> None:
    model, _, _ = data
    u = np.ones((100, 1))
    x_ss = np.linalg.solve(np.eye(3) - model.a, model.b[:, 0])
    y = model.simulate(u, x_ss)  # at rest at the steady state of a constant input
    with pytest.raises(DataError, match=r"rank-deficient \(rank 1 of 5\): the input does not"):
        fit_alpha(u, y, (2, 1))
    with pytest.raises(DataError, match=r"rank-deficient \(rank 0 of 5\)"):
        fit_alpha(np.zeros((100, 1)), np.zeros((100, 2)), (2, 1))


@pytest.mark.parametrize(
    ("kind", "match"),
    [
        ("nan_u", "u must be finite"),
        ("inf_y", "y must be finite"),
        ("length", "u and y must have the same records and samples"),
        ("dims", r"u must have shape \(n_samples, n_channels\)"),
        ("ndim_mix", "u and y must have the same records and samples"),
    ],
)
def test_malformed_data(
    data: tuple[AlphaModel, np.ndarray, np.ndarray], kind: str, match: str
) -> None:
    _, u, y = data
    u, y = u.copy(), y.copy()
    if kind == "nan_u":
        u[3, 0] = np.nan
    elif kind == "inf_y":
        y[5, 1] = np.inf
    elif kind == "length":
        y = y[:-1]
    elif kind == "dims":
        u = u[:, 0]
    else:
        y = y[None]
    with pytest.raises(DataError, match=match):
        fit_alpha(u, y, (2, 1))


def test_bad_indices(data: tuple[AlphaModel, np.ndarray, np.ndarray]) -> None:
    _, u, y = data
    with pytest.raises(ConfigError, match=r"indices\[1\] must be an integer >= 1; got 0"):
        fit_alpha(u, y, (2, 0))
    with pytest.raises(ConfigError, match="one entry per output: y has 2 outputs; got 3"):
        fit_alpha(u, y, (1, 1, 1))
    with pytest.raises(DataError, match=r"y0 must be a finite array of shape \(2,\)"):
        fit_alpha(u, y, (2, 1), y0=np.zeros(3))


def test_ridge_trades_fit_for_shrinkage_and_zero_ridge_is_plain_least_squares() -> None:
    st_ = AlphaStructure((1, 1), 1)
    model = random_alpha_model(st_, np.random.default_rng(5), spectral_radius=0.8)
    rng = np.random.default_rng(6)
    u = rng.normal(size=(400, 1))
    y = model.simulate(u) + 0.01 * rng.normal(size=(400, 2))
    plain = fit_alpha(u, y, (1, 1))
    np.testing.assert_array_equal(
        plain.model.params(), fit_alpha(u, y, (1, 1), ridge=0.0).model.params()
    )
    # least squares minimises the residual, so any Tikhonov level fits worse, more so
    # as it grows, and a huge level drives every parameter to zero
    stds = [fit_alpha(u, y, (1, 1), ridge=r).residual_std for r in (0.0, 1e-3, 1e-1, 10.0)]
    for a, b in itertools.pairwise(stds):
        assert np.all(b >= a - 1e-15)
    assert np.max(np.abs(fit_alpha(u, y, (1, 1), ridge=1e8).model.params())) < 1e-6
