"""Index selection at scale (ssme_detect.ident.selection) and the fit's stability check."""

from __future__ import annotations

import math
import warnings
from collections import Counter

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident import (
    AlphaModel,
    AlphaStructure,
    UnstableModelWarning,
    fit_alpha,
    random_alpha_model,
    select_indices,
    spectral_radius,
)
from ssme_detect.residuals import StateSpaceModel, StateVariableFilter


def innovations_records(
    model: AlphaModel, u: np.ndarray, sigma: float, rng: np.random.Generator
) -> np.ndarray:
    """``y`` of the innovations form (the deadbeat gain as Kalman gain): least squares is
    consistent for it, so BIC's choice is the true structure (tests/ident/test_fit.py)."""
    h_inv = model.c[:, model.n - model.p :]
    e = (sigma * rng.standard_normal((u.shape[0], model.p))) @ h_inv.T
    x = np.zeros(model.n)
    y = np.empty((u.shape[0], model.p))
    for t in range(u.shape[0]):
        y[t] = model.c @ x + e[t]
        x = model.a0 @ x + model.l @ y[t] + model.b @ u[t]
    return y


def test_greedy_search_finds_the_indices_of_a_22_output_plant() -> None:
    """3**22 tuples cannot be enumerated; the forward search scores a few dozen."""
    rng = np.random.default_rng(3)
    idx = (1,) * 19 + (2, 2, 2)
    truth = random_alpha_model(AlphaStructure(idx, 4), rng)
    u = rng.choice([-1.0, 1.0], size=(1500, 4))
    y = innovations_records(truth, u, 0.05, rng)
    sel = select_indices(u, y, max_index=3)
    assert sel.search == "greedy"
    assert sel.best == idx
    # The forward search scores all ones, then at every step each raise of one index still
    # below max_index that is admissible, moves to the best and stops when none is better. A
    # raise at step s has index sum 22 + s, so no tuple is scored twice. Three steps reach
    # idx (one per true 2) and a fourth finds nothing better; no index is at max_index = 3
    # before that fourth step, and 1500 samples admit every tuple with indices <= 3 here, so
    # each step scores all 22 raises: exactly 1 + 4 * 22 tuples, 22 of index sum 23, 24, 25
    # and 26 each, the last 22 the raises of idx.
    assert not sel.rejected
    assert len(sel.scores) == 1 + 4 * 22
    assert Counter(sum(c) for c in sel.scores) == {22: 1, 23: 22, 24: 22, 25: 22, 26: 22}
    last = {(*idx[:i], idx[i] + 1, *idx[i + 1 :]) for i in range(22)}
    assert {c for c in sel.scores if sum(c) == 26} == last
    assert sel.scores[idx] == min(sel.scores.values())


def test_an_exhaustive_search_of_too_many_tuples_is_refused() -> None:
    rng = np.random.default_rng(0)
    u = rng.standard_normal((3000, 1))
    y = rng.standard_normal((3000, 12))
    with pytest.raises(ConfigError, match=r"3\*\*12 = 531441 index tuples"):
        select_indices(u, y, search="exhaustive")
    with pytest.raises(ConfigError, match="search must be one of auto, exhaustive, greedy"):
        select_indices(u, y, search="beam")


def test_the_parameter_rule_counts_rows_per_regressor_not_all_parameters() -> None:
    """22 outputs, 11 inputs, 1200 samples: all-ones has 726 parameters (the old rule of
    n_params < N/10 rejected it) but its widest regression has 33 columns, 36 rows each."""
    s = AlphaStructure((1,) * 22, 11)
    assert s.n_params > 1200 / 10
    rng = np.random.default_rng(1)
    truth = random_alpha_model(s, rng)
    u = rng.choice([-1.0, 1.0], size=(1200, 11))
    y = innovations_records(truth, u, 0.05, rng)
    sel = select_indices(u, y, max_index=1)
    assert sel.best == (1,) * 22
    with pytest.raises(DataError, match="even indices all 1 need 331 for 10 rows per regressor"):
        select_indices(u[:300], y[:300], max_index=1)
    assert select_indices(u[:300], y[:300], max_index=1, min_rows=5).best == (1,) * 22


def unstable_data(n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """y(n+1) = 1.05 y(n) + u(n): an unstable first-order plant, noise-free."""
    rng = np.random.default_rng(5)
    u = rng.standard_normal((n, 1))
    y = np.zeros((n, 1))
    for t in range(n - 1):
        y[t + 1] = 1.05 * y[t] + u[t]
    return u, y


def test_an_unstable_fit_is_reported_with_its_spectral_radius() -> None:
    u, y = unstable_data()
    with pytest.warns(UnstableModelWarning, match=r"spectral radius 1\.05 of A = A0 \+ KHC"):
        fit = fit_alpha(u, y, [1])
    assert math.isclose(fit.spectral_radius, 1.05, rel_tol=1e-9)
    assert math.isclose(spectral_radius(fit.model), fit.spectral_radius)
    with pytest.raises(DataError, match=r"unstable for indices \(1,\): spectral radius 1\.05"):
        fit_alpha(u, y, [1], stability="raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert fit_alpha(u, y, [1], stability="ignore").spectral_radius > 1.0
    with pytest.raises(
        ConfigError, match="stability must be one of warn, raise, constrain, ignore"
    ):
        fit_alpha(u, y, [1], stability="project")
    with pytest.raises(ConfigError, match=r"max_radius must be a number in \(0, 1\]"):
        fit_alpha(u, y, [1], max_radius=1.5)


@pytest.mark.parametrize("max_radius", [1.0, 0.9])
def test_constrain_finds_the_smallest_ridge_that_makes_the_model_stable(max_radius: float) -> None:
    u, y = unstable_data()
    fit = fit_alpha(u, y, [1], stability="constrain", max_radius=max_radius)
    assert fit.spectral_radius < max_radius
    assert fit.ridge > 0.0
    # minimal to the bisection's 1 %: a ridge 2 % smaller leaves the model unstable
    looser = fit_alpha(u, y, [1], ridge=fit.ridge / 1.02, stability="ignore")
    assert looser.spectral_radius >= max_radius


def test_a_diverging_state_space_model_is_an_error_not_dropouts() -> None:
    u, y = unstable_data(2000)
    model = fit_alpha(u[:400], y[:400], [1], stability="ignore").model
    u_long = np.ones((20_000, 1))
    y_long = np.zeros((20_000, 1))
    with pytest.raises(
        DataError, match=r"StateSpaceModel: the prediction is not finite from sample \d+"
    ):
        StateSpaceModel(model).run(u_long, y_long)
    gen = StateSpaceModel(model)

    def stream() -> None:
        for k in range(20_000):
            gen.update(u_long[k], y_long[k])

    with pytest.raises(DataError, match="the model diverges"):
        stream()
    # the deadbeat filter forgets its state after mu samples: it stays finite
    res = StateVariableFilter(model).run(u_long, y_long)
    assert np.all(np.isfinite(res.residual))
