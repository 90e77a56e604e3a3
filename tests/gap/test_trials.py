"""The blind check: hidden effects are made by other code, at the drawn SNR, and scored
as the issue defines (ambiguous right only when the truth is tied)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.gap.effects import EFFECTS
from ssme_detect.gap.hidden import HiddenEffect, equivalent, hidden_outputs
from ssme_detect.gap.simulators import EngineSimulator
from ssme_detect.gap.trials import (
    INPUTS,
    OUTPUTS,
    SNR_RANGE,
    SSME_EFFECTS,
    TRIAL_EFFECTS,
    TrialSettings,
    _calibrate,
    _profiles_commands,
    _snr,
    draw_effect,
    score,
)

SIGMA = np.array([DEFAULT_NOISE[c] for c in OUTPUTS])
DT = 0.04


@pytest.fixture(scope="module")
def data():  # type: ignore[no-untyped-def]
    u = _profiles_commands(np.random.default_rng(3), TrialSettings(n_runs=3))
    return u, EngineSimulator(DT, OUTPUTS, INPUTS)(u)


def test_the_nominal_fine_run_is_the_simulator(data) -> None:  # type: ignore[no-untyped-def]
    u, y0 = data
    y = hidden_outputs(u, OUTPUTS, DT, None, list(SIGMA))
    # the 4x grid integrates with the same step: equal to far below the sensor noise
    assert np.max(np.abs(y - y0) / SIGMA) < 1e-4


@pytest.mark.parametrize(
    ("h", "only"),
    [
        (HiddenEffect("sensor-lag", "mr", 0.2), "mr"),
        (HiddenEffect("delay", "pc_psia", 0.1), "pc_psia"),
        (HiddenEffect("saturation", "s_hpft_rpm", 30000.0), "s_hpft_rpm"),
        (HiddenEffect("actuator-backlash", "opov_cmd_deg", 0.5), None),
        (HiddenEffect("actuator-deadband", "fpov_cmd_deg", 0.5), None),
        (HiddenEffect("valve-characteristic", "opov_cmd_deg", 0.05), None),
        (HiddenEffect("inlet-pressure", "engine", 10.0), None),
        (HiddenEffect("output-nonlinearity", "pc_psia", 0.5, (2500.0, 300.0), "cubic"),
         "pc_psia"),
        (HiddenEffect("output-nonlinearity", "mr", -0.5, (6.0, 0.2), "quadratic"), "mr"),
        (HiddenEffect("saturation", "s_hpot_rpm", 300.0, (24000.0, 28000.0), "both"),
         "s_hpot_rpm"),
        (HiddenEffect("saturation", "mr", 5.9, shape="bottom"), "mr"),
        (HiddenEffect("level-lag", "pc_psia", 0.3, (2000.0, 3000.0)), "pc_psia"),
        (HiddenEffect("valve-characteristic", "opov_cmd_deg", 1.0, (70.0, 10.0), "cubic"), None),
    ],
)  # fmt: skip
def test_hidden_effects_act_where_they_should(data, h: HiddenEffect, only: str | None) -> None:  # type: ignore[no-untyped-def]
    u, _ = data
    if h.shape == "cubic" and h.effect == "valve-characteristic":  # about the runs' own
        q = INPUTS.index(h.channel)  # commands (the trials: about the design position)
        levels = (float(u[..., q].mean()), float(np.ptp(u[..., q])))
        h = HiddenEffect(h.effect, h.channel, h.theta, levels, "cubic")
    y0 = hidden_outputs(u, OUTPUTS, DT, None, list(SIGMA))
    y = hidden_outputs(u, OUTPUTS, DT, h, list(SIGMA))
    snr = np.sqrt(np.mean(((y - y0) / SIGMA) ** 2, axis=(0, 1)))
    if only is not None:  # a sensor effect touches its channel alone
        j = OUTPUTS.index(only)
        assert snr[j] > 0.05
        assert np.all(np.delete(snr, j) == 0.0)
    else:  # an engine or actuator effect shows in every output
        assert np.all(snr > 0.01)


def test_the_hidden_lag_is_second_order(data) -> None:  # type: ignore[no-untyped-def]
    # on a unit step the two poles tau/2 give 1 - (1 + 2t/tau) e^(-2t/tau), not 1 - e^(-t/tau)
    from ssme_detect.gap.hidden import _two_pole

    tau, dtf = 0.2, 0.01
    x = np.r_[0.0, np.ones(200)]
    y = _two_pole(x, tau, dtf)
    t = np.arange(1, 201) * dtf
    exact = 1 - (1 + 2 * t / tau) * np.exp(-2 * t / tau)
    assert np.max(np.abs(y[1:] - exact)) < 0.05  # zero-order-hold discretisation of the poles


def test_calibration_reaches_the_drawn_snr(data) -> None:  # type: ignore[no-untyped-def]
    u, y0 = data

    def make(h: HiddenEffect) -> np.ndarray:
        return hidden_outputs(u, OUTPUTS, DT, h, list(SIGMA))

    cases = [("sensor-lag", "pc_psia"), ("sensor-bias", "mr"),
             ("actuator-rate-limit", "opov_cmd_deg"), ("saturation", "pc_psia"),
             ("output-nonlinearity", "pc_psia"), ("level-lag", "mr")]  # fmt: skip
    for name, ch in cases:
        h, snr = _calibrate(name, ch, 1.0, 2.0, make, y0, SIGMA, u)
        assert snr == pytest.approx(2.0, rel=1e-3)
        assert _snr(make(h), y0, SIGMA) == pytest.approx(snr, rel=1e-9)
    for name, ch, shape in (("saturation", "mr", "bottom"), ("saturation", "mr", "both"),
                            ("output-nonlinearity", "s_hpot_rpm", "quadratic"),
                            ("valve-characteristic", "fpov_cmd_deg", "cubic")):  # fmt: skip
        h, snr = _calibrate(name, ch, 1.0, 2.0, make, y0, SIGMA, u, shape)
        assert h.shape == shape
        assert snr == pytest.approx(2.0, rel=1e-3)
        assert snr == pytest.approx(2.0, rel=1e-3)
        assert _snr(make(h), y0, SIGMA) == pytest.approx(snr, rel=1e-9)
    # a target beyond the physical limit keeps the SNR the limit gives
    h, snr = _calibrate("inlet-pressure", "engine", 1.0, 1e4, make, y0, SIGMA, u)
    assert h.theta == 20.0
    assert snr < 1e4


def test_equivalents() -> None:
    t = np.arange(200) * DT
    assert equivalent(HiddenEffect("sensor-lag", "mr", 0.3), t, 0.0) == 0.3
    # the warm-up's least-squares slope is a little below its initial rate over 8 s
    r = equivalent(HiddenEffect("sensor-drift", "mr", 0.01), t, 0.0)
    assert 0.009 < r < 0.01
    assert equivalent(HiddenEffect("saturation", "pc_psia", 3000.0), t, 3020.0) == 20.0
    with pytest.raises(ConfigError, match="effect must be one of"):
        HiddenEffect("stiction", "mr", 1.0)


@pytest.mark.parametrize(("shape", "k"), [("cubic", 0.05), ("cubic", -0.05), ("quadratic", 0.05)])
def test_a_small_hidden_map_is_its_candidate_at_the_equivalent(shape: str, k: float) -> None:
    # the sinh / asinh / exponential maps against the candidate's polynomial at the
    # first-order equivalent: the difference is of the next order, k^3 z^5 (k^2 z^3)
    from ssme_detect.gap.effects import SHAPES
    from ssme_detect.gap.hidden import _sensor

    m, sd = 100.0, 5.0
    y = m + sd * np.linspace(-2.0, 2.0, 201)
    h = HiddenEffect("output-nonlinearity", "pc_psia", k, (m, sd), shape)
    made = _sensor(y, h, 0.01, 1.0)
    c = equivalent(h, np.zeros(1), 0.0)
    (cand,) = [v for v in SHAPES["output-nonlinearity"] if v.shape == shape]
    assert cand.apply is not None
    fitted = cand.apply(y, c, 0.01, m)
    change = np.max(np.abs(made - y))
    assert np.max(np.abs(made - fitted)) < 0.05 * change


def test_draws_cover_the_library_and_the_snr_range() -> None:
    rng = np.random.default_rng(0)
    draws = [draw_effect(rng) for _ in range(2000)]
    # every effect the engine can hide; the stiffness needs a state-space simulator
    assert {d[0] for d in draws} == set(EFFECTS) - {"stiffness"}
    assert set(TRIAL_EFFECTS) == set(EFFECTS) - {"stiffness"}
    assert {d[0] for d in (draw_effect(rng, SSME_EFFECTS) for _ in range(500))} == set(SSME_EFFECTS)
    snr = np.array([d[3] for d in draws])
    assert snr.min() >= SNR_RANGE[0]
    assert snr.max() <= SNR_RANGE[1]
    # log-uniform: the median is the geometric mean of the range, within 4 se of the
    # median of 2000 log-uniform draws (se of a median ~ 1.2533 sd / sqrt(n))
    lo, hi = np.log(SNR_RANGE)
    se = 1.2533 * ((hi - lo) / np.sqrt(12)) / np.sqrt(len(snr))
    assert abs(np.median(np.log(snr)) - 0.5 * (lo + hi)) < 4 * se
    for name, ch, _, _ in draws:
        acts = EFFECTS[name].acts_on
        assert ch in {"output": OUTPUTS, "input": INPUTS, "engine": ("engine",)}[acts]


def _trial(effect: str, channel: str, verdict: str, vch: str | None, tied=(), snr=3.0,
           withheld="unexplained", magnitude=1.1, eq=1.0, shrink=2.0):  # type: ignore[no-untyped-def]  # fmt: skip
    truth = {"effect": effect, "channel": channel}
    ok = truth in list(tied) if verdict == "ambiguous" else (verdict, vch) == (effect, channel)
    return {"truth": {**truth, "theta": eq, "equivalent": eq}, "snr": snr, "verdict": verdict,
            "verdict_channel": vch, "tied": list(tied), "correct": ok, "magnitude": magnitude,
            "shrink_ratio": shrink, "withheld_verdict": withheld}  # fmt: skip


def test_score_counts_ambiguous_only_when_the_truth_is_tied() -> None:
    tied_ok = [{"effect": "delay", "channel": "mr"}, {"effect": "sensor-lag", "channel": "mr"}]
    trials = [
        _trial("delay", "mr", "delay", "mr"),
        _trial("delay", "mr", "delay", "pc_psia"),  # wrong channel
        _trial("sensor-lag", "mr", "ambiguous", None, tied_ok),
        _trial("sensor-bias", "mr", "ambiguous", None, tied_ok, withheld="sensor-drift"),
        _trial("noise", "mr", "unexplained", None, snr=0.3, shrink=1.0),
    ]
    s = score(trials)
    assert s["n_trials"] == 5
    assert s["n_detectable"] == 4
    assert s["top1_accuracy"] == 0.5
    assert s["top1_accuracy_all"] == pytest.approx(2 / 5)
    assert s["withheld_unexplained_rate"] == 0.75
    assert s["ambiguous"] == {"n": 2, "truth_tied": 1}
    assert s["confusion"]["delay"] == {"delay": 2}
    assert s["median_shrink_ratio"] == 2.0
    assert s["magnitude_rel_error_median"] == pytest.approx(0.1)
    assert set(s) >= {"top1_accuracy", "withheld_unexplained_rate", "confusion",
                      "median_shrink_ratio", "n_trials"}  # fmt: skip
    json.dumps(s)  # plain JSON types


def test_score_counts_the_stand_ins_no_leftover_test_refuses() -> None:
    def fit(effect: str, z: float, z_cal: float | None) -> dict[str, object]:
        return {"effect": effect, "channel": "mr", "evidence": 100.0, "significant": True,
                "adequate": True, "leftover_z": z, "leftover_z_cal": z_cal}  # fmt: skip

    def with_stand_in(z: float, z_cal: float | None) -> dict[str, object]:
        t = _trial("sensor-gain", "mr", "sensor-gain", "mr", withheld="sensor-bias")
        t["withheld_channel"] = "mr"
        t["ranking"] = [fit("sensor-gain", 0.0, 0.0), fit("sensor-bias", z, z_cal)]
        return t

    trials = [
        with_stand_in(1.0, 2.0),  # within the noise on every run: inseparable
        with_stand_in(1.0, 7.0),  # the calibration runs tell it apart
        with_stand_in(1.0, None),
        _trial("delay", "mr", "delay", "mr"),  # "unexplained" when withheld
    ]
    s = score(trials)
    assert s["withheld_inseparable"] == 1
    assert s["withheld_unexplained_ceiling"] == 0.75
    assert s["withheld_unexplained_rate"] == 0.25


def test_vuong_z_tells_a_better_fit_and_ties_equal_ones() -> None:
    from ssme_detect.gap.attribution import vuong_z

    rng = np.random.default_rng(11)
    e = rng.standard_normal(4000)  # the same noise under both fits, as in a diagnosis
    good, bad = e**2, (e + 0.3) ** 2  # bad: a bias of 0.3 sigma left
    # d = 0.6 e + 0.09: z = 0.09 sqrt(4000) / 0.6 = 9.5 on average, sd 1
    assert vuong_z(bad, good) > 5
    assert vuong_z(good, bad) < -5
    # two fits equally wrong in different ways: |z| < 1.96 about 95 % of the time
    # (seeded, 200 repeats: the count of |z| >= 1.96 is Binomial(200, 0.05), mean 10,
    # sd 3.1; allow 4 sd)
    hits = 0
    for _ in range(200):
        e = rng.standard_normal(500)
        s1, s2 = rng.choice([-0.2, 0.2], size=(2, 500))
        hits += abs(vuong_z((e + s1) ** 2, (e + s2) ** 2)) >= 1.96
    assert hits <= 10 + 4 * 3.1
    assert hits >= 1


def test_false_alarm_rate_meets_its_design_on_noise() -> None:
    from ssme_detect.gap.how_much import alarm_share

    rng = np.random.default_rng(5)
    var = np.array([4.0, 0.25])
    e = rng.standard_normal((10, 2000, 2)) * np.sqrt(var)
    e[0, :10] = np.nan  # missing samples are not counted
    rate, n = alarm_share(e, var, 0.01)
    assert n == 20000 - 10
    se = np.sqrt(0.01 * 0.99 / n)  # independent samples: binomial standard error
    assert abs(rate - 0.01) < 4 * se
    # a one-sigma gap on the first channel: the alarm probability is the noncentral
    # chi-square's tail beyond the design threshold
    from scipy.stats import chi2, ncx2

    biased, _ = alarm_share(e + np.array([2.0, 0.0]), var, 0.01)
    p1 = float(ncx2.sf(chi2.ppf(0.99, 2), 2, 1.0))
    assert abs(biased - p1) < 4 * np.sqrt(p1 * (1 - p1) / n)
    assert p1 > 3 * 0.01


@pytest.mark.slow
def test_downstream_correction_restores_the_detectors_false_alarm_rate() -> None:
    from ssme_detect.gap.downstream import downstream_study

    out = downstream_study(HiddenEffect("turbine-efficiency", "engine", 0.01), seed=1,
                           n_diagnose=3, n_false_alarm=3, n_test=4, n_design=6,
                           n_interpolated=1, alpha=0.02)  # fmt: skip
    assert out["verdict"] == "turbine-efficiency"
    ((name, loss),) = out["answer"][0]["params"].items()
    assert name == "loss"
    assert loss == pytest.approx(0.01, rel=0.1)
    before, after = out["before"], out["after"]
    # designed on the nominal simulator the chi-square test alarms on most real samples;
    # designed on the corrected one it is back near its design rate (600 real samples:
    # binomial se of 0.02 is 0.006; allow the design threshold's own sampling error too)
    assert before["false_alarm_per_sample"] > 0.2
    assert after["false_alarm_per_sample"] < 0.02 + 4 * np.sqrt(0.02 * 0.98 / 600) + 0.02
    for tag in (before, after):
        assert 0.0 <= tag["classifier_accuracy"] <= 1.0


def test_bad_input_gets_clear_errors() -> None:
    from ssme_detect.engine import layout as L
    from ssme_detect.engine.model import default_engine
    from ssme_detect.gap.downstream import downstream_study
    from ssme_detect.gap.trials import gap_trials, run_trial

    eng = default_engine()
    for changes, msg in [
        ({L.C_OPOV_SLEW: 0.0}, "slew rate must be > 0"),
        ({L.C_FPOV_PLAY: -1.0}, "play must be >= 0"),
        ({L.C_OPOV_TAU_X: -1.0}, "servo time constant must stay > 0"),
        ({L.C_FPOV_K_X: float("nan")}, "must be a finite number"),
        ({True: 1.0}, "layout.C_"),
    ]:
        with pytest.raises(ConfigError, match=msg):
            eng.off_design(changes)
    assert eng.off_design({np.int64(L.C_OPOV_PLAY): 0.5}).coef[L.C_OPOV_PLAY] == 0.5
    with pytest.raises(ConfigError, match="theta must be a finite number"):
        HiddenEffect("delay", "mr", float("inf"))
    assert type(HiddenEffect("turbine-efficiency", "engine", np.float64(0.01)).theta) is float
    with pytest.raises(ConfigError, match="faults must be engine faults"):
        EngineSimulator(DT, OUTPUTS, INPUTS, faults=("sensor-bias:mr:0.1",))
    with pytest.raises(ConfigError, match="faults must be engine faults"):
        hidden_outputs(np.zeros((1, 10, 2)), OUTPUTS, DT, None, [1.0] * 4,
                       faults=("sensor-bias:mr:0.1",))  # fmt: skip
    for call in (lambda: gap_trials(1, -1), lambda: run_trial(0, -2),
                 lambda: downstream_study(HiddenEffect("delay", "mr", 0.1), seed=-1)):  # fmt: skip
        with pytest.raises(ConfigError, match="must be an integer >= 0"):
            call()
    with pytest.raises(ConfigError, match="heldout_every"):
        TrialSettings(heldout_every=9)
