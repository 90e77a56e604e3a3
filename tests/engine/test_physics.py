"""Physics of the engine model: conservation, power balance, signs, monotone steady states."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.engine import EngineModel, linearize, step_response, trim
from ssme_detect.engine.trim import trim_map

POINTS = [(67.0, 6.0), (85.0, 5.5), (100.0, 6.0), (104.5, 6.03), (109.0, 6.5), (109.0, 5.5)]


@pytest.mark.parametrize(("power", "mr"), POINTS)
def test_mass_balance_of_every_volume_and_junction(
    model: EngineModel, power: float, mr: float
) -> None:
    o = trim(model, power, mr).outputs
    rel = 1e-8  # the liquid network converges to 1e-11 in pressure; flows follow smoothly

    def same(a: float, b: float) -> None:
        assert a == pytest.approx(b, rel=rel)

    # preburners: oxidizer valve flow + fuel injector flow = turbine flow
    same(o["flow_fpov_lbs"] + o["flow_fuel_fpb_lbs"], o["flow_hpft_lbs"])
    same(o["flow_opov_lbs"] + o["flow_fuel_opb_lbs"], o["flow_hpot_lbs"])
    # hot-gas manifold: both turbines' exhaust = hot-gas injector flow
    same(o["flow_hpft_lbs"] + o["flow_hpot_lbs"], o["flow_hg_lbs"])
    # main chamber: everything injected leaves through the throat
    same(o["flow_hg_lbs"] + o["flow_mov_lbs"] + o["flow_fuel_mcc_lbs"], o["flow_nozzle_lbs"])
    same(o["flow_total_lbs"], o["flow_nozzle_lbs"])
    # junctions: HPOTP = MOV + recirculation + boost; boost = OPOV + FPOV; HPFTP = injectors
    same(o["flow_hpotp_lbs"], o["flow_mov_lbs"] + o["flow_recirc_lbs"] + o["flow_boost_lbs"])
    same(o["flow_boost_lbs"], o["flow_opov_lbs"] + o["flow_fpov_lbs"])
    same(
        o["flow_hpftp_lbs"],
        o["flow_fuel_fpb_lbs"] + o["flow_fuel_opb_lbs"] + o["flow_fuel_mcc_lbs"],
    )


@pytest.mark.parametrize(("power", "mr"), POINTS)
def test_turbine_power_equals_pump_power_at_steady_state(
    model: EngineModel, power: float, mr: float
) -> None:
    o = trim(model, power, mr).outputs
    # the trim solves dw/dt = (P_t - P_p)/(J w) = 0 to 1e-10 of the speed per second
    assert o["power_hpft_hp"] == pytest.approx(o["power_hpftp_hp"], rel=1e-7)
    assert o["power_hpot_hp"] == pytest.approx(o["power_hpotp_hp"], rel=1e-7)


@pytest.mark.parametrize(("power", "mr"), [(70.0, 6.0), (100.0, 6.0), (109.0, 5.5)])
def test_valve_signs(model: EngineModel, power: float, mr: float) -> None:
    opov = step_response(model, power, mr, "opov", duration=2.0)
    fpov = step_response(model, power, mr, "fpov", duration=2.0)
    # opening the OPOV raises Pc and HPOT speed
    assert opov.gain["pc_psia"] > 0
    assert opov.gain["s_hpot_rpm"] > 0
    # opening the FPOV raises HPFT speed and lowers MR
    assert fpov.gain["s_hpft_rpm"] > 0
    assert fpov.gain["mr"] < 0


def test_linearization_is_stable_with_plausible_time_constants(model: EngineModel) -> None:
    tau = linearize(model, 104.5, 6.03).time_constants()
    assert np.all(tau > 0)  # every mode decays
    # the slowest mode is a rotor (tens of ms to a few tenths of a second), and the fastest
    # (the main chamber, L*/c* ~ 1 ms) is far faster than the 0.04 s sample
    assert 0.02 < tau[0] < 0.5
    assert tau[-1] < 0.004


def test_steady_states_vary_monotonically_over_the_envelope(model: EngineModel) -> None:
    powers = np.linspace(67.0, 109.0, 8)
    mrs = np.linspace(5.5, 6.5, 5)
    for mr in mrs:
        pts = [trim(model, float(p), float(mr)) for p in powers]
        for key in (
            "pc_psia",
            "flow_total_lbs",
            "s_hpft_rpm",
            "s_hpot_rpm",
            "p_fpb_psia",
            "p_opb_psia",
        ):
            assert np.all(np.diff([tp.outputs[key] for tp in pts]) > 0), (key, mr)
        assert np.all(np.diff([tp.opov_deg for tp in pts]) > 0)
    for p in powers:
        pts = [trim(model, float(p), float(m)) for m in mrs]
        assert np.all(np.diff([tp.outputs["mr"] for tp in pts]) > 0)
        assert np.all(np.diff([tp.fpov_deg for tp in pts]) < 0)  # less fuel power at high MR
        assert np.all(np.diff([tp.outputs["s_hpft_rpm"] for tp in pts]) < 0)


def test_trim_map_covers_the_envelope(model: EngineModel) -> None:
    tm = trim_map(model)
    assert np.all(np.isfinite(tm.opov_deg))
    assert np.all(np.isfinite(tm.fpov_deg))
    assert np.all((tm.opov_deg > 0) & (tm.opov_deg < 90))
