"""Where the gap lies, for a user to see: steady stretches, amplitude, runs and bands.

Issue 18: on real records sampled at 610 Hz and 4 s the localisation was tuned to the
SSME (empty steady/transient tables, signed level bins, bands to 12.5 Hz) and the
change-point segmentation took minutes.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.gap.bands import band_coherence, bands_for, input_power, welch_nperseg
from ssme_detect.gap.localise import excess_share, localise
from ssme_detect.gap.where import (
    amplitude_nrmse,
    local_amplitude,
    region_nrmse,
    run_nrmse,
    segments,
    steady_mask,
)


def _holds(n_hold: int, levels: list[float]) -> np.ndarray:
    return np.repeat(np.asarray(levels, dtype=np.float64), n_hold)[:, None]


def test_holds_are_steady_and_the_steps_between_them_transient() -> None:
    # four holds of 200 samples; the simulated output settles over 30 samples after each step
    u = _holds(200, [0.0, 1.0, 0.3, 0.8])
    y = np.empty_like(u)
    y[0] = u[0]
    for k in range(1, u.shape[0]):
        y[k] = y[k - 1] + 0.15 * (u[k] - y[k - 1])
    segs = segments(u, y, dt=0.04)
    kinds = [k for *_, k in segs]
    assert kinds == ["steady", "transient", "steady", "transient", "steady", "transient", "steady"]
    for a, b, kind in segs:
        if kind == "transient":  # each starts at a step and lasts while y settles (3 %)
            assert a in (200, 400, 600)
            assert 15 <= b - a <= 60


def test_the_steady_window_is_relative_to_the_run_not_to_seconds() -> None:
    # the same record at 25 Hz and at 0.25 Hz: the same split
    u = _holds(300, [0.0, 1.0, 0.5])
    y = np.empty_like(u)
    y[0] = u[0]
    for k in range(1, u.shape[0]):
        y[k] = y[k - 1] + 0.15 * (u[k] - y[k - 1])
    a = segments(u, y, dt=0.04)
    b = segments(u, y, dt=4.0)
    assert a == b
    assert {k for *_, k in a} == {"steady", "transient"}


def test_steady_mask_is_the_brute_force_answer() -> None:
    # a sample is steady when some window of w samples holding it moves at most tol of the
    # column's range; the running extrema must give what checking every window gives (the
    # speed against 0.3's PELT is benchmarks/gap_speed.py's, not a timed test's)
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.standard_normal((600, 2)) * (rng.random((600, 1)) < 0.05), axis=0)
    w, tol = 21, 0.03
    span = x.max(axis=0) - x.min(axis=0)
    want = np.zeros(600, dtype=bool)
    for a in range(600 - w + 1):
        seg = x[a : a + w]
        if np.all((seg.max(axis=0) - seg.min(axis=0)) <= tol * span):
            want[a : a + w] = True
    got = steady_mask(x, w, tol)
    assert want.any()
    assert not want.all()
    np.testing.assert_array_equal(got, want)


def test_a_moving_input_is_never_steady() -> None:
    t = np.arange(4000) * 0.0016
    u = np.sin(2 * np.pi * 7 * t)[:, None]
    assert not steady_mask(u, 81, 0.03).any()


def test_amplitude_bins_rank_excursions_of_either_sign_together() -> None:
    # an error that grows with |y|: the largest-amplitude bin holds it, whatever the sign
    t = np.arange(6000) * 0.002
    env = np.linspace(0.2, 1.0, t.size)
    y_sim = (env * np.sin(2 * np.pi * 5 * t))[None, :, None]
    real = y_sim + 0.3 * y_sim**3
    amp = amplitude_nrmse(real, y_sim, y_sim[..., 0])
    nr = [b["nrmse"][0] for b in amp["bins"]]
    assert nr == sorted(nr)  # grows from small to large amplitude
    level = region_nrmse(real, y_sim, y_sim[..., 0])
    lv = [b["nrmse"][0] for b in level["bins"]]
    assert lv[0] > lv[1]
    assert lv[3] > lv[2]


def test_local_amplitude_is_the_envelope_and_keeps_gaps() -> None:
    t = np.arange(2000) * 0.001
    v = 2.0 * np.sin(2 * np.pi * 50 * t)
    v[500:510] = np.nan
    amp, centre = local_amplitude(v[None], 200)
    assert centre == pytest.approx(0.0, abs=0.05)
    inner = amp[0, 200:1800]
    ok = np.isfinite(inner)
    assert np.allclose(inner[ok], 2.0 / np.sqrt(2.0), rtol=0.03)  # the sine's RMS
    assert np.isnan(amp[0, 500:510]).all()


def test_bands_follow_the_sampling_rate() -> None:
    for dt in (0.04, 1 / 610.35, 4.0):
        b = bands_for(dt)
        assert b[0][0] == 0.0
        assert b[-1][1] == pytest.approx(0.5 / dt)
        assert all(lo < hi for lo, hi in b)
    assert welch_nperseg(6766) == 1024
    assert welch_nperseg(250) == 64


def test_coherence_is_masked_where_the_input_has_no_power() -> None:
    # the input is a 2 Hz sine at 100 Hz sampling: no power in the top band (12.5-50 Hz)
    rng = np.random.default_rng(3)
    t = np.arange(4096) * 0.01
    u = np.sin(2 * np.pi * 2 * t)[None, :, None]
    e = 0.5 * u + 0.1 * rng.standard_normal(u.shape)
    bands = bands_for(0.01)
    f, db = input_power(u, 0.01, 512)
    assert db.max() == 0.0
    assert db[f > 12.5].max() < -40.0
    masked = band_coherence(e, u, 0.01, bands, nperseg=512, floor_db=40.0)
    plain = band_coherence(e, u, 0.01, bands, nperseg=512)
    assert np.isnan(masked[-1]).all()
    assert np.isfinite(plain[-1]).all()
    assert masked[1, 0, 0] == pytest.approx(plain[1, 0, 0])  # 0.8-3.1 Hz holds the sine


def test_excess_share_is_zero_when_even_and_one_when_all_in_one_group() -> None:
    assert excess_share([0.25] * 4, [0.3] * 4)[2] == pytest.approx(0.0)
    g, share, ex = excess_share([0.25] * 4, [0.0, 0.0, 0.0, 0.5])
    assert (g, share, ex) == (3, pytest.approx(1.0), pytest.approx(1.0))


def test_runs_that_differ_by_their_amplitude_give_way_to_the_amplitude() -> None:
    # six runs of growing amplitude; the error is cubic in the output: the runs differ,
    # but because their amplitudes do, and the sentence names the amplitude
    t = np.arange(3000) * 0.002
    runs = np.stack([a * np.sin(2 * np.pi * 5 * t) for a in np.linspace(0.2, 1.0, 6)])
    y_sim = runs[..., None]
    real = y_sim + 0.3 * y_sim**3
    names = [f"r{i}" for i in range(6)]
    rn = run_nrmse(real, y_sim)
    where = {
        "worst_channel": "y",
        "runs": {n: {"fraction": 1 / 6, "nrmse": rn[i].tolist()} for i, n in enumerate(names)},
        "amplitudes": {"y": amplitude_nrmse(real, y_sim, y_sim[..., 0])},
        "levels": {"y": region_nrmse(real, y_sim, y_sim[..., 0])},
    }
    loc = localise(where, ["y"], names)
    assert loc["dimension"] == "amplitude"
    assert loc["group"] == "large"
    assert "large amplitude of `y`" in loc["text"]
    run_row = next(r for r in loc["ranking"] if r["dimension"] == "run")
    assert run_row["explained_by"] == "amplitude of `y`"


def test_an_error_in_one_run_alone_is_named_by_its_run() -> None:
    rng = np.random.default_rng(1)
    y_sim = rng.standard_normal((4, 1000, 1))
    real = y_sim + 0.01 * rng.standard_normal(y_sim.shape)
    real[2] += 0.5  # an offset in run r2 only
    names = ["r0", "r1", "r2", "r3"]
    rn = run_nrmse(real, y_sim)
    where = {
        "worst_channel": "y",
        "runs": {n: {"fraction": 0.25, "nrmse": rn[i].tolist()} for i, n in enumerate(names)},
        "amplitudes": {"y": amplitude_nrmse(real, y_sim, y_sim[..., 0])},
        "levels": {"y": region_nrmse(real, y_sim, y_sim[..., 0])},
    }
    loc = localise(where, ["y"], names)
    assert (loc["dimension"], loc["group"]) == ("run", "r2")
    run_row = next(r for r in loc["ranking"] if r["dimension"] == "run")
    assert "explained_by" not in run_row
    assert run_row["explained_r2"] < 0.1
