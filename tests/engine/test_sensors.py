"""Tests of the sensor layer (ssme_detect.engine.sensors).

Statistical tolerances
----------------------
The noise is white Gaussian with standard deviation sigma. For n independent samples the
sample mean has standard error sigma/sqrt(n) and the sample standard deviation
sigma/sqrt(2(n-1)) ~ sigma/sqrt(2n) (the large-n variance of s is sigma^2/(2(n-1))).
Each check allows 4 standard errors: a two-sided false-alarm probability of 6.3e-5 per
check. The tests are seeded, so they are also deterministic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine import DEFAULT_NOISE, SensorModel, simulate
from ssme_detect.engine.faults import parse_fault

CHANNELS = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
# a rated-power-like operating point, the value only sets the level the noise rides on
LEVEL = np.array([3000.0, 6.0, 34000.0, 22000.0])
N = 20_000
DT = 0.04


def _constant(n: int = N) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * DT
    return t, np.tile(LEVEL, (n, 1))


def test_default_sigmas() -> None:
    # Source: the issue text and ssme-public-figures (1-sigma Pc 6 psia, MR 0.018,
    # HPFT 35 rpm, HPOT 22 rpm).
    expected = {"pc_psia": 6.0, "mr": 0.018, "s_hpft_rpm": 35.0, "s_hpot_rpm": 22.0}
    assert dict(DEFAULT_NOISE) == expected
    assert dict(SensorModel().noise) == expected
    assert dict(SensorModel.default().noise) == expected
    assert SensorModel.none().channels() == set()


@pytest.mark.parametrize(
    ("kwargs", "names"),
    [
        ({"noise": {"pc_psia": -1.0}}, ["noise['pc_psia']", "-1"]),
        ({"noise": {"pc_psia": math.nan}}, ["noise['pc_psia']"]),
        ({"noise": {"mr": "abc"}}, ["noise['mr']"]),
        ({"lag_s": {"pc_psia": 0.0}}, ["lag_s['pc_psia']", "> 0"]),
        ({"lag_s": {"pc_psia": -0.1}}, ["lag_s['pc_psia']"]),
        ({"bias": {"mr": math.inf}}, ["bias['mr']"]),
        ({"noise": {3: 1.0}}, ["noise", "3"]),
    ],
)
def test_validation_errors(kwargs: dict[str, dict[object, object]], names: list[str]) -> None:
    with pytest.raises(ConfigError) as info:
        SensorModel(**kwargs)  # type: ignore[arg-type]
    for n in names:
        assert n in str(info.value)


def test_zero_sigma_is_allowed_and_noise_free() -> None:
    t, x = _constant(10)
    out = SensorModel(noise={"pc_psia": 0.0}).apply(t, x, CHANNELS, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(out, x)


def test_unknown_channel_in_apply() -> None:
    t, x = _constant(10)
    with pytest.raises(ConfigError, match="p_fpb_psia"):
        SensorModel(noise={"p_fpb_psia": 1.0}).apply(t, x, CHANNELS)
    with pytest.raises(ConfigError, match="t_mcc_k"):
        SensorModel.none().apply(t, x, CHANNELS, faults=[parse_fault("sensor-bias:t_mcc_k:5")])


def test_apply_returns_a_new_array() -> None:
    t, x = _constant(10)
    before = x.copy()
    out = SensorModel(bias={"mr": 0.5}).apply(t, x, CHANNELS)
    np.testing.assert_array_equal(x, before)
    assert out is not x


@pytest.mark.parametrize("channel", CHANNELS)
def test_noise_mean_and_std(channel: str) -> None:
    t, x = _constant()
    out = SensorModel.default().apply(t, x, CHANNELS, rng=np.random.default_rng(20240611))
    j = CHANNELS.index(channel)
    e = out[:, j] - x[:, j]
    sigma = DEFAULT_NOISE[channel]
    # 4 standard errors of the mean (sigma/sqrt(n)) and of the std (sigma/sqrt(2n))
    assert abs(e.mean()) < 4.0 * sigma / math.sqrt(N)
    assert abs(e.std(ddof=1) - sigma) < 4.0 * sigma / math.sqrt(2.0 * N)


def test_noise_in_a_simulated_run() -> None:
    # 40 s of steady running, n = 1000 samples per channel; same 4-standard-error bounds
    run = simulate("steady", [], power=100, mr=6.0, duration=40.0, seed=7)
    n = run.n_samples
    assert n == 1000
    for ch in CHANNELS:
        e = run[ch] - run.true(ch)
        sigma = DEFAULT_NOISE[ch]
        assert abs(e.mean()) < 4.0 * sigma / math.sqrt(n), ch
        assert abs(e.std(ddof=1) - sigma) < 4.0 * sigma / math.sqrt(2.0 * n), ch
    # the other columns (positions, commands, internal pressures) are not noisy
    others = [k for k, c in enumerate(run.columns) if c not in CHANNELS]
    assert run.truth is not None
    np.testing.assert_array_equal(run.values[:, others], run.truth[:, others])


def test_noise_is_independent_between_channels() -> None:
    # correlation of independent noises: standard error 1/sqrt(n); 4 standard errors
    t, x = _constant()
    out = SensorModel.default().apply(t, x, CHANNELS, rng=np.random.default_rng(5))
    c = np.corrcoef((out - x).T)
    off = c[~np.eye(4, dtype=bool)]
    assert np.max(np.abs(off)) < 4.0 / math.sqrt(N)


def test_seeded_noise_is_reproducible() -> None:
    t, x = _constant(500)
    m = SensorModel.default()
    a = m.apply(t, x, CHANNELS, rng=np.random.default_rng(42))
    b = m.apply(t, x, CHANNELS, rng=np.random.default_rng(42))
    c = m.apply(t, x, CHANNELS, rng=np.random.default_rng(43))
    np.testing.assert_array_equal(a, b)
    assert not np.any(a == c)


def test_simulate_seed_controls_the_noise() -> None:
    a = simulate("paper", [], seed=1)
    b = simulate("paper", [], seed=1)
    c = simulate("paper", [], seed=2)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.truth, c.truth)
    assert not np.array_equal(a["pc_psia"], c["pc_psia"])


@pytest.mark.parametrize("tau", [0.01, 0.1, 0.5])
def test_lag_step_response_is_exact(tau: float) -> None:
    # y_0 = x_0 = 0, x_k = 1 for k >= 1: y_k = 1 - (e^{-dt/tau})^k = 1 - exp(-t_k/tau)
    n = 200
    t = np.arange(n) * DT
    x = np.zeros((n, 4))
    x[1:, 0] = 1.0
    out = SensorModel(noise={}, lag_s={"pc_psia": tau}).apply(t, x, CHANNELS)
    np.testing.assert_allclose(out[:, 0], 1.0 - np.exp(-t / tau), rtol=0, atol=1e-14)
    # the other channels are untouched
    np.testing.assert_array_equal(out[:, 1:], 0.0)


def test_lag_bias_fault_and_noise_order() -> None:
    # the bias and sensor faults are added after the lag (they are not lagged)
    n = 50
    t = np.arange(n) * DT
    x = np.tile(LEVEL, (n, 1))
    m = SensorModel(noise={}, lag_s={"mr": 0.2}, bias={"mr": 0.25})
    out = m.apply(t, x, CHANNELS, faults=[parse_fault("sensor-bias:mr:0.5@1")])
    expected = LEVEL[1] + 0.25 + np.where(t >= 1.0, 0.5, 0.0)
    np.testing.assert_allclose(out[:, 1], expected, rtol=1e-15)


def test_sensor_drift_ramp() -> None:
    n = 100
    t = np.arange(n) * DT
    x = np.zeros((n, 4))
    f = parse_fault("sensor-drift:s_hpft_rpm:-12.5@1.2")
    out = SensorModel.none().apply(t, x, CHANNELS, faults=[f])
    np.testing.assert_allclose(out[:, 2], np.where(t >= 1.2, -12.5 * (t - 1.2), 0.0), atol=1e-12)
    np.testing.assert_array_equal(out[:, [0, 1, 3]], 0.0)


def test_to_dict() -> None:
    m = SensorModel(noise={"mr": 0.01}, lag_s={"pc_psia": 0.05}, bias={"mr": 0.1})
    assert m.to_dict() == {
        "noise": {"mr": 0.01},
        "lag_s": {"pc_psia": 0.05},
        "bias": {"mr": 0.1},
    }
    assert m.channels() == {"mr", "pc_psia"}
