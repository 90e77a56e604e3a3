"""A deadband's width: every distinct staircase is found, and the fit finds a narrow one."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssme_detect.gap.attribution import attribute, candidates
from ssme_detect.gap.effects import EFFECTS, effect
from ssme_detect.gap.screen import fir_responses, screen_pieces

DT = 0.04
DEADBAND = effect("actuator-deadband")


def _walks(seed: int, runs: int = 3, n: int = 120) -> np.ndarray:
    return np.cumsum(np.random.default_rng(seed).standard_normal((runs, n)), axis=1)


def _staircases(x: np.ndarray, w: float) -> np.ndarray:
    return np.stack([DEADBAND.apply(xi, w, DT, 0.0) for xi in x])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_the_pieces_are_every_distinct_staircase(seed: int) -> None:
    x = _walks(seed)
    lo, hi = 0.05, 3.0
    widths, outs = DEADBAND.pieces(x, lo, hi)  # type: ignore[misc]
    assert outs.shape == (widths.size, *x.shape)
    assert np.all(np.diff(widths) > 0)
    assert lo <= widths[0]
    assert widths[-1] <= hi
    rng = np.random.default_rng(seed)
    for m in rng.choice(widths.size, min(widths.size, 12), replace=False):
        # each width gives its own piece
        np.testing.assert_array_equal(_staircases(x, float(widths[m])), outs[m])
    assert all(not np.array_equal(a, b) for a, b in itertools.pairwise(outs))
    flat = outs.reshape(widths.size, -1)
    for w in rng.uniform(lo, hi, 12):  # any width in the bounds gives one of the pieces
        assert (flat == _staircases(x, float(w)).ravel()).all(axis=1).any()


def test_the_pieces_stop_where_no_excursion_reaches_the_width() -> None:
    x = np.array([[0.0, 1.0, 1.0, 3.0]])
    widths, outs = DEADBAND.pieces(x, 0.5, 10.0)  # type: ignore[misc]
    # widths in [0.5, 1): both moves pass; [1, 3): only the jump of 3; [3, 10): none
    np.testing.assert_allclose(widths, [0.75, 2.0, 6.5])
    np.testing.assert_array_equal(outs[:, 0], [[0, 1, 1, 3], [0, 0, 0, 3], [0, 0, 0, 0]])


def test_too_many_pieces_fall_back_to_the_grid(monkeypatch: pytest.MonkeyPatch) -> None:
    import ssme_detect.gap.effects as E

    x = _walks(4)
    assert DEADBAND.pieces(x, 0.05, 3.0) is not None  # type: ignore[misc]
    assert E._deadband_pieces(x, 0.05, 3.0, budget=10 * x.size) is None
    # the fit of a long record then takes the grid and its refinement, and still fits
    monkeypatch.setattr(E, "PIECES_BUDGET", 10)
    u = np.stack([4.0 * x, np.zeros_like(x)], axis=-1)
    hidden = u.copy()
    hidden[..., 0] = _staircases(4.0 * x, 1.5)
    real = _fir_simulator(hidden)
    y_sim = _fir_simulator(u)
    cands = [c for c in candidates(("a", "b"), ("y1", "y2"), resimulate=True)[0]
             if c.effect.name == "actuator-deadband" and c.channel == "a"]  # fmt: skip
    att = attribute((real[:2], u[:2], y_sim[:2]), (real[2:], u[2:], y_sim[2:]), cands, DT,
                    simulate=_fir_simulator, n_grid=11, pairs=False)  # fmt: skip
    assert att.ranking[0].shrink_ratio > 1.0


def test_a_linear_system_s_impulse_responses_are_recovered() -> None:
    rng = np.random.default_rng(0)
    h = rng.standard_normal((2, 6, 3))  # runs x taps x outputs
    d = rng.standard_normal((4, 2, 80))
    y = np.stack([np.stack([np.stack([np.convolve(d[g, r], h[r, :, j])[:80]
                                      for j in range(3)], axis=-1)
                            for r in range(2)]) for g in range(4)])  # fmt: skip
    np.testing.assert_allclose(fir_responses(d, y, 6), h, atol=1e-9)


def _fir_simulator(u: np.ndarray) -> np.ndarray:
    """A linear engine stand-in: two outputs, each a first-order response to one input."""
    a = np.exp(-DT / np.array([0.1, 0.3]))
    y = np.zeros((*u.shape[:2], 2))
    for k in range(1, u.shape[1]):
        y[:, k] = a * y[:, k - 1] + (1 - a) * np.array([2.0, -1.0]) * u[:, k - 1, :1]
    return y + u[..., 1:2]


def test_the_screen_ranks_the_true_piece_first() -> None:
    x = 4.0 * _walks(3, runs=4, n=150)
    widths, outs = DEADBAND.pieces(x, 0.1, 6.0)  # type: ignore[misc]
    truth = int(np.argmin(np.abs(widths - 2.3)))
    u = np.stack([x, np.zeros_like(x)], axis=-1)
    base = _fir_simulator(u)

    def sim(stairs: np.ndarray) -> np.ndarray:
        return _fir_simulator(np.stack([stairs, np.zeros_like(stairs)], axis=-1))

    real = sim(outs[truth])
    grid = np.geomspace(0.1, 6.0, 9)
    steps = np.stack([_staircases(x, float(w)) for w in grid])
    changes = np.stack([sim(s) for s in steps]) - base
    best = screen_pieces(widths, outs - x, real - base, np.ones(2), steps - x, changes, DT, 3)
    assert best[0] == widths[truth]


def test_a_narrow_deadband_is_fitted_where_a_grid_steps_over_it() -> None:
    x = 3.0 + np.cumsum(0.4 * np.random.default_rng(11).standard_normal((6, 200)), axis=1)
    u = np.stack([x, np.zeros_like(x)], axis=-1)
    # a narrow piece of the calibration runs (its neighbours lie within 0.2 % of it):
    # the grid's 11 points and the refinement between two of them land on others
    widths, _ = DEADBAND.pieces(x[:4], 0.5, 3.0)  # type: ignore[misc]
    width = float(widths[np.argmin(np.abs(widths - 1.035))])
    hidden = u.copy()
    hidden[..., 0] = _staircases(x, width)
    sigma = 0.01
    real = _fir_simulator(hidden) + sigma * np.random.default_rng(1).standard_normal((6, 200, 2))
    y_sim = _fir_simulator(u)
    cal = (real[:4], u[:4], y_sim[:4])
    held = (real[4:], u[4:], y_sim[4:])
    cands = [c for c in candidates(("a", "b"), ("y1", "y2"), resimulate=True)[0]
             if c.effect.name == "actuator-deadband" and c.channel == "a"]  # fmt: skip
    noise = {0: sigma**2, 1: sigma**2}

    def fit(cs):  # type: ignore[no-untyped-def]
        att = attribute(cal, held, cs, DT, noise_var=noise, simulate=_fir_simulator,
                        n_grid=11, pairs=False)  # fmt: skip
        return att.ranking[0]

    got = fit(cands)
    w = got.params["width"]
    np.testing.assert_array_equal(_staircases(x, w), _staircases(x, width))
    assert got.significant
    assert got.adequate
    assert abs(got.leftover_z) <= 3.0
    # the same fit on the grid and its refinement alone misses the piece
    plain = dataclasses.replace(EFFECTS["actuator-deadband"], pieces=None)
    grid_only = fit([dataclasses.replace(c, effect=plain) for c in cands])
    assert grid_only.leftover_z > 3.0
