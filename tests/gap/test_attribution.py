"""Which effect: hidden effects on simulated pairs are named, an alien one is not."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.engine import simulate
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.gap.attribution import attribute, candidates
from ssme_detect.gap.effects import EFFECTS, effect, shapes
from ssme_detect.residuals.generators import StateSpaceModel

INPUTS = ("opov_cmd_deg", "fpov_cmd_deg")
OUTPUTS = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
SIGMA = np.array([DEFAULT_NOISE[c] for c in OUTPUTS])
DT = 0.04


@pytest.fixture(scope="module")
def runs():  # type: ignore[no-untyped-def]
    """Noise-free paper-profile runs (u, y), six seeds of the same profile."""
    out = [simulate("paper", noise="none", seed=i) for i in range(6)]
    u = np.stack([r.select(list(INPUTS)) for r in out])
    y = np.stack([r.select(list(OUTPUTS)) for r in out])
    return u, y


def _noisy(y: np.ndarray, seed: int) -> np.ndarray:
    return y + SIGMA * np.random.default_rng(seed).standard_normal(y.shape)


def _split(real, u, sim):  # type: ignore[no-untyped-def]
    return (real[:4], u[:4], sim[:4]), (real[4:], u[4:], sim[4:])


def test_library_has_the_named_effects() -> None:
    names = {
        "sensor-lag", "delay", "sensor-bias", "sensor-drift", "sensor-gain", "noise",
        "actuator-lag", "actuator-deadband", "actuator-backlash", "actuator-rate-limit",
        "valve-characteristic", "turbine-efficiency", "inlet-pressure", "saturation",
    }  # fmt: skip
    assert names <= set(EFFECTS)
    x = np.r_[np.zeros(10), np.ones(30)]
    every = [v for e in EFFECTS.values() for v in shapes(e)]
    assert {v.shape for v in shapes(EFFECTS["saturation"])} == {"top", "bottom", "both"}
    assert {v.shape for v in shapes(EFFECTS["valve-characteristic"])} == {"linear", "cubic"}
    for e in every:  # the null value leaves a signal unchanged, in every shape
        if e.apply is not None:
            ref = {"max": x.max(), "mean": x.mean(), "min": x.min(),
                   "range": (x.min(), x.max()), None: 0.0}[e.reference]  # fmt: skip
            np.testing.assert_allclose(e.apply(x, e.null, DT, ref), x)
    # deadband catches up with the command, backlash stays half its width behind
    ramp = np.linspace(0.0, 1.0, 41)
    assert effect("actuator-deadband").apply(ramp, 0.1, DT, 0.0)[-1] == pytest.approx(1.0, abs=0.1)
    assert effect("actuator-backlash").apply(ramp, 0.1, DT, 0.0)[-1] == pytest.approx(0.95)


@pytest.mark.parametrize(
    ("name", "channel", "theta"),
    [("sensor-lag", 0, 0.2), ("sensor-bias", 1, 0.03), ("delay", 2, 0.12)],
)
def test_a_hidden_sensor_effect_is_named(runs, name: str, channel: int, theta: float) -> None:  # type: ignore[no-untyped-def]
    u, y = runs
    hidden = y.copy()
    for i in range(y.shape[0]):
        hidden[i, :, channel] = effect(name).apply(y[i, :, channel], theta, DT, 0.0)
    real = _noisy(hidden, 1)
    cands, untested = candidates(INPUTS, OUTPUTS, resimulate=False)
    assert {
        "effect": "actuator-lag",
        "why": "acts on the inputs: needs a model to re-run",
    } in untested
    cal, held = _split(real, u, y)
    noise = {j: float(s * s) for j, s in enumerate(SIGMA)}
    att = attribute(cal, held, cands, DT, noise_var=noise)
    truth = {"effect": name, "channel": OUTPUTS[channel]}
    if att.verdict == "ambiguous":  # correct only if the truth is among the tied
        assert truth in att.tied
    else:
        assert (att.verdict, att.verdict_channel) == (name, OUTPUTS[channel])
    top = next(f for f in att.ranking if (f.effect, f.channel) == (name, OUTPUTS[channel]))
    assert top.significant
    assert top.params[effect(name).parameter] == pytest.approx(theta, rel=0.15)
    assert top.shrink_ratio > 1.2


def test_an_effect_outside_the_library_is_unexplained(runs) -> None:  # type: ignore[no-untyped-def]
    u, y = runs
    t = np.arange(y.shape[1]) * DT
    hidden = y.copy()
    hidden[:, :, 0] += 15.0 * np.sin(2 * np.pi * 3.0 * t)  # a 3 Hz oscillation of Pc
    real = _noisy(hidden, 2)
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False)
    cal, held = _split(real, u, y)
    att = attribute(cal, held, cands, DT)
    assert att.verdict == "unexplained"


def test_an_actuator_lag_is_told_from_sensor_lags(runs, linked_model) -> None:  # type: ignore[no-untyped-def]
    u, _ = runs
    sched = np.broadcast_to(np.r_[100.0, 6.0], (*u.shape[:2], 2)).copy()

    def sim(uu: np.ndarray) -> np.ndarray:
        zeros = np.zeros((*uu.shape[:2], 4))
        return StateSpaceModel(linked_model).run(uu, zeros, sched[: uu.shape[0]]).prediction

    y = sim(u)
    lagged = u.copy()
    for i in range(u.shape[0]):
        lagged[i, :, 0] = effect("actuator-lag").apply(u[i, :, 0], 0.15, DT, 0.0)
    real = _noisy(sim(lagged), 3)
    cands, untested = candidates(INPUTS, OUTPUTS, resimulate=True)
    assert not [x for x in untested if x["effect"] == "actuator-lag"]
    cal, held = _split(real, u, y)
    att = attribute(cal, held, cands, DT, simulate=sim)
    assert att.verdict == "actuator-lag"
    assert att.verdict_channel == "opov_cmd_deg"


def test_extra_white_noise_is_named_noise_and_shrinks_nothing(runs) -> None:  # type: ignore[no-untyped-def]
    u, y = runs
    real = _noisy(y, 4)
    real[..., 0] += SIGMA[0] * np.random.default_rng(8).standard_normal(real.shape[:2])
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False)
    cal, held = _split(real, u, y)
    noise = {j: float(s * s) for j, s in enumerate(SIGMA)}
    att = attribute(cal, held, cands, DT, noise_var=noise)
    assert (att.verdict, att.verdict_channel) == ("noise", "pc_psia")
    top = att.ranking[0]
    # the extra sigma equals the sensor's own: sqrt(rho - 1) sigma0 with rho about 2; from
    # 800 samples rho has se 2 sqrt(2/800) = 0.1, so sigma has se 5 %: rel 0.1 is 2 se
    assert top.params["sigma"] == pytest.approx(SIGMA[0], rel=0.1)
    assert top.shrink_ratio == 1.0


def test_two_effects_are_found_as_a_pair(runs) -> None:  # type: ignore[no-untyped-def]
    u, y = runs
    hidden = y.copy()
    for i in range(y.shape[0]):
        hidden[i, :, 0] = effect("sensor-lag").apply(y[i, :, 0], 0.2, DT, 0.0)
        hidden[i, :, 1] = y[i, :, 1] + 0.05  # and a bias on MR
    real = _noisy(hidden, 6)
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False)
    cal, held = _split(real, u, y)
    att = attribute(cal, held, cands, DT)
    assert att.pair is not None
    found = {(e["effect"], e["channel"]) for e in att.pair["effects"]}
    assert ("sensor-lag", "pc_psia") in found
    assert any(ch == "mr" for _, ch in found)  # bias or its gain twin on MR
    assert att.pair["heldout_nrmse_pair"] < att.pair["heldout_nrmse_single"]


def test_a_dropout_does_not_spread_through_a_filter_candidate(runs) -> None:  # type: ignore[no-untyped-def]
    u, y = runs
    real = _noisy(y, 7)
    real[:, 50:58, 2] = np.nan  # a dropout of the HPFTP speed
    sim = y.copy()
    sim[:, :3] = np.nan  # and the simulated record's edge after an alignment shift
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False)
    cal, held = _split(real, u, sim)
    att = attribute(cal, held, cands, DT)
    lag = next(f for f in att.ranking if (f.effect, f.channel) == ("sensor-lag", "s_hpft_rpm"))
    assert np.isfinite(lag.heldout_nrmse_after)
    assert not lag.significant
    assert att.verdict == "unexplained"  # nothing but noise differs


def test_input_effects_without_a_simulator_are_refused(runs) -> None:  # type: ignore[no-untyped-def]
    from ssme_detect.core.errors import ConfigError

    u, y = runs
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=True)
    lag = [c for c in cands if c.effect.name == "actuator-lag"]
    cal, held = _split(_noisy(y, 9), u, y)
    with pytest.raises(
        ConfigError, match=r"act on the inputs or the engine: they need a simulator"
    ):
        attribute(cal, held, lag, DT)


def test_noise_var_is_checked(runs) -> None:  # type: ignore[no-untyped-def]
    from ssme_detect.core.errors import ConfigError
    from ssme_detect.gap import RealRuns, diagnose_gap

    u, y = runs
    real = RealRuns(tuple(f"r{i}" for i in range(6)), np.arange(y.shape[1]) * DT, u,
                    _noisy(y, 2), INPUTS, OUTPUTS)  # fmt: skip
    for nv, msg in [({"pc": 36.0}, "noise_var keys must be outputs"),
                    ({"pc_psia": 0.0}, "must be a finite variance > 0")]:  # fmt: skip
        with pytest.raises(ConfigError, match=msg):
            diagnose_gap(real, sim=real, noise_var=nv)


def test_tolerances_of_the_forms() -> None:
    # exact forms may leave nothing beyond the noise; a lag little; the rest max_leftover
    assert {n for n, e in EFFECTS.items() if e.tolerance == 0.0} == {
        "sensor-bias", "sensor-gain", "delay",
    }  # fmt: skip
    assert effect("sensor-lag").allowed_leftover(0.2) == 0.05
    assert effect("sensor-lag").allowed_leftover(0.01) == 0.01  # max_leftover caps it
    assert effect("actuator-deadband").allowed_leftover(0.2) == 0.2
    assert effect("sensor-bias").allowed_leftover(0.2) == 0.0


def test_an_exact_form_that_leaves_more_than_the_noise_does_not_explain(runs) -> None:  # type: ignore[no-untyped-def]
    # a 4 % span error of Pc: a bias takes all but the part that follows Pc's level,
    # (g - 1)(y - mean y) -- a small fraction of the gap, yet far above the noise
    u, y = runs
    hidden = y.copy()
    hidden[..., 0] *= 1.04
    real = _noisy(hidden, 5)
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False)
    cal, held = _split(real, u, y)
    noise = {j: float(s * s) for j, s in enumerate(SIGMA)}
    att = attribute(cal, held, cands, DT, noise_var=noise)
    assert (att.verdict, att.verdict_channel) == ("sensor-gain", "pc_psia")
    bias = next(f for f in att.ranking if (f.effect, f.channel) == ("sensor-bias", "pc_psia"))
    assert bias.significant
    assert bias.leftover < 0.2  # a fraction rule alone would take it
    assert bias.leftover_z > 3.0
    assert not bias.adequate
    assert att.without("sensor-gain")[0] == "unexplained"  # the open-set answer


def test_an_exact_form_must_leave_the_calibration_runs_within_the_noise_too() -> None:
    # calibration runs sweep Pc from 2000 to 3200 psia; the held-out runs hold it at
    # their mean, 2600, where a bias and a 4 % span error look alike. A bias leaves the
    # held-out runs within the noise but the calibration runs 0.04 * (y - 2600), up to
    # 24 psia = 4 sigma: only the calibration runs refuse it.
    n = 200
    y = np.broadcast_to([3000.0, 6.0, 35000.0, 28000.0], (6, n, 4)).copy()
    y[:4, :, 0] = np.linspace(2000.0, 3200.0, n)
    y[4:, :, 0] = 2600.0
    u = np.zeros((6, n, 2))
    real = _noisy(y * np.r_[1.04, 1.0, 1.0, 1.0], 11)
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False)
    noise = {j: float(s * s) for j, s in enumerate(SIGMA)}
    att = attribute(*_split(real, u, y), cands, DT, noise_var=noise)
    bias = next(f for f in att.ranking if (f.effect, f.channel) == ("sensor-bias", "pc_psia"))
    assert bias.significant
    assert bias.leftover_z <= 3.0
    assert bias.leftover_z_cal > 3.0
    assert not bias.adequate
    assert (att.verdict, att.verdict_channel) == ("sensor-gain", "pc_psia")
    assert att.without("sensor-gain")[0] == "unexplained"


def test_a_stand_in_whose_leftover_is_slow_does_not_explain(
    runs, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    # a 4-sigma offset of Pc with the bias withheld: a span error takes it all but
    # b (1 - y / ybar), which follows Pc's level. Spread over every sample that is within
    # the noise's mean square (leftover z about 1), but the segment means see it
    import ssme_detect.gap.evidence as E

    u, y = runs
    hidden = y.copy()
    hidden[..., 0] += 4.0 * SIGMA[0]
    real = _noisy(hidden, 1)
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False, exclude=("sensor-bias",))
    noise = {j: float(s * s) for j, s in enumerate(SIGMA)}
    att = attribute(*_split(real, u, y), cands, DT, noise_var=noise)
    gain = next(f for f in att.ranking if (f.effect, f.channel) == ("sensor-gain", "pc_psia"))
    assert gain.significant
    assert gain.leftover_z <= 3.0
    assert gain.leftover_z_cal <= 3.0
    assert gain.structure_z > 3.0
    assert not gain.adequate
    assert att.verdict == "unexplained"
    # without the segment test the span error would have been the answer
    monkeypatch.setattr(E, "structure_z", lambda e, var: 0.0)
    att = attribute(*_split(real, u, y), cands, DT, noise_var=noise)
    assert (att.verdict, att.verdict_channel) == ("sensor-gain", "pc_psia")


def test_the_delay_candidate_keeps_the_gain() -> None:
    # half a sample's dead time on a 2 Hz sine at 25 Hz: cubic Lagrange interpolation's
    # error is at most |(mu+1) mu (mu-1) (mu-2)| / 4! (w dt)^4 = 0.0234 (w dt)^4 at
    # mu = 1/2 (0.15 %), where linear interpolation's is (w dt)^2 / 8 (3 %)
    w = 2 * np.pi * 2.0
    t = np.arange(400) * DT
    y = effect("delay").apply(np.sin(w * t), DT / 2, DT, 0.0)
    err = np.abs(y - np.sin(w * (t - DT / 2)))[2:-2]
    assert err.max() <= 0.5625 / 24 * (w * DT) ** 4 * 1.01
    # before the record's start: its first sample; a gap reaches the taps around it
    x = np.cos(w * t)
    x[100] = np.nan
    out = effect("delay").apply(x, 0.1, DT, 0.0)
    np.testing.assert_array_equal(out[:3], x[0])  # 0.1 s = 2.5 samples: k - 2.5 < 0
    assert np.isnan(out[101:105]).all()  # sample 100 is a tap of k = 101-104
    assert np.isfinite(out[:101]).all()
    assert np.isfinite(out[105:]).all()


@pytest.mark.parametrize("known", [(), ("pc_psia",)])
def test_an_exact_form_is_judged_when_the_noise_is_not_given(runs, known: tuple[str, ...]) -> None:  # type: ignore[no-untyped-def]
    # a channel whose noise is not given has it estimated from the residual's
    # differences, so a leftover is still in noise units and a clean bias explains
    u, y = runs
    real = _noisy(y, 12)
    real[..., 0] += 5 * SIGMA[0]
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False)
    noise = {OUTPUTS.index(c): float(SIGMA[OUTPUTS.index(c)] ** 2) for c in known}
    att = attribute(*_split(real, u, y), cands, DT, noise_var=noise or None)
    assert (att.verdict, att.verdict_channel) == ("sensor-bias", "pc_psia")
    bias = next(f for f in att.ranking if (f.effect, f.channel) == ("sensor-bias", "pc_psia"))
    assert bias.adequate
    assert abs(bias.leftover_z) <= 3.0
    assert bias.leftover < 0.2


def test_a_pair_does_not_bring_back_a_refused_exact_form(runs) -> None:  # type: ignore[no-untyped-def]
    # a 4 % Pc span error and an MR bias, the gain withheld: the Pc bias is refused alone
    # and must not come back as the first of a pair that leaves Pc far above the noise
    u, y = runs
    hidden = y.copy()
    hidden[..., 0] *= 1.04
    hidden[..., 1] += 0.05
    real = _noisy(hidden, 13)
    cands, _ = candidates(INPUTS, OUTPUTS, resimulate=False, exclude=["sensor-gain"])
    noise = {j: float(s * s) for j, s in enumerate(SIGMA)}
    att = attribute(*_split(real, u, y), cands, DT, noise_var=noise)
    assert (att.verdict, att.verdict_channel) != ("sensor-bias", "pc_psia")
    if att.pair is not None and att.verdict != "unexplained":
        assert att.pair["leftover_z"] <= 3.0
        assert att.pair["leftover_z_cal"] <= 3.0
