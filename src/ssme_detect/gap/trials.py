r"""The blind check of the gap diagnosis: hidden effects it is not told of, scored.

Each trial draws one effect (uniformly) of those the engine can hide
(:data:`TRIAL_EFFECTS`: every effect of :data:`~ssme_detect.gap.effects.EFFECTS` but the
``stiffness``, which needs a state-space simulator; or the study's 14,
:data:`SSME_EFFECTS`, with ``TrialSettings(effects="ssme")``, which also leaves the others
out of the candidates, as the 0.3 check was), its channel (uniformly among the outputs
for sensor effects, among the inputs for actuator effects and ``valve-characteristic``;
``"engine"`` for ``turbine-efficiency`` and ``inlet-pressure``), a sign where the effect
has one, and a magnitude as a signal-to-noise ratio

.. math::
    \mathrm{SNR} = \max_j \frac{\operatorname{RMS}_{r,k}\bigl(y^{e}_{rkj} - y_{rkj}\bigr)}
    {\sigma_j}, \qquad \log \mathrm{SNR} \sim \mathcal U(\log 0.25, \log 25),

the largest over the outputs :math:`j` of the effect's RMS change of the noise-free
outputs over all runs and samples, in units of that sensor's noise :math:`\sigma_j`
(:data:`~ssme_detect.engine.sensors.DEFAULT_NOISE`). The distribution was fixed before
the diagnosis was tuned. The effect's parameter is found by bisection to give the drawn
SNR, within physical limits (:data:`LIMITS`); where the limit is reached first the trial
keeps the SNR it reached, and is scored on it.

A trial's "real" data are :data:`TrialSettings.n_runs` runs of random throttle
profiles (67-109 % RPL, MR 5.6-6.4; the valve commands the controller gives flying them
on the nominal engine), made by :func:`~ssme_detect.gap.hidden.hidden_outputs` (the
effect inside the engine's integration, by other code than the candidates') plus
white Gaussian sensor noise. The diagnosis (:func:`~ssme_detect.gap.diagnose_gap`)
sees the data, the nominal engine to re-run, and the sensor noise levels, and nothing
of the effect. From its fits the trial also reads the *leave-one-effect-out* answer:
the same decision with the true effect taken out of the library (the other
candidates' fits do not depend on the library), whose right answer is
``"unexplained"``.

Scores (:func:`score`): top-1 accuracy (the verdict names the true effect and its
channel; ``"ambiguous"`` counts only when the truth is among the tied candidates, and
how often that happens is reported) over the trials whose SNR reaches the detectability
threshold :data:`DETECTABLE_SNR`, and by SNR band; the confusion matrix (true effect x
answer); the magnitude error of correct answers against the hidden effect's first-order
equivalent (:func:`~ssme_detect.gap.hidden.equivalent`); the held-out shrink ratio of
every trial (1 where the answer adds nothing); and the rate of ``"unexplained"`` in the
leave-one-effect-out answers, with the number of those whose stand-in leaves every run
within 3 noise standard deviations (``withheld_inseparable``): no leftover test at the
diagnosis's default ``leftover_z`` (3) refuses such a stand-in, so one minus their share
is the most the rate can reach on those data with that setting
(``withheld_unexplained_ceiling``).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.validate import check_seed
from ssme_detect.engine.channels import COMMAND_INPUTS, SAMPLE_INTERVAL_S
from ssme_detect.gap.effects import EFFECTS
from ssme_detect.gap.hidden import HiddenEffect, design_position, equivalent, hidden_outputs

__all__ = [
    "DETECTABLE_SNR",
    "LIMITS",
    "SNR_RANGE",
    "SSME_EFFECTS",
    "TRIAL_EFFECTS",
    "TRIAL_SHAPES",
    "TrialSettings",
    "draw_effect",
    "gap_trials",
    "run_trial",
    "score",
]

INPUTS = COMMAND_INPUTS
OUTPUTS = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
#: The drawn SNR is log-uniform on this range (fixed before tuning).
SNR_RANGE = (0.25, 25.0)
#: Trials at or above this SNR count for the top-1 accuracy (see docs/gap.md).
DETECTABLE_SNR = 1.0
#: Physical limits of each hidden effect's parameter magnitude (bisection bounds).
LIMITS: dict[str, tuple[float, float]] = {
    "sensor-lag": (1e-3, 1.5),  # s
    "delay": (1e-3, 0.9),  # s
    "sensor-bias": (0.0, math.inf),  # linear: no bisection
    "sensor-drift": (0.0, math.inf),
    "sensor-gain": (0.0, 0.05),  # a 5 % span error at most
    "noise": (0.0, math.inf),
    "saturation": (1e-3, 2.0),  # margin inside the runs' extreme(s), in channel std
    "actuator-lag": (1e-3, 1.5),  # s
    "actuator-rate-limit": (2.0, 500.0),  # deg/s (SNR falls as the rate rises)
    "actuator-backlash": (1e-3, 2.0),  # deg
    "actuator-deadband": (1e-3, 2.0),  # deg
    "valve-characteristic": (1e-4, 0.3),  # exponent change
    "turbine-efficiency": (1e-4, 0.1),  # efficiency loss
    "inlet-pressure": (0.05, 20.0),  # psia
    "output-nonlinearity": (1e-3, 2.0),  # k of the sinh / asinh or exponential map
    "valve-characteristic:cubic": (1e-3, 3.0),  # k of the command's sinh / asinh map
    "level-lag": (1e-3, 1.5),  # s, at the top
}
#: The 14 effects of the SSME study (0.3's blind check: ``TrialSettings(effects="ssme")``).
SSME_EFFECTS = (
    "sensor-lag", "delay", "sensor-bias", "sensor-drift", "sensor-gain", "noise",
    "actuator-lag", "actuator-deadband", "actuator-backlash", "actuator-rate-limit",
    "valve-characteristic", "turbine-efficiency", "inlet-pressure", "saturation",
)  # fmt: skip
#: Effects the engine can hide (``stiffness`` needs a state-space simulator: not drawn).
TRIAL_EFFECTS = (*SSME_EFFECTS, "output-nonlinearity", "level-lag")
#: The shapes a hidden effect takes in the full check (one of them, uniformly; the first is
#: 0.3's where it had the effect).
TRIAL_SHAPES: dict[str, tuple[str, ...]] = {
    "saturation": ("top", "bottom", "both"),
    "valve-characteristic": ("linear", "cubic"),
    "output-nonlinearity": ("cubic", "quadratic"),
}
_SIGNED = {"sensor-bias", "sensor-drift", "sensor-gain", "valve-characteristic", "inlet-pressure",
           "output-nonlinearity"}  # fmt: skip
_LINEAR = {"sensor-bias", "sensor-drift", "sensor-gain"}


@dataclass(frozen=True)
class TrialSettings:
    """One trial's data: runs, their length and sample interval, and the fit grid."""

    n_runs: int = 6
    duration_s: float = 8.0
    dt: float = SAMPLE_INTERVAL_S
    n_grid: int = 11
    heldout_every: int = 3
    effects: str = "all"

    def __post_init__(self) -> None:
        if self.effects not in ("all", "ssme"):
            raise ConfigError(
                "TrialSettings.effects must be 'all' (every effect the engine can hide) or "
                "'ssme' (the study's 14, and only those as candidates); got "
                f"{describe(self.effects)}"
            )
        if not isinstance(self.n_runs, int) or self.n_runs < 3:
            raise ConfigError(
                f"TrialSettings.n_runs must be an integer >= 3; got {describe(self.n_runs)}"
            )
        if not self.duration_s >= 4.0:
            raise ConfigError(
                f"TrialSettings.duration_s must be >= 4 s; got {describe(self.duration_s)}"
            )
        if not isinstance(self.n_grid, int) or self.n_grid < 3:
            raise ConfigError(
                f"TrialSettings.n_grid must be an integer >= 3; got {describe(self.n_grid)}"
            )
        if not isinstance(self.heldout_every, int) or not 2 <= self.heldout_every <= self.n_runs:
            raise ConfigError(
                "TrialSettings.heldout_every must be an integer in [2, n_runs]; got "
                f"{self.heldout_every!r}"
            )


def _sigma() -> np.ndarray:
    from ssme_detect.engine.sensors import DEFAULT_NOISE

    return np.array([DEFAULT_NOISE[c] for c in OUTPUTS])


def draw_effect(
    rng: np.random.Generator, effects: Sequence[str] = TRIAL_EFFECTS
) -> tuple[str, str, float, float]:
    """Effect, channel, sign and target SNR of one trial (see the module notes)."""
    name = str(rng.choice(sorted(effects)))
    e = EFFECTS[name]
    if e.acts_on == "output":
        channel = str(rng.choice(OUTPUTS))
    elif e.acts_on == "input":
        channel = str(rng.choice(INPUTS))
    else:
        channel = "engine"
    sign = float(rng.choice([-1.0, 1.0])) if name in _SIGNED else 1.0
    snr = float(np.exp(rng.uniform(np.log(SNR_RANGE[0]), np.log(SNR_RANGE[1]))))
    return name, channel, sign, snr


def _profiles_commands(rng: np.random.Generator, s: TrialSettings) -> np.ndarray:
    from ssme_detect.engine.simulate import COLUMNS, Scenario, simulate_batch
    from ssme_detect.ssme.scenarios import random_profile

    profs = [
        random_profile(rng, s.duration_s, power=(67.0, 109.0), mr=(5.6, 6.4), n_segments=4)
        for _ in range(s.n_runs)
    ]
    batch = simulate_batch(
        [Scenario(p, seed=None, mode="replay") for p in profs], dt=s.dt, noise="none"
    )
    return np.asarray(batch.noise_free()[:, :, [COLUMNS.index(c) for c in INPUTS]])


def _snr(y: np.ndarray, y0: np.ndarray, sigma: np.ndarray) -> float:
    return float(np.max(np.sqrt(np.mean(((y - y0) / sigma) ** 2, axis=(0, 1)))))


def _calibrate(
    name: str,
    channel: str,
    sign: float,
    target: float,
    make: Callable[[HiddenEffect], np.ndarray],
    y0: np.ndarray,
    sigma: np.ndarray,
    commands: np.ndarray,
    shape: str = "",
) -> tuple[HiddenEffect, float]:
    """The hidden effect whose SNR is ``target`` (or the nearest its limits allow); a
    hidden full scale is set below the runs' simulated maximum of the channel."""
    if name == "noise":
        j = OUTPUTS.index(channel)
        return HiddenEffect(name, channel, target * float(sigma[j])), target
    if name in _LINEAR:
        unit = _snr(make(HiddenEffect(name, channel, sign)), y0, sigma)
        mag = target / unit
        hi = LIMITS[name][1]
        mag = min(mag, hi)
        return HiddenEffect(name, channel, sign * mag), mag * unit
    shape = shape or TRIAL_SHAPES.get(name, ("",))[0]  # 0.3's shape unless told
    lo, hi = LIMITS.get(f"{name}:{shape}", LIMITS[name])
    j = OUTPUTS.index(channel) if channel in OUTPUTS else 0
    yj = y0[..., j]
    scale = float(np.std(yj))
    top, bottom = float(np.max(yj)), float(np.min(yj))
    levels = {
        "saturation": (bottom, top),
        "output-nonlinearity": (float(np.mean(yj)), scale),
        "level-lag": (bottom, top),
    }.get(name, (0.0, 0.0))
    if name == "valve-characteristic" and shape == "cubic":
        q = INPUTS.index(channel)
        levels = (design_position(channel), float(np.ptp(commands[..., q])) or 1.0)

    def hidden(m: float) -> HiddenEffect:
        if name == "saturation":
            level = {"top": top - m * scale, "bottom": bottom + m * scale}.get(shape, m * scale)
            return HiddenEffect(name, channel, level, levels, shape)
        return HiddenEffect(name, channel, sign * m, levels, shape)

    def snr(m: float) -> float:
        return _snr(make(hidden(m)), y0, sigma)

    falling = name == "actuator-rate-limit"
    a, b = math.log(lo), math.log(hi)
    s_lo, s_hi = snr(lo), snr(hi)
    if falling:
        s_lo, s_hi = s_hi, s_lo
    if target >= s_hi:
        m = lo if falling else hi
        return hidden(m), snr(m)
    if target <= s_lo:
        m = hi if falling else lo
        return hidden(m), snr(m)
    for _ in range(18):  # log-bisection to 1e-5 of the range's decades
        mid = 0.5 * (a + b)
        s_mid = snr(math.exp(mid))
        if (s_mid < target) != falling:
            a = mid
        else:
            b = mid
    m = math.exp(0.5 * (a + b))
    return hidden(m), snr(m)


def _correct(
    truth: HiddenEffect, verdict: str, channel: str | None, tied: Sequence[dict[str, str]]
) -> bool:
    if verdict == "ambiguous":
        return {"effect": truth.effect, "channel": truth.channel} in list(tied)
    return verdict == truth.effect and channel == truth.channel


def run_trial(index: int, seed: int, settings: TrialSettings | None = None) -> dict[str, Any]:
    """Trial ``index`` of the campaign ``seed``: draw, make, diagnose, record (in one
    BLAS thread: trials run side by side in worker processes)."""
    from threadpoolctl import threadpool_limits

    check_seed("index", index)
    check_seed("seed", seed)
    with threadpool_limits(1):
        return _run_trial(index, seed, settings or TrialSettings())


def _run_trial(index: int, seed: int, s: TrialSettings) -> dict[str, Any]:
    from ssme_detect.core.intake import RealRuns
    from ssme_detect.engine.sensors import DEFAULT_NOISE
    from ssme_detect.gap.diagnosis import diagnose_gap
    from ssme_detect.gap.simulators import EngineSimulator

    rng = np.random.default_rng([seed, index])
    library = SSME_EFFECTS if s.effects == "ssme" else TRIAL_EFFECTS
    name, channel, sign, target = draw_effect(rng, library)
    u = _profiles_commands(rng, s)
    sigma = _sigma()
    sim = EngineSimulator(s.dt, OUTPUTS, INPUTS)
    y0 = sim(u)
    noise_rng = np.random.default_rng([seed, index, 1])

    def make(h: HiddenEffect) -> np.ndarray:
        return hidden_outputs(
            u, OUTPUTS, s.dt, h, list(sigma), np.random.default_rng([seed, index, 2])
        )

    # the hidden shape, drawn apart so that the other draws are 0.3's; 0.3's shape alone
    # in the study's own check
    shapes = TRIAL_SHAPES.get(name, ("",))
    shape = shapes[0]
    if s.effects == "all" and len(shapes) > 1:
        shape = str(np.random.default_rng([seed, index, 3]).choice(shapes))
    truth, snr = _calibrate(name, channel, sign, target, make, y0, sigma, u, shape)
    y = make(truth) + sigma * noise_rng.standard_normal(y0.shape)
    t = np.arange(u.shape[1]) * s.dt
    real = RealRuns(tuple(f"run{i}" for i in range(s.n_runs)), t, u, y, INPUTS, OUTPUTS)
    res = diagnose_gap(
        real,
        simulator=sim,
        engine=True,
        noise_var={c: DEFAULT_NOISE[c] ** 2 for c in OUTPUTS},
        heldout_every=s.heldout_every,
        pairs=False,
        n_grid=s.n_grid,
        exclude=[e for e in EFFECTS if e not in library]
        + (
            ["saturation:bottom", "saturation:both", "valve-characteristic:cubic"]
            if s.effects == "ssme"
            else []
        ),
    )
    att = res.attribution
    j = OUTPUTS.index(truth.channel) if truth.channel in OUTPUTS else 0
    if truth.effect == "valve-characteristic" and truth.shape != "cubic":
        ref = sim.design_inputs[truth.channel]
    elif truth.effect == "saturation" and truth.shape == "bottom":  # the simulated minimum
        ref = float(np.min(y0[..., j]))
    else:  # saturation's: the simulated maximum over the runs
        ref = float(np.max(y0[..., j]))
    eq = equivalent(truth, t, ref)
    mine = next(
        (f for f in att.ranking if (f.effect, f.channel) == (truth.effect, truth.channel)), None
    )
    chosen = next(
        (f for f in att.ranking if (f.effect, f.channel) == (att.verdict, att.verdict_channel)),
        None,
    )
    if att.verdict == "ambiguous":
        chosen = next((f for f in att.ranking if f.significant and f.adequate), None)
    withheld = att.without(truth.effect)
    return {
        "index": index,
        "truth": {**asdict(truth), "equivalent": eq},
        "snr": snr,
        "snr_target": target,
        "verdict": att.verdict,
        "verdict_channel": att.verdict_channel,
        "tied": att.tied,
        "correct": _correct(truth, att.verdict, att.verdict_channel, att.tied),
        "magnitude": None if mine is None else next(iter(mine.params.values())),
        "shrink_ratio": 1.0 if chosen is None else chosen.shrink_ratio,
        "withheld_verdict": withheld[0],
        "withheld_channel": withheld[1],
        "ranking": [f.to_dict() for f in att.ranking],
    }


def _stand_in(t: dict[str, Any]) -> dict[str, Any] | None:
    """The fit that answered a trial's leave-one-effect-out decision (the best tied one
    for "ambiguous"; None for "unexplained")."""
    if t["withheld_verdict"] == "unexplained":
        return None
    rest = [
        f
        for f in t.get("ranking", ())
        if f["effect"] != t["truth"]["effect"] and f["significant"] and f["adequate"]
    ]
    if t["withheld_verdict"] == "ambiguous":
        return max(rest, key=lambda f: f["evidence"]) if rest else None
    key = (t["withheld_verdict"], t.get("withheld_channel"))
    return next((f for f in rest if (f["effect"], f["channel"]) == key), None)


def _inseparable(t: dict[str, Any], z: float = 3.0) -> bool:
    """Whether the leave-one-effect-out stand-in leaves the held-out and the calibration
    runs within ``z`` noise standard deviations: no leftover test at ``z`` refuses it (an
    exact form that answered also left a white leftover, ``structure_z`` <= 3)."""
    f = _stand_in(t)

    def within(v: Any) -> bool:
        return v is not None and math.isfinite(v) and v <= z

    return f is not None and within(f.get("leftover_z")) and within(f.get("leftover_z_cal"))


def score(
    trials: Sequence[dict[str, Any]], detectable_snr: float = DETECTABLE_SNR
) -> dict[str, Any]:
    """The contract's scores (see the module notes) and their breakdowns."""
    above = [t for t in trials if t["snr"] >= detectable_snr]
    conf: dict[str, Counter[str]] = {}
    held: dict[str, Counter[str]] = {}
    for t in trials:
        conf.setdefault(t["truth"]["effect"], Counter())[t["verdict"]] += 1
    for t in above:  # what stood in for the withheld effect
        held.setdefault(t["truth"]["effect"], Counter())[t["withheld_verdict"]] += 1
    mag = [
        abs(t["magnitude"] - t["truth"]["equivalent"]) / abs(t["truth"]["equivalent"])
        for t in above
        if t["correct"] and t["magnitude"] is not None and t["truth"]["equivalent"] != 0
    ]

    def rate(sel: Sequence[dict[str, Any]], key: Callable[[dict[str, Any]], bool]) -> float | None:
        return float(np.mean([key(t) for t in sel])) if sel else None

    def right(t: dict[str, Any]) -> bool:
        return bool(t["correct"])

    def unexplained(t: dict[str, Any]) -> bool:
        return bool(t["withheld_verdict"] == "unexplained")

    inseparable = [t for t in above if _inseparable(t)]

    bands = [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 5.0), (5.0, math.inf)]
    by_band = {}
    for lo, hi in bands:
        sel = [t for t in trials if lo <= t["snr"] < hi]
        by_band[f"{lo:g}-{hi:g}"] = {
            "n": len(sel),
            "top1": rate(sel, right),
            "withheld_unexplained": rate(sel, unexplained),
        }
    amb = [t for t in trials if t["verdict"] == "ambiguous"]
    shrink = [t["shrink_ratio"] for t in trials]

    return {
        "top1_accuracy": rate(above, right),
        "withheld_unexplained_rate": rate(above, unexplained),
        "confusion": {k: dict(v) for k, v in sorted(conf.items())},
        "withheld_confusion": {k: dict(v) for k, v in sorted(held.items())},
        "median_shrink_ratio": float(np.median(shrink)) if shrink else None,
        "n_trials": len(trials),
        "detectable_snr": detectable_snr,
        "n_detectable": len(above),
        "top1_accuracy_all": rate(trials, right),
        "withheld_unexplained_rate_all": rate(trials, unexplained),
        "ambiguous": {"n": len(amb), "truth_tied": sum(bool(t["correct"]) for t in amb)},
        "magnitude_rel_error_median": float(np.median(mag)) if mag else None,
        "withheld_inseparable": len(inseparable),
        "withheld_unexplained_ceiling": (1.0 - len(inseparable) / len(above)) if above else None,
        "by_snr": by_band,
        "shrink_ratios": shrink,
    }


def gap_trials(
    n: int, seed: int = 0, *, n_jobs: int = 1, settings: TrialSettings | None = None
) -> dict[str, Any]:
    """Run ``n`` trials (over ``n_jobs`` processes) and score them; the per-trial records
    are under ``"trials"``."""
    if not isinstance(n, int) or n < 1:
        raise ConfigError(f"n must be an integer >= 1; got {describe(n)}")
    if not isinstance(n_jobs, int) or n_jobs < 1:
        raise ConfigError(f"n_jobs must be an integer >= 1; got {describe(n_jobs)}")
    check_seed("seed", seed)
    s = settings or TrialSettings()
    from ssme_detect.core.parallel import parallel_map

    trials = parallel_map(
        run_trial, [(i, seed, s) for i in range(n)], n_jobs=n_jobs, label="blind-check trials"
    )
    out = score(trials)
    out["seed"] = seed
    out["settings"] = asdict(s)
    out["trials"] = trials
    return out
