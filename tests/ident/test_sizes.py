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

from ssme_detect.ident import AlphaStructure, fit_alpha, random_alpha_model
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
        np.testing.assert_allclose(fit.model.l, truth.l, atol=0.15)
    filt = StateVariableFilter(fit.model)
    batch = filt.run(u, y).residual
    filt.reset()
    stream = np.array([filt.update(u[k], y[k])[1] for k in range(min(n, 300))])
    np.testing.assert_allclose(stream, batch[: stream.shape[0]], rtol=1e-10, atol=1e-10)
