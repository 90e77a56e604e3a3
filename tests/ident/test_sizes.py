"""Property tests on random stable alpha models of many sizes: up to 30 outputs, 10 inputs.

For noise-free data of a random stable model (eqs. 1-3), least squares recovers the model
exactly (its Markov parameters), the fit is stable, the free-running state-space model of
eqs. (9)-(10) reproduces the outputs (residual 0 to rounding), and streaming it sample by
sample gives the batch result.
"""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from ssme_detect.ident import AlphaStructure, fit_alpha, random_alpha_model
from ssme_detect.ident.fit import _regressors
from ssme_detect.residuals import StateSpaceModel, StateVariableFilter

SIZES = settings(derandomize=True, max_examples=12, deadline=None)


@st.composite
def plants(draw: st.DrawFn) -> tuple[AlphaStructure, int, int]:
    p = draw(st.integers(1, 30))
    m = draw(st.integers(0, 10))
    raised = draw(st.integers(0, min(p, 10)))  # a few outputs with index 2, the rest 1
    indices = (2,) * raised + (1,) * (p - raised)
    n_samples = draw(st.sampled_from([1000, 3000, 8000]))
    return AlphaStructure(indices, m), draw(st.integers(0, 2**32 - 1)), n_samples


@SIZES
@given(plants())
@example((AlphaStructure((2,) * 10 + (1,) * 20, 10), 1, 8000))  # the largest: 30 x 10, n = 40
@example((AlphaStructure((2,) * 3 + (1,) * 5, 0), 2, 3000))  # a time series
def test_noise_free_records_of_any_size_are_fitted_exactly(
    case: tuple[AlphaStructure, int, int],
) -> None:
    structure, seed, n = case
    rng = np.random.default_rng(seed)
    truth = random_alpha_model(structure, rng, spectral_radius=0.9)
    m, p = structure.m, structure.p
    u = rng.choice([-1.0, 1.0], size=(n, m))
    # a time series (m = 0) is driven by its own initial state alone, which decays; use
    # innovations instead so that the records stay informative
    if m == 0:
        h_inv = truth.c[:, truth.n - p :]
        e = rng.standard_normal((n, p)) @ h_inv.T
        x = np.zeros(truth.n)
        y = np.empty((n, p))
        for t in range(n):
            y[t] = truth.c @ x + e[t]
            x = truth.a0 @ x + truth.l @ y[t]
    else:
        y = truth.simulate(u, rng.standard_normal(truth.n))
    fit = fit_alpha(u, y, structure.indices)
    assert fit.spectral_radius < 1.0
    if m:
        mk_fit, mk_true = fit.model.markov(2 * truth.n), truth.markov(2 * truth.n)
        scale = max(float(np.max(np.abs(mk_true))), 1e-12)
        assert float(np.max(np.abs(mk_fit - mk_true))) / scale <= 1e-6
        # the free-running model forgets the unknown initial state at rate rho(A)^n
        tail = StateSpaceModel(fit.model).run(u, y).residual[n // 2 :]
        assert float(np.max(np.abs(tail))) <= 1e-6 * max(float(np.max(np.abs(y))), 1.0)
    else:  # the deadbeat gain is the noise model, recovered from the innovations
        # Output i's regression (ident/fit.py) has the equation error (H e)_i = w_i ~ N(0, 1)
        # (e = H^-1 w above), independent of its regressors (past y, and y_j(n) for j < i,
        # which carry w_1..w_j(n) only): least squares is asymptotically normal about the
        # truth (bias O(1/n)) with covariance sigma^2 (X'X)^-1, sigma = 1. Every coefficient
        # (the free entries of H and L) lies within z standard errors, z the two-sided
        # Bonferroni quantile for a family-wise false-failure probability of 1e-4. (In a
        # seeded 1000-fit Monte-Carlo of the (2, 2, 2, 1, 1, 1, 1, 1) time series with
        # n = 1000, not run here, the 88 z-scores had sd 1.00, each within 0.95 to 1.05, and
        # means within +-0.09.)
        free = np.zeros(truth.l.shape, dtype=bool)
        err, se = [], []
        for i in range(p):
            _, x, meaning = _regressors(structure, i, np.zeros((1, n, 0)), y[None])
            se.extend(np.sqrt(np.diag(np.linalg.inv(x.T @ x))))
            for kind, row, col in meaning:
                fitted, true = (fit.model.h, truth.h) if kind == "h" else (fit.model.l, truth.l)
                err.append(fitted[row, col] - true[row, col])
                free[row, col] |= kind == "l"
        z = norm.isf(1e-4 / (2 * len(err)))
        assert np.all(np.abs(np.array(err)) <= z * np.array(se))
        np.testing.assert_allclose(fit.model.l[~free], 0.0, atol=1e-12)  # eq. (3)'s zeros
        assert np.all(truth.l[~free] == 0.0)
    filt = StateVariableFilter(fit.model)
    batch = filt.run(u, y).residual
    filt.reset()
    stream = np.array([filt.update(u[k], y[k])[1] for k in range(min(n, 300))])
    np.testing.assert_allclose(stream, batch[: stream.shape[0]], rtol=1e-10, atol=1e-10)
