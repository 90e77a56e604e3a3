"""The campaign's draws and its cheap fault-free runs."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.bench.campaign import (
    PILOT_RUNS,
    CampaignSettings,
    Condition,
    bench_profile,
    fault_cases,
    nominal_seeds,
)
from ssme_detect.bench.runs import (
    CONTROLLER,
    fault_runs,
    nominal_runs,
    nominal_truth,
    sensor_model,
)
from ssme_detect.core.errors import ConfigError
from ssme_detect.engine.simulate import COLUMNS, Scenario, simulate_batch

SMALL = CampaignSettings(
    profiles=("paper", "steady:104"),
    stuck_deficits_deg=(0.2,),
    other_modes=("hpft-efficiency", "opov-frozen", "sensor-bias:pc_psia"),
    duration_s=8.0,
    onset_range_s=(2.0, 4.0),
    horizon_s=4.0,
    nominal_hours=3.0,
    calibration_hours=6.0,
    n_isolation=4,
)


@pytest.mark.parametrize("mode", ["replay", "closed"])
def test_fault_free_sets_equal_simulating_each_seed(mode: str) -> None:
    cond = Condition("paper", mode, 1.5)
    truth = nominal_truth(cond, SMALL)
    seeds = nominal_seeds(SMALL, "counting", 0)[:3]
    cheap = nominal_runs(cond, SMALL, seeds, truth)
    prof = bench_profile("paper", SMALL.duration_s)
    full = simulate_batch(
        [Scenario(prof, seed=int(s), mode=mode) for s in seeds],
        duration=SMALL.duration_s,
        noise=sensor_model(1.5),
        controller=CONTROLLER,
    )
    cols = [COLUMNS.index(c) for c in ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")]
    np.testing.assert_array_equal(cheap.y, full.values[:, :, cols])
    np.testing.assert_array_equal(cheap.u, full.values[:, :, :2])


def test_seed_sets_are_disjoint_and_cover_the_hours() -> None:
    n_cond = len(SMALL.conditions())
    sets = {
        which: [set(nominal_seeds(SMALL, which, i)) for i in range(n_cond)]
        for which in ("pilot", "calibration", "counting")
    }
    every = [s for per_cond in sets.values() for s in per_cond]
    assert len(set().union(*every)) == sum(len(x) for x in every)  # each seed used once
    cases = fault_cases(SMALL)
    assert not set().union(*every) & {c.seed for c in cases}
    n_valid = round(SMALL.duration_s / SMALL.dt) - round(SMALL.burn_in_s / SMALL.dt)
    run_hours = n_cond * n_valid * SMALL.dt / 3600
    # each set spans its own hours: the calibration set is the larger one here
    assert SMALL.calibration_hours <= len(sets["calibration"][0]) * run_hours
    assert len(sets["calibration"][0]) * run_hours < SMALL.calibration_hours + run_hours
    assert SMALL.nominal_hours <= len(sets["counting"][0]) * run_hours
    assert len(sets["counting"][0]) * run_hours < SMALL.nominal_hours + run_hours
    assert all(len(x) == PILOT_RUNS for x in sets["pilot"])
    assert fault_cases(SMALL) == cases  # deterministic for a seed
    assert len(cases) == len(SMALL.conditions()) * (2 + 3)


def test_stuck_valves_bind_at_their_onset_and_frozen_when_the_command_moves() -> None:
    cond = Condition("paper", "replay", 1.0)
    cases = [c for c in fault_cases(SMALL) if c.condition == cond]
    truth = nominal_truth(cond, SMALL)
    runs = fault_runs(cond, cases, SMALL, truth)
    for c, b in zip(cases, runs.bind, strict=True):
        k = round(c.onset_s / SMALL.dt)
        if c.is_stuck or c.label.startswith("sensor") or c.label.endswith("efficiency"):
            assert b == k, c
        else:  # frozen: the paper profile moves the OPOV soon after any onset in 2-4 s
            assert b >= k
    bias = next(i for i, c in enumerate(cases) if c.label.startswith("sensor-bias"))
    k = round(cases[bias].onset_s / SMALL.dt)
    # the noise-free measurement carries the bias, the process does not
    step = runs.y_true[bias, k:, 0] - runs.y_nominal[k:, 0]
    np.testing.assert_allclose(step, cases[bias].severity, atol=1e-9)


def test_profiles_and_bad_settings() -> None:
    f = bench_profile("flight:20", 16.0)
    assert f.duration == 16.0
    assert f.at(np.array([10.0]))[0][0] == pytest.approx(67.0)  # the throttle-down at 26-30 s
    with pytest.raises(ConfigError, match="profile must be"):
        bench_profile("orbit", 8.0)
    with pytest.raises(ConfigError, match="modes must be"):
        CampaignSettings(modes=("open",))
    with pytest.raises(ConfigError, match=r"nominal_hours \* target_per_hour must be >= 3"):
        CampaignSettings(nominal_hours=1.0)
    with pytest.raises(ConfigError, match=r"calibration_hours \* target_per_hour must be >= 3"):
        CampaignSettings(calibration_hours=2.0)
    with pytest.raises(ConfigError, match="calibration_hours"):
        CampaignSettings(calibration_hours=-1.0)
    with pytest.raises(ConfigError, match="which must be 'pilot', 'calibration' or 'counting'"):
        nominal_seeds(SMALL, "design", 0)
    with pytest.raises(ConfigError, match="other_modes must be among"):
        CampaignSettings(other_modes=("opov-stuck",))
    with pytest.raises(ConfigError, match="onset_range_s must lie"):
        CampaignSettings(onset_range_s=(0.1, 2.0))
    with pytest.raises(ConfigError, match="profiles must not repeat"):
        CampaignSettings(profiles=("paper", "paper"))
    with pytest.raises(ConfigError, match="burn_in_s must be"):
        CampaignSettings(burn_in_s=-1.0)


def test_design_deficits_one_or_several() -> None:
    assert CampaignSettings(design_deficit_deg=0.5).design_deficit_deg == (0.5,)
    assert CampaignSettings().design_deficits == (0.05, 0.2, 1.0)
    for bad in (0.0, -1.0, (), (0.1, 0.1), (0.1, float("nan")), "1", True):
        with pytest.raises(ConfigError, match="design_deficit_deg must be a positive number"):
            CampaignSettings(design_deficit_deg=bad)  # type: ignore[arg-type]


def test_a_bank_holds_a_member_per_valve_and_deficit() -> None:
    from ssme_detect.bench.detectors import _tests_on

    cov = np.eye(2)
    g = np.broadcast_to(np.array([[1.0, 0.0], [0.0, 2.0]]), (5, 2, 2)).copy()
    one, many = (_tests_on("x", ("cusum", "glr"), cov, g, d) for d in ((1.0,), (0.1, 1.0)))
    assert one[0].members == ("opov", "fpov")
    assert one[1].members == ()
    assert many[0].members == ("opov@0.1deg", "fpov@0.1deg", "opov@1deg", "fpov@1deg")
    # nu_{v,d} = delta_d * mean signature of valve v
    np.testing.assert_allclose(many[0].shifts[1], [0.0, 0.2])
    np.testing.assert_allclose(many[0].shifts[2], [1.0, 0.0])
    # a noise-free 0.1 deg FPOV deficit: the 1 deg member's log-likelihood ratio drifts at
    # 2(0.2) - 4/2 = -1.6 per sample and never alarms; the 0.1 deg member's at
    # 0.2(0.2) - 0.04/2 = +0.02, so it crosses h = 5.01 at the 251st sample
    r = np.broadcast_to(np.array([0.0, 0.2]), (1, 300, 2))
    assert not one[0].build(5.01).run(r).alarm.any()
    alarm = many[0].build(5.01).run(r).alarm[0]
    assert int(np.flatnonzero(alarm)[0]) == 250
