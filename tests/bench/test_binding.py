"""The binding test: a CUSUM bank whose stuck-valve hypothesis follows the command."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.bench.binding import (
    BindingCUSUM,
    binding_source,
    grid_index,
    impulse_response,
    schedule_grid,
)
from ssme_detect.bench.campaign import BenchCase, CampaignSettings, Condition
from ssme_detect.bench.runs import fault_runs, nominal_truth
from ssme_detect.bench.sources import BINDING_GRID_STEPS
from ssme_detect.core.errors import ConfigError
from ssme_detect.detect.signature import fault_signature
from ssme_detect.residuals.generators import StateSpaceModel

# a one-output, one-valve model whose output follows the valve one sample late
STEP = np.array([0.0, 1.0, 1.0])[:, None, None]


def _source(z: np.ndarray, cmd: np.ndarray) -> np.ndarray:
    n = z.shape[0]
    return binding_source(z[None, :, None], cmd[None, :, None], np.ones((1, n, 1, 1)), np.zeros(n))


def test_the_trace_follows_the_command_and_the_statistic_is_its_llr() -> None:
    # a valve bound at sample 0 one unit below a command that rises by 0.5 per sample
    # for four samples, then falls back below the binding angle: the deficit is
    # 1, 1.5, 2, 2.5, 3, 2, 1, 0, 0 and, one sample late, the trace is minus that
    cmd = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 1.0, 0.0, -1.0, -2.0, -2.0])
    deficit = np.maximum(0.0, cmd - (cmd[0] - 1.0))
    trace = -np.r_[0.0, deficit[:-1]]
    det = BindingCUSUM(STEP, [1.0], threshold=1e9)
    stat = det.run(_source(trace, cmd)).statistic[0]
    # on the noise-free trace the increment is w'z - w'w/2 = w'w/2: S grows by half the
    # trace's energy, and holds once the valve follows its command again (w = 0)
    np.testing.assert_allclose(stat, 0.5 * np.cumsum(trace**2))
    assert stat[-1] == stat[-3]
    # a constant-shift member of the same deficit sees 1, 1, 1, ... and gains less
    const = 0.5 * np.sum(np.minimum(trace**2, 1.0))
    assert stat[-1] > 2 * const


def test_the_hypothesis_is_dated_at_the_last_zero() -> None:
    # fault-free samples keep the statistic at zero, so the hypothesis is re-dated at each;
    # a binding at sample 5 is then found from sample 5's command, not sample 0's
    cmd = np.r_[np.zeros(5), np.arange(1, 8) * 0.5]
    deficit = np.r_[np.zeros(5), np.maximum(0.0, cmd[5:] - (cmd[5] - 1.0))]
    trace = -np.r_[0.0, deficit[:-1]]
    det = BindingCUSUM(STEP, [1.0], threshold=1e9)
    stat = det.run(_source(trace, cmd)).statistic[0]
    assert np.all(stat[:6] == 0.0)
    np.testing.assert_allclose(stat[6:], 0.5 * np.cumsum(trace[6:] ** 2))


def test_alarms_restart_and_streaming_equals_batch() -> None:
    rng = np.random.default_rng(5)
    n = 300
    cmd = np.cumsum(rng.choice([0.0, 0.1, -0.1], n))
    z = rng.normal(size=n)
    z[120:] -= 0.6  # a shift of the right sign: alarms
    z[40] = np.nan  # a missing sample is skipped, the statistic held
    x = _source(z, cmd)
    det = BindingCUSUM(STEP, [0.5, 2.0], threshold=8.0)
    batch = det.run(x)
    assert batch.alarm[0, 120:].any()
    assert batch.skipped[0, 40]
    assert batch.statistic[0, 40] == batch.statistic[0, 39]
    stream = BindingCUSUM(STEP, [0.5, 2.0], threshold=8.0)
    fired = [stream.update(x[0, k]) is not None for k in range(n)]
    np.testing.assert_array_equal(fired, batch.alarm[0])
    after = np.flatnonzero(batch.alarm[0])[0] + 1
    assert batch.statistic[0, after] < 8.0  # restarted from zero


def test_a_source_of_mismatched_parts_is_refused() -> None:
    z = np.zeros((2, 10, 1))
    with pytest.raises(ConfigError, match="cmd must have the 10 samples of z"):
        binding_source(z, np.zeros((2, 9, 1)), np.ones((10, 1, 1)), np.zeros(10))
    with pytest.raises(ConfigError, match="point must have the 10 samples of z"):
        binding_source(z, np.zeros((10, 1)), np.ones((10, 1, 1)), np.zeros((3, 10)))
    assert binding_source(z, np.zeros((10, 1)), np.ones((1, 10, 1, 1)), np.zeros(10)).shape == (
        2,
        10,
        4,
    )


def test_bad_designs_are_refused() -> None:
    with pytest.raises(ConfigError, match="step must be finite"):
        impulse_response(np.zeros((3, 2)))
    with pytest.raises(ConfigError, match="deficits must be positive"):
        BindingCUSUM(STEP, [0.0], threshold=1.0)
    with pytest.raises(ConfigError, match="step must be finite"):
        impulse_response(np.zeros((2, 3, 3, 2, 2)))
    for bad in (-1.0, float("nan"), "8", True):
        with pytest.raises(ConfigError, match="threshold must be a positive"):
            BindingCUSUM(STEP, [1.0], threshold=bad)  # type: ignore[arg-type]


def test_on_the_engine_the_hypothesis_is_the_stuck_valves_trace() -> None:
    # the paper profile's FPOV stuck 0.5 deg below its command at 2.0 s, on the ramp to
    # 109 % (the command rises past the binding angle, holds, rises with the MR step and
    # falls below it at 5.5 s): the noise-free dy2 trace (fault run minus fault-free run)
    # against the hypothesis, -sum_j h_j d_{k-j} with d read off the command and G at
    # the grid point nearest the request. Measured: relative RMS error 0.36, 0.11, 0.11
    # and 0.38 on Pc, MR, HPFT and HPOT speed over the 4 s after binding (the deficit
    # grows to 6 deg: the rest is the engine's nonlinearity); with G at 100 % / MR 6.0
    # alone, 0.93, 0.19, 0.26 and 1.58 (HPOT speed's gain changes sign at 109 %).
    from ssme_detect.ssme.engine_residuals import default_linked_model

    settings = CampaignSettings.quick()
    cond = Condition("paper", "replay", 1.0)
    truth = nominal_truth(cond, settings)
    runs = fault_runs(cond, [BenchCase(0, cond, "fpov-stuck", 0.5, "deg", 2.0, 7)], settings, truth)
    linked = default_linked_model()
    gen = StateSpaceModel(linked)
    trace = (
        gen.run(runs.u, runs.y_true, runs.sched).residual[0]
        - gen.run(runs.u, runs.y_nominal[None], runs.sched).residual[0]
    )
    steps = np.asarray(BINDING_GRID_STEPS)
    grid = schedule_grid(linked.hull_lo, linked.hull_hi, steps)
    sigs = np.stack(
        [fault_signature(linked, window=25, kind="input", residual="model", r=r) for r in grid]
    )
    h = impulse_response(sigs)[..., 1]  # (G, W, p): the FPOV's
    point = grid_index(runs.sched[0], linked.hull_lo, linked.hull_hi, steps)
    k0 = int(runs.bind[0])
    cmd = runs.u[0, :, 1]
    d = np.zeros_like(cmd)
    d[k0:] = np.maximum(0.0, cmd[k0:] - (cmd[k0] - 0.5))
    design = grid_index(np.r_[100.0, 6.0], linked.hull_lo, linked.hull_hi, steps)
    seg = slice(k0, k0 + round(4.0 / settings.dt))
    size = np.sqrt(np.mean(trace[seg] ** 2, axis=0))
    rel = {}
    for name, at in (("scheduled", point), ("design point", np.full_like(point, design))):
        mu = np.zeros_like(trace)
        for k in range(len(d)):
            for j in range(min(25, k + 1)):
                mu[k] -= h[at[k], j] * d[k - j]
        rel[name] = np.sqrt(np.mean((trace[seg] - mu[seg]) ** 2, axis=0)) / size
    assert np.all(rel["scheduled"] < 0.5), rel
    assert np.all(rel["scheduled"] < rel["design point"]), rel
