"""Tests of fault specifications and their effects (ssme_detect.engine.faults).

The behaviour tests run the ``paper`` profile (or a steady one) noise-free in replay mode:
the nominal valve commands are replayed open loop, so a faulted run and the nominal run
see the same commands and differ only through the fault.

Tolerances
----------
* Before a fault acts the integrator sees bit-identical inputs, so the runs are compared
  for exact equality.
* The OPOV/FPOV actuators are first-order lags (time constant ``tau``, 0.03 s), integrated
  by ROS2 with fixed steps ``h`` (0.005 s); their equation does not involve the rest of the
  engine. A difference between two actuator trajectories driven by the same command
  therefore decays by the ROS2 stability function
  ``R(z) = (1 + (1 - 2 gamma) z) / (1 - gamma z)^2`` (the z^2 term vanishes for
  ``gamma = 1 + 1/sqrt(2)``) per step, ``z = -h/tau``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssme_detect.core.data import Run
from ssme_detect.core.errors import ConfigError, FaultSpecError
from ssme_detect.engine import FAULT_MODES, CommandHistory, EngineModel, simulate
from ssme_detect.engine import layout as L
from ssme_detect.engine.faults import (
    SENSOR_CHANNELS,
    Fault,
    bind_time,
    fault_vector,
    parse_fault,
    parse_faults,
)
from ssme_detect.engine.simulate import ControllerSettings, IntegratorSettings

TICK = ControllerSettings().dt_s  # 0.02 s, the 50 Hz controller period
GAMMA = 1.0 + 1.0 / math.sqrt(2.0)  # ROS2 (Verwer et al. 1999)


def _actuator_tau() -> float:
    return EngineModel().params.actuator_tau_s


def _ros2_factor(h: float, tau: float) -> float:
    """Per-step decay of a first-order lag's error under ROS2 (see the module docstring)."""
    z = -h / tau
    return (1.0 + (1.0 - 2.0 * GAMMA) * z + (GAMMA**2 - 2.0 * GAMMA + 0.5) * z**2) / (
        1.0 - GAMMA * z
    ) ** 2


# --------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------

# one example per mode; the test below checks that the table covers FAULT_MODES
EXAMPLES = {
    "opov-stuck": ("opov-stuck:47.5", Fault("opov-stuck", (47.5,))),
    "fpov-stuck": ("fpov-stuck:55@2.0", Fault("fpov-stuck", (55.0,), 2.0)),
    "opov-frozen": ("opov-frozen@3", Fault("opov-frozen", (), 3.0)),
    "fpov-frozen": ("fpov-frozen", Fault("fpov-frozen")),
    "opov-drift": ("opov-drift:-2.5@1.5", Fault("opov-drift", (-2.5,), 1.5)),
    "fpov-drift": ("fpov-drift:3", Fault("fpov-drift", (3.0,))),
    "hpft-efficiency": ("hpft-efficiency:0.05@1", Fault("hpft-efficiency", (0.05,), 1.0)),
    "hpot-efficiency": ("hpot-efficiency:0.1", Fault("hpot-efficiency", (0.1,))),
    "fuel-leak": ("fuel-leak:0.02@4", Fault("fuel-leak", (0.02,), 4.0)),
    "ox-leak": ("ox-leak:0.2", Fault("ox-leak", (0.2,))),
    "sensor-bias": (
        "sensor-bias:pc_psia:15@2",
        Fault("sensor-bias", (15.0,), 2.0, channel="pc_psia"),
    ),
    "sensor-drift": (
        "sensor-drift:s_hpot_rpm:-40",
        Fault("sensor-drift", (-40.0,), channel="s_hpot_rpm"),
    ),
}


def test_examples_cover_every_mode() -> None:
    assert set(EXAMPLES) == set(FAULT_MODES)


@pytest.mark.parametrize("mode", sorted(FAULT_MODES))
def test_parse_round_trip(mode: str) -> None:
    text, expected = EXAMPLES[mode]
    f = parse_fault(text)
    assert f == expected
    assert parse_fault(f.spec) == f
    assert parse_fault(f) is f  # a Fault passes through unchanged


def _full_precision_example(mode: str) -> Fault:
    m = FAULT_MODES[mode]
    # 10 significant digits inside each argument's range, and an onset with as many
    args = tuple(a.lo + (a.hi - a.lo) * 0.1234567891 for a in m.args)
    channel = "pc_psia" if m.sensor else None
    return Fault(mode, args, 2.123456789, channel)


def test_spec_round_trip_keeps_full_precision() -> None:
    # Fault.spec is documented as "the canonical specification string": parsing it must give
    # the same fault back, whatever the values' precision.
    lost = {}
    for mode in sorted(FAULT_MODES):
        f = _full_precision_example(mode)
        if parse_fault(f.spec) != f:
            lost[mode] = (f.spec, f.args, f.onset_s)
    assert not lost


@pytest.mark.parametrize(
    ("text", "onset"),
    [
        ("fpov-stuck:55@2.0", 2.0),
        ("opov-frozen@3", 3.0),
        ("sensor-bias:pc_psia:15@2", 2.0),
        ("hpft-efficiency:0.05@1", 1.0),
        ("opov-stuck:47.5", 0.0),
        ("  opov-stuck:47.5@0.25  ", 0.25),
    ],
)
def test_onset_parsing(text: str, onset: float) -> None:
    assert parse_fault(text).onset_s == onset


def test_parsed_fields() -> None:
    f = parse_fault("sensor-bias:pc_psia:15@2")
    assert (f.mode, f.args, f.channel, f.onset_s, f.is_sensor) == (
        "sensor-bias",
        (15.0,),
        "pc_psia",
        2.0,
        True,
    )
    g = parse_fault("hpft-efficiency:0.05@1")
    assert (g.mode, g.args, g.channel, g.onset_s, g.is_sensor) == (
        "hpft-efficiency",
        (0.05,),
        None,
        1.0,
        False,
    )


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("opov-stuk:47.5", ["opov-stuk"]),  # unknown mode
        ("nonsense:1", ["nonsense"]),
        ("opov-stuck", ["opov-stuck", "severity"]),  # too few arguments
        ("opov-stuck:40:50", ["opov-stuck", "severity"]),  # too many
        ("opov-frozen:3", ["opov-frozen"]),  # takes none
        ("opov-stuck:95", ["severity", "95"]),  # out of range
        ("opov-stuck:-1", ["severity", "-1"]),
        ("hpft-efficiency:0.6", ["loss", "0.6"]),
        ("opov-stuck:nan", ["severity", "nan"]),
        ("opov-stuck:47.5@-1", ["onset", "-1"]),  # negative onset
        ("opov-stuck:47.5@inf", ["onset", "inf"]),
        ("opov-stuck:abc", ["opov-stuck:abc"]),  # non-numeric argument
        ("opov-stuck:47.5@soon", ["opov-stuck:47.5@soon"]),  # non-numeric onset
        ("sensor-bias:foo_psia:15", ["foo_psia"]),  # unknown channel
        ("sensor-bias:opov_pos_deg:1", ["opov_pos_deg"]),  # positions are not sensors
        ("sensor-bias", ["sensor-bias"]),  # channel missing
        ("", ["fault"]),
    ],
)
def test_parse_errors_name_the_offender(text: str, names: list[str]) -> None:
    with pytest.raises(FaultSpecError) as info:
        parse_fault(text)
    msg = str(info.value)
    for n in names:
        assert n in msg
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, ConfigError)


def test_usage_is_shown_on_wrong_arity() -> None:
    with pytest.raises(FaultSpecError, match=r"opov-stuck:<severity deg>\[@<onset s>\]"):
        parse_fault("opov-stuck")


def test_fault_constructor_validates() -> None:
    with pytest.raises(FaultSpecError, match="channel"):
        Fault("opov-stuck", (45.0,), channel="pc_psia")
    with pytest.raises(FaultSpecError, match="nope"):
        Fault("nope")
    with pytest.raises(FaultSpecError, match="onset"):
        Fault("opov-frozen", (), -0.5)


def test_same_engine_mode_twice_is_refused() -> None:
    with pytest.raises(FaultSpecError, match="opov-stuck"):
        parse_faults(["opov-stuck:45", "opov-stuck:47@2"])


def test_distinct_and_sensor_faults_may_combine() -> None:
    fs = parse_faults(
        ["opov-stuck:45", "opov-frozen@4", "sensor-bias:mr:0.1", "sensor-bias:mr:0.2@1"]
    )
    assert [f.mode for f in fs] == ["opov-stuck", "opov-frozen", "sensor-bias", "sensor-bias"]
    assert parse_faults(None) == ()
    assert parse_faults("fpov-frozen") == (Fault("fpov-frozen"),)


def test_sensor_channels_exclude_valve_positions() -> None:
    assert {"pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm"} <= set(SENSOR_CHANNELS)
    assert not [c for c in SENSOR_CHANNELS if c.endswith("_pos_deg") or c == "ccv_pos_frac"]


def test_fault_vector_absent_faults_never_act() -> None:
    v = fault_vector(())
    onset_slots = [
        L.F_OPOV_STUCK_T,
        L.F_FPOV_STUCK_T,
        L.F_OPOV_FROZEN_T,
        L.F_FPOV_FROZEN_T,
        L.F_OPOV_DRIFT_T,
        L.F_FPOV_DRIFT_T,
        L.F_HPFT_EFF_T,
        L.F_HPOT_EFF_T,
        L.F_FUEL_LEAK_T,
        L.F_OX_LEAK_T,
    ]
    assert np.all(np.isinf(v[onset_slots]))
    w = fault_vector(parse_faults(["opov-stuck:45@1", "sensor-bias:pc_psia:3"]))
    assert (w[L.F_OPOV_STUCK], w[L.F_OPOV_STUCK_T]) == (45.0, 1.0)
    assert np.isinf(w[L.F_FPOV_STUCK_T])


# --------------------------------------------------------------------------------------
# bind_time on synthetic commands
# --------------------------------------------------------------------------------------

T10 = np.arange(10) * TICK  # 0, 0.02, ..., 0.18


def test_bind_time_first_tick_above_severity() -> None:
    cmd = np.array([40, 41, 42, 43, 46, 44, 47, 48, 40, 40], dtype=float)
    assert bind_time(parse_fault("opov-stuck:45"), T10, cmd) == pytest.approx(T10[4])
    assert bind_time(parse_fault("opov-stuck:46"), T10, cmd) == pytest.approx(T10[6])
    # equal to the severity is not above it
    assert bind_time(parse_fault("opov-stuck:48"), T10, cmd) is None


def test_bind_time_counts_from_onset() -> None:
    cmd = np.array([40, 41, 42, 43, 46, 44, 47, 48, 40, 40], dtype=float)
    # the excursion at tick 4 is before the onset; the next is at tick 6
    assert bind_time(parse_fault("opov-stuck:45@0.1"), T10, cmd) == pytest.approx(T10[6])
    assert bind_time(parse_fault("opov-stuck:45@0.16"), T10, cmd) is None


def test_bind_time_command_already_above_at_onset_on_a_tick() -> None:
    cmd = np.full(10, 50.0)
    assert bind_time(parse_fault("opov-stuck:45@0.08"), T10, cmd) == pytest.approx(0.08)


def test_bind_time_command_already_above_at_onset_between_ticks() -> None:
    # Documented: "the onset itself if the command is already above it". At t = 0.03 s the
    # command in force (held since the 0.02 s tick) is 50 > 45, so the fault binds at 0.03 s.
    cmd = np.full(10, 50.0)
    assert bind_time(parse_fault("opov-stuck:45@0.03"), T10, cmd) == pytest.approx(0.03)


def test_bind_time_between_ticks_when_the_next_tick_is_below() -> None:
    # The command in force at the onset (0.01 s) is above the severity and the engine
    # kernel clips it from then until the 0.02 s tick, so the fault does act: bind_time must
    # not report "never".
    cmd = np.array([50.0, *[40.0] * 9])
    assert bind_time(parse_fault("opov-stuck:45@0.01"), T10, cmd) == pytest.approx(0.01)


def test_bind_s_of_a_stuck_fault_with_onset_between_ticks() -> None:
    # End to end: OPOV at 50 deg, commanded to 40 deg from the 0.02 s tick; opov-stuck:45
    # with onset 0.01 s clips the command over 0.01-0.02 s, so the valve starts closing
    # early and the fault has bound at 0.01 s.
    hist = CommandHistory(np.array([0.0, 0.02]), np.array([50.0, 40.0]), np.array([56.5, 56.5]))
    nom = simulate(hist, [], duration=0.2, dt=TICK, noise="none")
    run = simulate(hist, ["opov-stuck:45@0.01"], duration=0.2, dt=TICK, noise="none")
    assert run["opov_pos_deg"][1] < nom["opov_pos_deg"][1] - 1.0  # the fault acted
    assert run.meta["faults"][0]["bind_s"] == pytest.approx(0.01)


@pytest.mark.parametrize(
    "spec",
    ["opov-frozen@0.07", "fpov-drift:1@0.3", "hpot-efficiency:0.1@5", "sensor-bias:mr:1@0.2"],
)
def test_bind_time_other_faults_act_from_onset(spec: str) -> None:
    f = parse_fault(spec)
    assert bind_time(f, T10, np.full(10, 10.0)) == f.onset_s


# --------------------------------------------------------------------------------------
# behaviour in simulation
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def nominal() -> Run:
    return simulate("paper", [], noise="none")


@pytest.fixture(scope="module")
def nominal_ticks() -> Run:
    # dt = one control tick, so every command tick is a sample
    return simulate("paper", [], noise="none", dt=TICK)


@pytest.fixture(scope="module")
def steady_nominal() -> Run:
    return simulate("steady", [], power=100, mr=6.0, noise="none")


STUCK = [
    ("opov", 45.0),
    ("opov", 47.0),
    ("opov", 47.5),
    ("opov", 50.0),
    ("fpov", 53.0),
    ("fpov", 57.0),
    ("fpov", 59.5),
]


@pytest.mark.parametrize(("valve", "sev"), STUCK)
def test_stuck_valve_bind_time_on_sample_grid(nominal: Run, valve: str, sev: float) -> None:
    run = simulate("paper", [f"{valve}-stuck:{sev}"], noise="none")
    bind = run.meta["faults"][0]["bind_s"]
    cmd = nominal[f"{valve}_cmd_deg"]
    first = nominal.t_s[np.nonzero(cmd > sev)[0][0]]
    # a sample shows every other command tick: the binding tick is the sample's or the one
    # just before it
    assert first - TICK - 1e-9 <= bind <= first + 1e-9


@pytest.mark.parametrize(("valve", "sev"), STUCK)
def test_stuck_valve_behaviour(nominal_ticks: Run, valve: str, sev: float) -> None:
    run = simulate("paper", [f"{valve}-stuck:{sev}"], noise="none", dt=TICK)
    t = run.t_s
    cmd = nominal_ticks[f"{valve}_cmd_deg"]
    pos = run[f"{valve}_pos_deg"]
    pos_nom = nominal_ticks[f"{valve}_pos_deg"]
    bind = run.meta["faults"][0]["bind_s"]

    # with samples on the tick grid, bind_s is exactly the first tick above the severity
    above = np.nonzero(cmd > sev)[0]
    assert bind == pytest.approx(t[above[0]], abs=1e-12)
    # the commands replayed are the nominal ones
    np.testing.assert_array_equal(run[f"{valve}_cmd_deg"], cmd)

    # until it binds nothing differs (the sample at bind_s precedes the clipped command)
    before = t <= bind + 1e-9
    np.testing.assert_array_equal(run.truth[before], nominal_ticks.truth[before])
    # from then on the position never exceeds the severity; a valve already above it at
    # the onset (opov 45, fpov 53: the profile starts above them) is driven down first,
    # and within 1 s its gap (< 2 deg) has shrunk by R^200 (R = 0.8497, see the module
    # docstring) to below 1e-13 deg
    if cmd[0] > sev:
        assert bind == 0.0
        assert np.max(pos[t >= bind + 1.0]) <= sev + 1e-9
        assert np.max(pos) <= pos[0]
    else:
        assert np.max(pos) <= sev + 1e-9
    # ... and the fault shows: the nominal valve went above it
    assert np.max(pos_nom) > sev

    # Where the command has been at or below the severity for the last W seconds, both
    # runs' actuators had identical inputs over W, so their difference (at most the 90 deg
    # travel) has decayed by R^(W/h): with W = 0.5 s, h = 0.005 s, tau = 0.03 s,
    # R = 0.8497, 90 * R^100 = 8e-6 deg.
    h = IntegratorSettings().max_step_s
    w_s = 0.5
    tol = 90.0 * _ros2_factor(h, _actuator_tau()) ** round(w_s / h)
    assert tol < 1e-5
    n_w = round(w_s / TICK)
    ok = np.array([k >= n_w and np.all(cmd[k - n_w : k] <= sev) for k in range(len(t))])
    recovered = ok & (t > bind)
    # the paper profile throttles down at 5-6 s, so the valve comes back below the
    # severity before the end for every severity tested
    assert recovered.any()
    np.testing.assert_allclose(pos[ok], pos_nom[ok], rtol=0, atol=tol)


def test_stuck_above_valve_at_onset_is_driven_down(nominal: Run) -> None:
    run = simulate("paper", ["fpov-stuck:55@2.0"], noise="none")
    t = run.t_s
    f = run.meta["faults"][0]
    # the FPOV command is about 57.9 deg at 2 s: the fault binds at its onset
    assert nominal["fpov_cmd_deg"][np.isclose(t, 2.0)][0] > 55.0
    assert f["onset_s"] == 2.0
    assert f["bind_s"] == 2.0
    pos = run["fpov_pos_deg"]
    # the command stays above 55 deg over 2-3 s: the valve moves down towards the
    # severity without overshoot (first-order lag, R > 0) ...
    window = (t >= 2.0) & (t <= 3.0)
    assert np.all(nominal["fpov_cmd_deg"][window] > 55.0)
    assert np.all(np.diff(pos[window]) < 0.0)
    assert np.all(pos[window] > 55.0)
    # ... and is there within 1 s: the gap (< 3 deg) times R^200 is ~1e-14 deg; after
    # that it never exceeds it
    assert np.max(pos[t >= 3.0]) <= 55.0 + 1e-9
    np.testing.assert_array_equal(run.truth[t < 2.0], nominal.truth[t < 2.0])


def test_stuck_above_max_command_never_binds(nominal: Run) -> None:
    assert np.max(nominal["opov_cmd_deg"]) < 60.0
    run = simulate("paper", ["opov-stuck:60"], noise="none")
    assert run.meta["faults"][0]["bind_s"] is None
    np.testing.assert_array_equal(run.values, nominal.values)
    np.testing.assert_array_equal(run.truth, nominal.truth)


@pytest.mark.parametrize("valve", ["opov", "fpov"])
def test_frozen_valve_holds_its_position(nominal: Run, valve: str) -> None:
    onset = 3.0
    run = simulate("paper", [f"{valve}-frozen@{onset}"], noise="none")
    t = run.t_s
    pos = run[f"{valve}_pos_deg"]
    pos_nom = nominal[f"{valve}_pos_deg"]
    k0 = int(np.nonzero(np.isclose(t, onset))[0][0])
    assert run.meta["faults"][0]["bind_s"] == onset
    # before the onset nothing differs
    np.testing.assert_array_equal(run.truth[:k0], nominal.truth[:k0])
    # from the onset the position derivative is zero: constant at its onset value
    np.testing.assert_array_equal(pos[k0:], np.full(len(t) - k0, pos[k0]))
    # that value is the nominal position at the onset, up to the last integration step
    # before it (its second stage is evaluated at the onset): |dpos/dt| * h
    rate = np.max(np.abs(np.diff(pos_nom))) / nominal.dt
    assert abs(pos[k0] - pos_nom[k0]) <= rate * IntegratorSettings().max_step_s
    # the nominal valve moves on (by several degrees over the profile), the frozen one not
    assert np.max(np.abs(pos_nom[k0:] - pos[k0])) > 1.0


@pytest.mark.parametrize(("valve", "rate"), [("opov", 2.0), ("fpov", -3.0)])
def test_drift_grows_the_command_position_gap(steady_nominal: Run, valve: str, rate: float) -> None:
    onset = 2.0
    run = simulate("steady", [f"{valve}-drift:{rate}@{onset}"], power=100, mr=6.0, noise="none")
    t = run.t_s
    gap = run[f"{valve}_pos_deg"] - run[f"{valve}_cmd_deg"]
    before = t < onset
    np.testing.assert_array_equal(run.truth[before], steady_nominal.truth[before])
    # after the onset the position runs away from the command in the drift's direction:
    # the gap grows by rate * dt = 0.08-0.12 deg per sample, far above the nominal
    # command's wiggle on a steady profile
    late = t >= onset + 2 * run.dt
    assert np.all(np.diff(np.sign(rate) * gap[late]) > 0)
    assert np.sign(rate) * gap[-1] > 0.9 * abs(rate) * (t[-1] - onset)

    # The actuator is linear (no rate or travel limit is reached), so against the nominal
    # run the position moves by the first-order lag's ramp response
    # rate * (s - tau (1 - exp(-s/tau))), s = t - onset. ROS2 tracks a ramp with the
    # stationary error e = rate * tau * (1 - u), u = D (2 + z(1 - 2g)) / (2 + z(1 - 4g)),
    # D = 1 - g z, z = -h/tau (a fixed point of one step); 0.039 * rate * tau here. The
    # tolerance is twice that.
    tau = _actuator_tau()
    h = IntegratorSettings().max_step_s
    z = -h / tau
    u = (1.0 - GAMMA * z) * (2.0 + z * (1.0 - 2.0 * GAMMA)) / (2.0 + z * (1.0 - 4.0 * GAMMA))
    tol = 2.0 * abs(rate) * tau * abs(u - 1.0)
    s = np.clip(t - onset, 0.0, None)
    ramp = rate * (s - tau * (1.0 - np.exp(-s / tau)))
    moved = run[f"{valve}_pos_deg"] - steady_nominal[f"{valve}_pos_deg"]
    np.testing.assert_allclose(moved, ramp, rtol=0, atol=tol)


@pytest.mark.parametrize(
    ("spec", "own", "other"),
    [
        ("hpft-efficiency:0.05@1", "s_hpft_rpm", "s_hpot_rpm"),
        ("hpot-efficiency:0.05@1", "s_hpot_rpm", "s_hpft_rpm"),
    ],
)
def test_turbine_efficiency_loss_slows_its_pump(
    steady_nominal: Run, spec: str, own: str, other: str
) -> None:
    run = simulate("steady", [spec], power=100, mr=6.0, noise="none")
    t = run.t_s
    np.testing.assert_array_equal(run.truth[t < 1.0], steady_nominal.truth[t < 1.0])
    drop_own = 1.0 - run[own][-1] / steady_nominal[own][-1]
    drop_other = 1.0 - run[other][-1] / steady_nominal[other][-1]
    assert drop_own > 0.0
    # the turbopump that lost efficiency is the one slowed most
    assert drop_own > drop_other


@pytest.mark.parametrize("spec", ["fuel-leak:0.05@2", "ox-leak:0.05@2"])
def test_leak_flows_from_onset(nominal: Run, spec: str) -> None:
    run = simulate("paper", [spec], noise="none")
    t = run.t_s
    leak = run["leak_flow_lbs"]
    assert np.all(nominal["leak_flow_lbs"] == 0.0)
    assert np.all(leak[t < 2.0] == 0.0)
    assert np.all(leak[t >= 2.0] > 0.0)
    np.testing.assert_array_equal(run.truth[t < 2.0], nominal.truth[t < 2.0])


@pytest.mark.parametrize(("mode", "slot"), [("fuel-leak", L.C_F_M), ("ox-leak", L.C_OM_M)])
def test_leak_is_sized_on_the_design_pump_flow(mode: str, slot: int) -> None:
    # Documented (faults.py): the leak orifice is "sized to pass FRAC of the design pump
    # flow at the design discharge pressure". At the design state with a small leak
    # (FRAC = 1e-3) the pump discharge pressure moves by O(1e-3), the orifice flow by
    # half that; 1% covers it and still separates the HPOTP main-pump flow (1122 lb/s)
    # from the engine oxidizer flow (931 lb/s) by a factor 20.
    model = EngineModel()
    frac = 1e-3
    _, aux = model.evaluate(model.calibration.design_state, 1.0, faults=(Fault(mode, (frac,)),))
    design_pump_flow_lbs = model.coef[slot] / L.LB
    assert aux[L.A_LEAK] / frac == pytest.approx(design_pump_flow_lbs, rel=0.01)


@pytest.mark.parametrize(
    ("spec", "channel"),
    [("sensor-bias:pc_psia:15@2", "pc_psia"), ("sensor-drift:mr:0.01@3", "mr")],
)
def test_sensor_fault_offsets_measurement_only(nominal: Run, spec: str, channel: str) -> None:
    run = simulate("paper", [spec], noise="none")
    f = parse_fault(spec)
    t = run.t_s
    # the engine is untouched
    np.testing.assert_array_equal(run.truth, nominal.truth)
    j = run.index(channel)
    expected = np.where(
        t >= f.onset_s,
        f.args[0] if f.mode == "sensor-bias" else f.args[0] * (t - f.onset_s),
        0.0,
    )
    # noise-free: measured - truth is the offset, up to the rounding of (x + offset) - x
    ulp = 2.0 * np.spacing(np.abs(run.values[:, j]))
    np.testing.assert_array_less(np.abs(run[channel] - run.true(channel) - expected), ulp + 1e-300)
    # every other column reads the truth exactly
    others = [k for k in range(len(run.columns)) if k != j]
    np.testing.assert_array_equal(run.values[:, others], run.truth[:, others])
