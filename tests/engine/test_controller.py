"""The closed loop as a flight controller flies it (issue 19).

The loops read the *sensed* outputs (lag, bias, sensor faults and noise of the run's
sensor model), keep each command within the valve travel and an authority about the
feed-forward, track the valve's measured position (so a stuck valve cannot wind them up),
and schedule the CCV on the *requested* power. ``ControllerSettings.legacy()`` is 0.3's
loop: true outputs, travel limits only, the CCV on the chamber pressure.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine import ControllerSettings, EngineModel, SensorModel, simulate
from ssme_detect.engine.integrate import feedforward, pi_step
from ssme_detect.engine.simulate import _ctrl_vector

LEGACY = ControllerSettings.legacy()


def _steady(model: EngineModel, faults: list[str], **kw):  # type: ignore[no-untyped-def]
    return simulate(
        "steady", faults, power=104.5, mr=6.03, duration=6.0, mode="closed", model=model, **kw
    )


def test_a_pc_sensor_bias_moves_true_pc_by_the_bias(model: EngineModel) -> None:
    nominal = _steady(model, [], noise="none")
    biased = _steady(model, ["sensor-bias:pc_psia:30@1"], noise="none")
    late = nominal.t_s >= 4.0  # 3 s after the onset; the loop settles in well under 1 s
    shift = biased.true("pc_psia")[late] - nominal.true("pc_psia")[late]
    # the controller holds the *sensed* Pc at the request, so the true Pc falls by 30 psia
    np.testing.assert_allclose(shift, -30.0, atol=0.3)
    # and the record shows what the controller read: the request, not the shift
    np.testing.assert_allclose(biased["pc_psia"][late], nominal["pc_psia"][late], atol=0.3)
    # 0.3's loop read the true Pc: the bias moved the record, not the engine
    old = _steady(model, ["sensor-bias:pc_psia:30@1"], noise="none", controller=LEGACY)
    np.testing.assert_allclose(old.true("pc_psia")[late], nominal.true("pc_psia")[late], atol=0.3)


def test_a_stuck_valve_does_not_wind_the_loop_up_to_the_travel_stop(model: EngineModel) -> None:
    """The paper profile: OPOV stuck at 45 deg through the 109 % hold, then 109 -> 90 %."""
    band = ControllerSettings().tracking_band_deg
    nominal = simulate("paper", mode="closed", noise="none", model=model)
    new = simulate("paper", ["opov-stuck:45@1"], mode="closed", noise="none", model=model)
    old = simulate(
        "paper", ["opov-stuck:45@1"], mode="closed", noise="none", model=model, controller=LEGACY
    )
    assert old["opov_cmd_deg"].max() == pytest.approx(90.0)  # 0.3: wound up to the stop
    # every command within the band of the valve's measured position (the samples record
    # the command of a tick and the position the controller read at it)
    assert np.all(new["opov_cmd_deg"] <= new.true("opov_pos_deg") + band + 1e-9)
    assert new["opov_cmd_deg"][new.t_s >= 1.5].max() <= 45.0 + band + 1e-6  # valve settling
    # after the throttle-down (from 5 s) the wound-up loop overshoots the request
    after = new.t_s >= 5.0
    over_old = np.max(old.true("pc_psia")[after] - nominal.true("pc_psia")[after])
    over_new = np.max(new.true("pc_psia")[after] - nominal.true("pc_psia")[after])
    assert over_old > 150.0
    assert over_new < 0.25 * over_old


def test_pi_step_holds_the_command_within_the_band_of_the_valve() -> None:
    # a big error pushes the command up; the valve sits at 40 deg: held at 40 + band
    u, integ = pi_step(40.0, 1.0, 30.0, 250.0, 0.5, 0.0, 0.02, 40.0, 2.0, np.inf, 90.0)
    assert u == pytest.approx(42.0)
    # the integrator is set so that the loop's output equals the held command
    assert 40.0 + 30.0 * 0.5 + 250.0 * integ == pytest.approx(42.0)
    # the same for the FPOV's negative sign
    u, integ = pi_step(50.0, -1.0, 8.0, 100.0, 0.5, 0.0, 0.02, 50.0, 2.0, np.inf, 90.0)
    assert u == pytest.approx(48.0)
    assert 50.0 - 8.0 * 0.5 - 100.0 * integ == pytest.approx(48.0)
    # within the band and the limits, plain PI with the integrator advanced
    u, integ = pi_step(40.0, 1.0, 30.0, 250.0, 0.01, 0.0, 0.02, 40.0, 2.0, np.inf, 90.0)
    assert integ == pytest.approx(0.01 * 0.02)
    assert u == pytest.approx(40.0 + 30.0 * 0.01 + 250.0 * 0.01 * 0.02)
    # at the authority limit the command is clipped and the integrator holds
    u, integ = pi_step(40.0, 1.0, 30.0, 250.0, 0.5, 0.1, 0.02, 60.0, np.inf, 5.0, 90.0)
    assert u == pytest.approx(45.0)
    assert integ == 0.1


def test_commands_stay_within_the_authority_of_the_feedforward(model: EngineModel) -> None:
    """A turbine that lost 30 % efficiency asks for more than a 1 deg authority gives."""
    ctl = ControllerSettings(authority_deg=1.0)
    run = _steady(model, ["hpft-efficiency:0.3@1"], noise="none", controller=ctl)
    ff_o, ff_f = feedforward(_ctrl_vector(model, ctl), 1.045, 6.03)
    for col, ff in (("opov_cmd_deg", ff_o), ("fpov_cmd_deg", ff_f)):
        dev = np.abs(run[col] - ff)
        assert dev.max() <= 1.0 + 1e-9
        assert dev.max() > 0.99  # the limit is reached: the test would see a wider command


def test_the_ccv_follows_the_requested_power_not_the_chamber_pressure(model: EngineModel) -> None:
    """Replay of the paper profile with the OPOV stuck at 45 deg (issue 19: 0.3's CCV
    closed to 0.974 with the chamber pressure, a false fuel-side signature)."""
    nominal = simulate("paper", noise="none", model=model)
    faulted = simulate("paper", ["opov-stuck:45"], noise="none", model=model)
    np.testing.assert_allclose(
        faulted.true("ccv_pos_frac"), nominal.true("ccv_pos_frac"), rtol=0, atol=1e-6
    )
    old_nom = simulate("paper", noise="none", model=model, controller=LEGACY)
    old = simulate("paper", ["opov-stuck:45"], noise="none", model=model, controller=LEGACY)
    assert np.max(old_nom.true("ccv_pos_frac") - old.true("ccv_pos_frac")) > 0.01
    # the nominal engine flies the same CCV either way, up to the chamber pressure's lag
    np.testing.assert_allclose(
        nominal.true("ccv_pos_frac"), old_nom.true("ccv_pos_frac"), rtol=0, atol=0.02
    )


def test_the_loops_react_to_the_sensor_noise_and_the_run_records_their_readings(
    model: EngineModel,
) -> None:
    """Default noise: the true Pc moves with what the controller read; 0.3's did not."""
    new = _steady(model, [], noise="default", seed=4)
    old = _steady(model, [], noise="default", seed=4, controller=LEGACY)
    late = new.t_s >= 1.0
    assert np.std(old.true("pc_psia")[late]) < 1e-6
    # the loop's response to 6 psia of white noise at 50 Hz: a small excursion, not zero
    assert np.std(new.true("pc_psia")[late]) > 0.05
    # the recorded Pc is a reading with the sensor's noise (n samples, chi-square bound)
    err = new["pc_psia"][late] - new.true("pc_psia")[late]
    n = err.size
    assert abs(np.std(err) / 6.0 - 1.0) < 4.0 / np.sqrt(2 * n)
    # the other channels are recorded as in 0.3 (their noise drawn from the same stream)
    np.testing.assert_array_equal(
        new["s_hpft_rpm"] - new.true("s_hpft_rpm"), old["s_hpft_rpm"] - old.true("s_hpft_rpm")
    )


def test_a_sensor_lag_delays_what_the_controller_reads(model: EngineModel) -> None:
    """With a 0.2 s lag on Pc, a step in the request reaches the true Pc with an
    overshoot (the loop acts on a late reading); the record shows the lagged reading."""
    lagged = SensorModel(noise={}, lag_s={"pc_psia": 0.2})
    fast = simulate("paper", mode="closed", noise="none", model=model)
    slow = simulate("paper", mode="closed", noise=lagged, model=model)
    ramp = (fast.t_s > 1.0) & (fast.t_s < 3.0)  # the 100 -> 109 % ramp
    # the lagged reading trails the true Pc on the way up
    assert np.mean(slow["pc_psia"][ramp] - slow.true("pc_psia")[ramp]) < -5.0
    assert np.max(np.abs(slow.true("pc_psia") - fast.true("pc_psia"))) > 5.0


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"authority_deg": 0.0}, "authority_deg"),
        ({"tracking_band_deg": -1.0}, "tracking_band_deg"),
        ({"tracking_band_deg": "2"}, "tracking_band_deg"),
        ({"ccv": "pressure"}, "ccv"),
        ({"sensed": 1}, "sensed"),
    ],
)
def test_bad_controller_settings_are_refused_by_name(kw: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ControllerSettings(**kw)
