"""Residual generators: deadbeat property, free run, streaming == batch, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident.alpha import AlphaStructure, random_alpha_model
from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter


@pytest.fixture(scope="module")
def system():  # type: ignore[no-untyped-def]
    st = AlphaStructure((2, 1, 1), 2)
    model = random_alpha_model(st, np.random.default_rng(3), spectral_radius=0.8)
    rng = np.random.default_rng(4)
    u = rng.normal(size=(300, 2))
    # true system from a non-zero initial state, so the filter has something to forget
    y = model.simulate(u, x0=rng.normal(size=st.n))
    return model, u, y


def test_filter_residual_is_zero_after_mu_samples(system) -> None:  # type: ignore[no-untyped-def]
    model, u, y = system
    res = StateVariableFilter(model).run(u, y).residual
    mu = model.structure.mu
    scale = np.max(np.abs(y))
    # deadbeat: eq. (7) is exact from n = mu on, whatever the initial state
    assert np.max(np.abs(res[mu:])) < 1e-10 * scale
    assert np.max(np.abs(res[:mu])) > 1e-3 * scale  # and not before: it had to forget x(0)


def test_model_residual_is_the_free_run_error(system) -> None:  # type: ignore[no-untyped-def]
    model, u, y = system
    pred = StateSpaceModel(model).run(u, y).prediction
    # driven by the input alone from x = 0: exactly the simulation from x0 = 0
    np.testing.assert_allclose(pred, model.simulate(u), rtol=0, atol=1e-10 * np.abs(y).max())


def test_operating_point_offsets(system) -> None:  # type: ignore[no-untyped-def]
    model, u, y = system
    y0 = np.array([10.0, -3.0, 2.0])
    u0 = np.array([45.0, 50.0])
    shifted = type(model)(model.structure, model.k, model.h, model.b, dt=model.dt, y0=y0, u0=u0)
    a = StateVariableFilter(model).run(u, y).residual
    b = StateVariableFilter(shifted).run(u + u0, y + y0).residual
    np.testing.assert_allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("cls", [StateVariableFilter, StateSpaceModel])
def test_streaming_in_chunks_equals_batch(system, cls) -> None:  # type: ignore[no-untyped-def]
    model, u, y = system
    batch = cls(model).run(u, y)
    gen = cls(model)
    preds, resids = [], []
    for k in range(u.shape[0]):
        p, r = gen.update(u[k], y[k])
        preds.append(p)
        resids.append(r)
    np.testing.assert_array_equal(np.array(preds), batch.prediction)
    np.testing.assert_array_equal(np.array(resids), batch.residual)
    gen.reset()
    p0, _ = gen.update(u[0], y[0])
    np.testing.assert_array_equal(p0, batch.prediction[0])


def test_batch_of_runs_equals_runs_one_by_one(system) -> None:  # type: ignore[no-untyped-def]
    model, u, y = system
    uu = np.stack([u, u[::-1]])
    yy = np.stack([y, y[::-1]])
    both = StateVariableFilter(model).run(uu, yy).residual
    np.testing.assert_array_equal(
        both[1], StateVariableFilter(model).run(u[::-1], y[::-1]).residual
    )


def test_bad_input(system) -> None:  # type: ignore[no-untyped-def]
    model, u, y = system
    f = StateVariableFilter(model)
    with pytest.raises(DataError, match="u must have shape"):
        f.run(u[:, :1], y)
    with pytest.raises(DataError, match="y must have shape"):
        f.run(u, y[:-1])
    bad = y.copy()
    bad[5, 0] = np.nan
    with pytest.raises(DataError, match="finite"):
        f.run(u, bad)
    with pytest.raises(ConfigError, match="scheduled matrices"):
        StateVariableFilter(object())  # type: ignore[arg-type]


def test_reset_forgets_the_matrices_of_a_replaced_model() -> None:
    from ssme_detect.ident.alpha import AlphaStructure, random_alpha_model
    from ssme_detect.residuals.generators import StateSpaceModel

    m1 = random_alpha_model(AlphaStructure((1, 1), 1), 1, spectral_radius=0.5)
    m2 = random_alpha_model(AlphaStructure((1, 1), 1), 2, spectral_radius=0.5)
    gen = StateSpaceModel(m1)
    u, y = np.ones(1), np.zeros(2)
    gen.update(u, y)
    gen.model = m2
    gen.reset()
    first = [gen.update(u, y)[0] for _ in range(3)]
    fresh = StateSpaceModel(m2)
    np.testing.assert_allclose(first, [fresh.update(u, y)[0] for _ in range(3)])


def test_the_schedule_keyword_and_its_old_name(linked_model) -> None:  # type: ignore[no-untyped-def]
    """``schedule`` is the keyword; ``r`` (0.2) still works with a DeprecationWarning."""
    from ssme_detect.residuals import StateVariableFilter

    n = 50
    sched = np.tile(linked_model.center, (n, 1))
    pt = linked_model.scheduled(sched[0])
    u = np.tile(pt.u0, (n, 1))
    y = np.tile(pt.y0, (n, 1))
    gen = StateVariableFilter(linked_model)
    new = gen.run(u, y, schedule=sched).residual
    with pytest.warns(DeprecationWarning, match="keyword r of run"):
        old = gen.run(u, y, r=sched).residual
    np.testing.assert_array_equal(new, old)
    np.testing.assert_allclose(new, 0.0, atol=1e-9)  # at the trim point the residual is zero
    with pytest.raises(ConfigError, match="give schedule or its old name r, not both"):
        gen.run(u, y, sched, r=sched)
    with pytest.raises(DataError, match="schedule \\(the scheduling variables"):
        gen.run(u, y)


@pytest.mark.parametrize("cls", [StateVariableFilter, StateSpaceModel])
def test_step_on_rows_the_caller_keeps_equals_batch(system, cls) -> None:  # type: ignore[no-untyped-def]
    model, u, y = system
    uu = np.stack([u, u[::-1], 0.5 * u])
    yy = np.stack([y, y[::-1], 0.5 * y])
    batch = cls(model).run(uu, yy).residual
    gen = cls(model)
    x, y_hat = gen.initial_state(3)
    out = np.full_like(batch, np.nan)
    for k in range(u.shape[0]):  # stream 2 joins late: step any subset of the rows
        rows = np.array([0, 1, 2]) if k >= 40 else np.array([0, 1])
        if k == 40:
            x[2], y_hat[2] = (a[0] for a in gen.initial_state(1))
        xs, ys = x[rows], y_hat[rows]
        _, res = gen.step(xs, ys, uu[rows, k - (rows == 2) * 40], yy[rows, k - (rows == 2) * 40])
        x[rows], y_hat[rows] = xs, ys
        out[rows, k - (rows == 2) * 40] = res
    np.testing.assert_array_equal(out[:2], batch[:2])
    np.testing.assert_array_equal(out[2, : u.shape[0] - 40], batch[2, : u.shape[0] - 40])
    with pytest.raises(DataError, match="x and y_hat must be"):
        gen.step(x[:1], y_hat, uu[:, 0], yy[:, 0])
