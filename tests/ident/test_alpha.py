"""The alpha-canonical form: layout, free entries, counts, conversions and validation."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident import AlphaModel, AlphaStructure, random_alpha_model, similarity_transform

PROPS = settings(derandomize=True, max_examples=40, deadline=None)


@st.composite
def structures(draw: st.DrawFn, max_n: int = 10) -> AlphaStructure:
    p = draw(st.integers(1, 4))
    idx = tuple(draw(st.integers(1, 4)) for _ in range(p))
    if sum(idx) > max_n:  # shrink the largest index until n fits (keeps the draw cheap)
        idx = tuple(min(v, max(1, max_n // p)) for v in idx)
    return AlphaStructure(idx, draw(st.integers(1, 3)))


def hand_count(idx: tuple[int, ...], m: int) -> int:
    """The count formula written out independently of the masks."""
    p = len(idx)
    k_free = sum(min(a, b) for a in idx for b in idx)
    h_free = sum(1 for i in range(p) for j in range(i) if idx[j] > idx[i])
    return k_free + h_free + sum(idx) * m


# -- structure ---------------------------------------------------------------------------
@PROPS
@given(structures())
def test_a0_is_a_nilpotent_shift_of_order_exactly_mu(s: AlphaStructure) -> None:
    a0 = s.a0
    assert set(np.unique(a0)) <= {0.0, 1.0}
    assert np.all(np.triu(a0) == 0)  # strictly lower triangular
    assert a0.sum() == s.n - s.p  # one shift per chain link
    assert np.all(np.linalg.matrix_power(a0, s.mu) == 0)
    if s.mu > 1:
        assert np.any(np.linalg.matrix_power(a0, s.mu - 1) != 0)


@PROPS
@given(structures())
def test_chain_layout_puts_chain_ends_last_and_a0_shifts_along_chains(s: AlphaStructure) -> None:
    np.testing.assert_array_equal(s.chain_end_index, np.arange(s.n - s.p, s.n))
    seen = set()
    for i, mu_i in enumerate(s.indices):
        for pos in range(mu_i):
            idx = s.chain_index(i, pos)
            seen.add(idx)
            if pos + 1 < mu_i:
                assert s.a0[s.chain_index(i, pos + 1), idx] == 1.0
            else:
                assert np.all(s.a0[:, idx] == 0)  # a chain end shifts nowhere
    assert seen == set(range(s.n))


@PROPS
@given(structures(), st.integers(0, 2**32 - 1))
def test_c_is_zero_then_h_inverse_and_a_minus_lc_is_a0(s: AlphaStructure, seed: int) -> None:
    model = random_alpha_model(s, seed)
    c = model.c
    assert np.all(c[:, : s.n - s.p] == 0)
    np.testing.assert_allclose(c[:, s.n - s.p :] @ model.h, np.eye(s.p), atol=1e-12)
    np.testing.assert_allclose(model.a - model.l @ model.c, s.a0, atol=1e-12)
    # L = K H keeps K's forced zeros exactly (H[q, j] != 0, q > j, needs mu_q < mu_j)
    assert np.all(model.l[~s.k_mask] == 0)
    assert s.n_params == hand_count(s.indices, s.m)
    assert model.params().shape == (s.n_params,)
    assert s.is_generic == (s.n_params == s.n * (s.p + s.m))


@pytest.mark.parametrize(
    ("idx", "m", "count", "generic"),
    [
        ((1, 1, 1, 1), 2, 24, True),  # the paper's SSME point models: n(p+m) = 4*6
        ((2, 1), 1, 9, True),
        ((3, 1), 1, 11, False),  # n(p+m) = 12
        ((1, 2), 1, 8, False),  # n(p+m) = 9
        ((2, 2, 1), 1, 20, True),
        ((3, 2, 1), 1, 23, False),  # neighbours differ by one, but max - min = 2
    ],
)
def test_parameter_counts_against_hand_counted_examples(
    idx: tuple[int, ...], m: int, count: int, generic: bool
) -> None:
    s = AlphaStructure(idx, m)
    assert s.n_params == count
    assert s.is_generic is generic
    assert (count == s.n * (s.p + m)) is generic


def test_masks_of_two_small_structures_by_hand() -> None:
    # (2, 1): states (0,0) | (0,1), (1,0)
    s = AlphaStructure((2, 1), 1)
    np.testing.assert_array_equal(s.a0, [[0, 0, 0], [1, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(s.k_mask, [[1, 1], [1, 0], [1, 1]])
    np.testing.assert_array_equal(s.h_mask, [[0, 0], [1, 0]])
    # (1, 2): states (1,0) | (0,0), (1,1); no free H (mu_2 > mu_1)
    s = AlphaStructure((1, 2), 1)
    np.testing.assert_array_equal(s.a0, [[0, 0, 0], [0, 0, 0], [1, 0, 0]])
    np.testing.assert_array_equal(s.k_mask, [[1, 1], [1, 1], [0, 1]])
    np.testing.assert_array_equal(s.h_mask, [[0, 0], [0, 0]])
    assert [s.chain_index(1, 0), s.chain_index(0, 0), s.chain_index(1, 1)] == [0, 1, 2]


def test_k_zero_pattern_is_eq3_row_condition() -> None:
    """(HC)_{r_i} A0^k K_{c_j} = 0 for mu_i > mu_j, k < mu_i - mu_j, in a random model."""
    s = AlphaStructure((3, 1, 2), 2)
    model = random_alpha_model(s, 3)
    hc = model.h @ model.c
    for i, mu_i in enumerate(s.indices):
        for j, mu_j in enumerate(s.indices):
            for k in range(max(0, mu_i - mu_j)):
                val = hc[i] @ np.linalg.matrix_power(s.a0, k) @ model.k[:, j]
                assert val == 0.0
        assert np.all(hc[i] @ np.linalg.matrix_power(s.a0, mu_i) == 0)


# -- model --------------------------------------------------------------------------------
@PROPS
@given(structures(), st.integers(0, 2**32 - 1))
def test_params_round_trip_and_unpack_broadcasts(s: AlphaStructure, seed: int) -> None:
    model = random_alpha_model(s, seed)
    theta = model.params()
    back = AlphaModel.from_params(s, theta)
    for name in ("k", "h", "b"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    h, k, b = s.unpack(np.stack([theta, 2 * theta]))
    np.testing.assert_array_equal(k[1], 2 * model.k)
    np.testing.assert_array_equal(b[0], model.b)
    np.testing.assert_allclose(s.c_matrix(h)[0], model.c)


@PROPS
@given(structures(), st.integers(0, 2**32 - 1))
def test_deadbeat_filter_reproduces_the_output_after_mu_samples(
    s: AlphaStructure, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    model = random_alpha_model(s, rng)
    u = rng.standard_normal((60, s.m))
    x0 = rng.standard_normal(s.n)
    y = model.simulate(u, x0)
    xf = model.deadbeat_states(u, y)
    res = y - xf @ model.c.T
    scale = np.max(np.abs(y))
    assert np.max(np.abs(res[s.mu :])) <= 1e-9 * scale
    # the filter states are the true states from mu on
    x = np.empty((60, s.n))
    xk = x0.copy()
    for t in range(60):
        x[t] = xk
        xk = model.a @ xk + model.b @ u[t]
    np.testing.assert_allclose(xf[s.mu :], x[s.mu :], atol=1e-9 * np.max(np.abs(x)))


def test_random_model_respects_the_spectral_radius_and_seed() -> None:
    s = AlphaStructure((2, 2, 1), 2)
    a = random_alpha_model(s, 11, spectral_radius=0.7)
    b = random_alpha_model(s, np.random.default_rng(11), spectral_radius=0.7)
    rho = np.max(np.abs(np.linalg.eigvals(a.a)))
    assert rho <= 0.7
    assert rho > 0.6  # bisection lands near the bound, not far below it
    np.testing.assert_array_equal(a.k, b.k)


def test_similarity_transform_keeps_the_markov_parameters() -> None:
    s = AlphaStructure((2, 1, 1), 2)
    rng = np.random.default_rng(4)
    model = random_alpha_model(s, rng)
    t = rng.standard_normal((s.n, s.n)) + 3 * np.eye(s.n)
    a, b, c = similarity_transform(model, t)
    ref = model.markov(8)
    got = np.stack([c @ np.linalg.matrix_power(a, k) @ b for k in range(8)])
    np.testing.assert_allclose(got, ref, atol=1e-12 * np.max(np.abs(ref)))
    with pytest.raises(ConfigError, match="invertible"):
        similarity_transform(model, np.zeros((s.n, s.n)))


def test_scipy_and_control_systems_give_the_same_response() -> None:
    s = AlphaStructure((2, 1), 2)
    rng = np.random.default_rng(8)
    model = random_alpha_model(s, rng, dt=0.04)
    u = rng.standard_normal((50, 2))
    y = model.simulate(u)
    sys_sp = model.to_scipy()
    assert sys_sp.dt == 0.04
    _, y_sp, _ = scipy.signal.dlsim(sys_sp, u)
    np.testing.assert_allclose(y_sp, y, atol=1e-12)
    sys_ct = model.to_control()
    assert sys_ct.dt == 0.04
    y_ct = control.forced_response(sys_ct, U=u.T).outputs
    np.testing.assert_allclose(np.asarray(y_ct).T, y, atol=1e-12)
    mk = np.stack([sys_sp.C @ np.linalg.matrix_power(sys_sp.A, k) @ sys_sp.B for k in range(6)])
    np.testing.assert_allclose(mk, model.markov(6), atol=1e-13)
    # impulse at u(0) shows up one sample later: y(k+1) = C A^k B
    imp = np.zeros((7, 2))
    imp[0, 1] = 1.0
    np.testing.assert_allclose(model.simulate(imp)[1:], model.markov(6)[:, :, 1], atol=1e-14)


def test_dict_round_trip_through_json() -> None:
    s = AlphaStructure((1, 2), 1)
    model = random_alpha_model(s, 2, dt=0.04)
    model = AlphaModel(s, model.k, model.h, model.b, dt=0.04, y0=[3000.0, 6.0], u0=[60.0])
    back = AlphaModel.from_dict(json.loads(json.dumps(model.to_dict(), allow_nan=False)))
    assert back.structure == s
    assert back.dt == 0.04
    for name in ("k", "h", "b", "y0", "u0"):
        np.testing.assert_array_equal(getattr(back, name), getattr(model, name))
    with pytest.raises(DataError, match="schema"):
        AlphaModel.from_dict({**model.to_dict(), "schema": "other/1"})
    with pytest.raises(DataError, match="missing keys"):
        AlphaModel.from_dict({"schema": model.to_dict()["schema"]})


def test_a_point_model_serves_the_residual_generators() -> None:
    from ssme_detect.residuals.generators import ScheduledModel

    model = random_alpha_model(AlphaStructure((1, 1), 1), 0)
    assert isinstance(model, ScheduledModel)
    assert not model.needs_schedule
    mats = model.scheduled(None)
    np.testing.assert_array_equal(mats.gain, model.l)
    np.testing.assert_array_equal(mats.c, model.c)


# -- validation ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("indices", "n_inputs", "match"),
    [
        ((1, 0), 1, r"indices\[1\] must be an integer >= 1; got 0"),
        ((), 1, "at least one"),
        ((2.0,), 1, r"indices\[0\] must be an integer"),
        ("21", 1, "sequence of integers"),
        ((1, 1), -1, "n_inputs must be an integer >= 0"),
        ((1,), True, "n_inputs must be an integer"),
    ],
)
def test_structure_rejects_bad_arguments(indices: object, n_inputs: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        AlphaStructure(indices, n_inputs)  # type: ignore[arg-type]


def test_model_rejects_entries_the_form_forces_to_zero() -> None:
    s = AlphaStructure((2, 1), 1)
    good = random_alpha_model(s, 0)
    k = good.k.copy()
    k[~s.k_mask] = 0.5
    with pytest.raises(ConfigError, match=r"k must be zero at the entries eq\. \(3\) forces"):
        AlphaModel(s, k, good.h, good.b)
    h = good.h.copy()
    h[0, 1] = 0.3
    with pytest.raises(ConfigError, match="h must be zero outside its free entries"):
        AlphaModel(s, good.k, h, good.b)
    with pytest.raises(ConfigError, match="unit diagonal"):
        AlphaModel(s, good.k, 2 * np.eye(2), good.b)
    with pytest.raises(ConfigError, match=r"b must have shape \(3, 1\); got shape \(3, 2\)"):
        AlphaModel(s, good.k, good.h, np.zeros((3, 2)))
    bad = good.b.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ConfigError, match="b must be finite"):
        AlphaModel(s, good.k, good.h, bad)
    with pytest.raises(ConfigError, match="dt must be > 0"):
        AlphaModel(s, good.k, good.h, good.b, dt=0.0)
    # rounding-level entries are accepted and cleaned to exact zeros
    k = good.k.copy()
    k[~s.k_mask] = 1e-15
    assert np.all(AlphaModel(s, k, good.h, good.b).k[~s.k_mask] == 0)


def test_model_arrays_are_read_only_and_data_errors_name_the_argument() -> None:
    model = random_alpha_model(AlphaStructure((1, 1), 2), 0)
    with pytest.raises(ValueError, match="read-only"):
        model.k[0, 0] = 1.0
    with pytest.raises(DataError, match=r"u must have shape \(n_samples, 2\)"):
        model.simulate(np.zeros((10, 3)))
    with pytest.raises(DataError, match="u must be finite"):
        model.simulate(np.full((10, 2), np.nan))
    with pytest.raises(DataError, match=r"y must have shape \(10, 2\)"):
        model.deadbeat_states(np.zeros((10, 2)), np.zeros((9, 2)))
    with pytest.raises(DataError, match="x0 must be a finite array"):
        model.simulate(np.zeros((10, 2)), x0=np.zeros(5))
    with pytest.raises(ConfigError, match="vec must be 1-D with 8 parameters"):
        AlphaModel.from_params(model.structure, np.zeros(11))
    with pytest.raises(ConfigError, match="theta must end with 8 parameters"):
        model.structure.unpack(np.zeros((3, 7)))


def test_a_time_series_model_has_no_inputs_and_its_filter_predicts_one_step() -> None:
    """n_inputs = 0: innovations-form data of a random model; the fit recovers the model
    (Markov parameters of the noise path K, H) and the filter residual is the innovation."""
    from ssme_detect.ident import fit_alpha
    from ssme_detect.residuals import StateVariableFilter

    rng = np.random.default_rng(8)
    truth = random_alpha_model(AlphaStructure((2, 1), 0), rng)
    n = 4000
    h_inv = truth.c[:, truth.n - truth.p :]
    e = (0.1 * rng.standard_normal((n, 2))) @ h_inv.T  # each regression's error is white
    x = np.zeros(truth.n)
    y = np.empty((n, 2))
    for t in range(n):
        y[t] = truth.c @ x + e[t]
        x = truth.a0 @ x + truth.l @ y[t]
    u = np.zeros((n, 0))
    fit = fit_alpha(u, y, (2, 1))
    assert fit.model.b.shape == (3, 0)
    # least squares on 4,000 samples: K within a few standard errors (~0.1/sqrt(4000) scale)
    np.testing.assert_allclose(fit.model.k, truth.k, atol=0.05)
    res = StateVariableFilter(fit.model).run(u, y).residual[2:]
    np.testing.assert_allclose(res.std(axis=0), e[2:].std(axis=0), rtol=0.05)  # the innovations
