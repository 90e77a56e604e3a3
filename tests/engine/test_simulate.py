"""Simulation front end: sample grid, modes, controller, profiles and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine import COLUMNS, ControllerSettings, EngineModel, simulate, simulate_batch
from ssme_detect.engine.profiles import CommandHistory


def test_paper_run_has_200_samples_on_the_grid(model: EngineModel) -> None:
    run = simulate("paper", model=model)
    assert run.n_samples == 200
    np.testing.assert_allclose(run.t_s, np.arange(200) * 0.04, rtol=0, atol=1e-12)
    assert run.columns == COLUMNS
    for c in (
        "opov_cmd_deg",
        "fpov_cmd_deg",
        "opov_pos_deg",
        "fpov_pos_deg",
        "pc_psia",
        "mr",
        "s_hpft_rpm",
        "s_hpot_rpm",
    ):
        assert c in run.columns


def test_replay_gives_every_fault_the_nominal_commands(model: EngineModel) -> None:
    nominal = simulate("paper", noise="none", model=model)
    faulted = simulate("paper", ["opov-stuck:47"], noise="none", model=model)
    np.testing.assert_array_equal(nominal["opov_cmd_deg"], faulted["opov_cmd_deg"])
    np.testing.assert_array_equal(nominal["fpov_cmd_deg"], faulted["fpov_cmd_deg"])


def test_closed_loop_reacts_to_a_stuck_valve(model: EngineModel) -> None:
    nominal = simulate("paper", noise="none", model=model)
    closed = simulate("paper", ["opov-stuck:47"], mode="closed", noise="none", model=model)
    replay = simulate("paper", ["opov-stuck:47"], noise="none", model=model)
    # the thrust loop asks for more OPOV once the valve sticks, but its tracking
    # anti-windup keeps the command within the band of the stuck valve's position ...
    band = ControllerSettings().tracking_band_deg
    stuck = closed.true("opov_pos_deg") > 47.0 - 1e-6
    assert closed["opov_cmd_deg"][stuck].max() > 47.0 + 0.5 * band
    assert closed["opov_cmd_deg"].max() <= 47.0 + band + 1e-9
    assert nominal["opov_cmd_deg"].max() > 47.0 + band
    # ... and the MR loop moves the FPOV, which partly masks the fault in MR (at the cost
    # of chamber pressure: less fuel-side power follows the oxidizer shortfall)
    dmr_closed = np.abs(closed.true("mr") - nominal.true("mr")).mean()
    dmr_replay = np.abs(replay.true("mr") - nominal.true("mr")).mean()
    assert dmr_closed < 0.5 * dmr_replay
    assert np.abs(closed["fpov_cmd_deg"] - nominal["fpov_cmd_deg"]).max() > 1.0


def test_controller_tracks_the_paper_requests(model: EngineModel) -> None:
    from ssme_detect.engine import paper_profile

    run = simulate("paper", noise="none", model=model)
    power, mr = paper_profile().at(run.t_s)
    pc_ref = power / 100.0 * model.pc_rpl_pa / 6894.757293168
    # in the hold at 109%, 3.4-4.0 s, the loops have settled: Pc within 0.2%, MR within 0.01
    hold = (run.t_s >= 3.4) & (run.t_s <= 4.0)
    assert np.max(np.abs(run.true("pc_psia")[hold] / pc_ref[hold] - 1)) < 2e-3
    assert np.max(np.abs(run.true("mr")[hold] - mr[hold])) < 0.01
    # over the whole profile, ramps included (the loops lag the 1/s MR ramps): Pc within
    # 2%, MR within 0.1
    assert np.max(np.abs(run.true("pc_psia") / pc_ref - 1)) < 0.02
    assert np.max(np.abs(run.true("mr") - mr)) < 0.1


def test_steady_profile_is_steady(model: EngineModel) -> None:
    run = simulate("steady", power=90.0, mr=6.2, duration=2.0, noise="none", model=model)
    pc = run.true("pc_psia")
    assert np.ptp(pc) / pc.mean() < 1e-6
    assert run.true("mr").mean() == pytest.approx(6.2, abs=1e-6)


def test_flight_profile_runs_the_whole_mainstage(model: EngineModel) -> None:
    run = simulate("flight", noise="none", model=model, dt=0.2)
    assert run.t_s[-1] == pytest.approx(520.0 - 0.2)
    pc = run.true("pc_psia") / (model.pc_rpl_pa / 6894.757293168) * 100
    assert pc[(run.t_s > 40) & (run.t_s < 55)].mean() == pytest.approx(67.0, abs=0.5)
    assert pc[(run.t_s > 100) & (run.t_s < 400)].mean() == pytest.approx(104.0, abs=0.5)


def test_open_loop_command_history(model: EngineModel) -> None:
    x = model.calibration.design_state
    hist = CommandHistory(
        np.array([0.0, 1.0]), np.array([x[6], x[6] + 1.0]), np.array([x[7], x[7]])
    )
    run = simulate(hist, duration=2.0, noise="none", model=model)
    assert run.meta["mode"] == "open"
    assert run.true("pc_psia")[0] == pytest.approx(2870.0, rel=1e-9)
    assert run.true("pc_psia")[-1] > 2870.0 + 10  # opening the OPOV raises Pc


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.03}, "dt must divide"),
        ({"duration": -1.0}, "duration must be > 0"),
        ({"dt": 0.0}, "dt must be > 0"),
        ({"dt": 0.01}, "multiple of the controller period"),
        ({"noise": "loud"}, "noise must be"),
        ({"mode": "sideways"}, "mode must be"),
    ],
)
def test_bad_input_is_refused_clearly(model: EngineModel, kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        simulate("paper", model=model, **kwargs)


def test_unknown_profile_and_missing_steady_arguments(model: EngineModel) -> None:
    with pytest.raises(ConfigError, match="profile must be"):
        simulate("sideways", model=model)
    with pytest.raises(ConfigError, match="steady profile needs"):
        simulate("steady", model=model)
    with pytest.raises(ConfigError, match="at least one"):
        simulate_batch([], model=model)


def test_open_mode_needs_a_command_history(model: EngineModel) -> None:
    with pytest.raises(ConfigError, match="does not fit"):
        simulate("paper", mode="open", model=model)
