r"""The benchmark on any plant: each detector at one false-alarm rate, on injected faults.

:func:`plant_benchmark` takes any :class:`~ssme_detect.core.plant.Plant` (the process) and a
:class:`~ssme_detect.workflow.model.PlantModel` (the model the detectors read residuals of;
the plant itself when it is one, or a model identified from its records, which then
carries its model error into the benchmark). In three disjoint sets of runs, each excited
by random-hold PRBS about the model's operating input :math:`\bar u`
(:func:`~ssme_detect.ident.excitation.prbs`, levels :math:`\bar u \pm a`) and measured
with white sensor noise of standard deviation ``noise_sd``:

1. **calibration**: ``n_runs`` normal runs; every detector of
   :data:`~ssme_detect.workflow.detection.DETECTORS` is calibrated on them to the target
   rate (:func:`~ssme_detect.workflow.detection.calibrate_records`);
2. **false alarms**: ``n_runs`` fresh normal runs; the alarms per scored sample, with the
   exact binomial (Clopper-Pearson) interval, and per hour with Garwood's;
3. **faults**: ``n_runs`` runs per :class:`InjectedFault`, a step of ``size`` added from
   an onset :math:`k_0` drawn uniformly in :math:`[N/4, N/2)` to a sensor (the measured
   output) or an actuator (the input the plant receives; the detector sees the command).
   A run is detected when an alarm falls within ``horizon`` samples from :math:`k_0`
   (:math:`k_0 \le k < k_0 + H`); its delay is the first such alarm minus :math:`k_0`; a run
   without one is missed; alarms before :math:`k_0` are counted as early alarms. Without
   a horizon any fault would be "detected" by the false alarms that follow it; the chance
   that false alarms alone fall within it, :math:`1 - (1 - \hat p)^H` with :math:`\hat p`
   the measured rate per sample, is reported beside the detected share
   (:attr:`PlantDetectorScore.chance_within_horizon`).

The intervals on the false-alarm rate treat the scored samples as independent trials
(Clopper-Pearson) and the alarms as a Poisson count (Garwood). Alarms of sequential
detectors, or on a residual that is correlated over a few samples (the deadbeat filter's
is a moving average of order :math:`\mu`), cluster, so both intervals are narrower than
the truth for them; for ``chi2`` on white residuals they are exact.

Each set draws its excitation, noise and onsets from its own
:class:`numpy.random.SeedSequence` child of ``seed``, so the false-alarm count is made on
records independent of the calibration, and the whole benchmark is reproducible from one
integer. Unlike the SSME campaign (:func:`~ssme_detect.bench.benchmark.run_benchmark`:
throttle profiles, closed loop, stuck valves and the oracle), nothing here knows the plant.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import beta

from ssme_detect.bench.metrics import RateEstimate, garwood_rate
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.plant import Plant
from ssme_detect.core.progress import stage
from ssme_detect.ident.excitation import prbs
from ssme_detect.workflow.detection import DETECTORS, calibrate_records, detect_records
from ssme_detect.workflow.model import RESIDUALS, PlantModel
from ssme_detect.workflow.records import Records

__all__ = [
    "FaultScore",
    "InjectedFault",
    "PlantBenchmarkResult",
    "PlantDetectorScore",
    "check_faults",
    "per_channel",
    "plant_benchmark",
]

_KINDS = ("sensor", "actuator")


@dataclass(frozen=True)
class InjectedFault:
    """A step fault: ``size`` (the channel's units) added to a sensor or an actuator.

    Attributes
    ----------
    kind
        ``"sensor"`` (an output channel, as measured) or ``"actuator"`` (an input channel,
        as the plant receives it).
    channel
        The output or input's name.
    size
        The step, non-zero and finite.
    """

    kind: str
    channel: str
    size: float

    @classmethod
    def parse(cls, spec: str, *, name: str = "faults") -> InjectedFault:
        """``"KIND:CHANNEL:SIZE"``, e.g. ``"sensor:p1:0.5"``."""
        parts = [p.strip() for p in spec.split(":")] if isinstance(spec, str) else []
        try:
            size = float(parts[2]) if len(parts) == 3 else None
        except ValueError:
            size = None
        if size is None:
            raise ConfigError(
                f"{name} entries must be KIND:CHANNEL:SIZE (e.g. sensor:p1:0.5); got "
                f"{describe(spec)}"
            )
        return cls(parts[0], parts[1], size)

    @property
    def label(self) -> str:
        """``"kind:channel:size"`` (the size to 12 significant digits)."""
        return f"{self.kind}:{self.channel}:{self.size:.12g}"


@dataclass(frozen=True)
class FaultScore:
    """One detector on the runs of one fault.

    Attributes
    ----------
    n_runs, missed
        Fault runs, and those without an alarm within the horizon from the onset.
    delays
        Samples from the onset to the first alarm within the horizon, per detected run.
    early_alarms
        Alarms before the onset, over all the runs (false alarms while still normal).
    """

    n_runs: int
    missed: int
    delays: tuple[int, ...]
    early_alarms: int

    @property
    def missed_share(self) -> float:
        """Share of the runs missed."""
        return self.missed / self.n_runs

    @property
    def median_delay(self) -> float | None:
        """Median delay [samples] of the detected runs (None if none was)."""
        return float(np.median(self.delays)) if self.delays else None

    def to_dict(self, dt: float) -> dict[str, Any]:
        """Plain JSON values, delays also in seconds."""
        med = self.median_delay
        return {
            "n_runs": self.n_runs,
            "missed": self.missed,
            "missed_share": self.missed_share,
            "median_delay_samples": med,
            "median_delay_s": None if med is None else med * dt,
            "early_alarms": self.early_alarms,
        }


@dataclass(frozen=True)
class PlantDetectorScore:
    """One detector's false alarms on fresh normal runs and its score on every fault.

    Attributes
    ----------
    detector
        One of :data:`~ssme_detect.workflow.detection.DETECTORS`.
    threshold
        Its calibrated threshold.
    alarms, samples
        Alarms on the false-alarm set, and its scored samples.
    far_per_sample
        ``alarms / samples``, with its Clopper-Pearson 95 % interval ``far_interval``.
    far_per_hour
        The same alarms per hour of running, Garwood interval.
    faults
        Per fault label, its :class:`FaultScore`.
    horizon
        Samples from the onset within which an alarm counts as a detection.
    """

    detector: str
    threshold: float
    alarms: int
    samples: int
    far_per_sample: float
    far_interval: tuple[float, float]
    far_per_hour: RateEstimate
    faults: dict[str, FaultScore]
    horizon: int

    @property
    def chance_within_horizon(self) -> float:
        r"""Chance that false alarms alone fall within the horizon: :math:`1-(1-\hat p)^H`."""
        return float(1.0 - (1.0 - self.far_per_sample) ** self.horizon)


@dataclass(frozen=True)
class PlantBenchmarkResult:
    """What :func:`plant_benchmark` measured; ``to_dict`` is the JSON of the command."""

    scores: list[PlantDetectorScore]
    dt: float
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values."""
        return {
            "settings": self.settings,
            "dt_s": self.dt,
            "detectors": [
                {
                    "detector": s.detector,
                    "threshold": s.threshold,
                    "false_alarms": {
                        "alarms": s.alarms,
                        "samples": s.samples,
                        "per_sample": s.far_per_sample,
                        "per_sample_95": list(s.far_interval),
                        "per_hour": s.far_per_hour.per_hour,
                        "per_hour_95": [s.far_per_hour.lo, s.far_per_hour.hi],
                    },
                    "horizon_samples": s.horizon,
                    "chance_within_horizon": s.chance_within_horizon,
                    "faults": {k: f.to_dict(self.dt) for k, f in s.faults.items()},
                }
                for s in self.scores
            ],
        }

    def markdown(self) -> str:
        """One row per detector: false alarms, then missed share and median delay per fault."""
        labels = list(self.scores[0].faults) if self.scores else []
        head = ["detector", "false alarms / sample (95 %)", "chance in horizon"]
        head += [f"`{lab}` missed, median delay [s]" for lab in labels]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for s in self.scores:
            lo, hi = s.far_interval
            row = [
                s.detector,
                f"{s.far_per_sample:.4f} ({lo:.4f}-{hi:.4f})",
                f"{s.chance_within_horizon:.2f}",
            ]
            for lab in labels:
                f = s.faults[lab]
                med = f.median_delay
                delay = "-" if med is None else f"{med * self.dt:.3g}"
                row.append(f"{f.missed}/{f.n_runs}, {delay}")
            lines.append("| " + " | ".join(row) + " |")
        return "\n".join(lines)


def check_faults(
    faults: Sequence[InjectedFault | str], model: PlantModel, *, name: str = "faults"
) -> list[InjectedFault]:
    """``faults`` as :class:`InjectedFault`, each on a channel of ``model``; ConfigError
    naming ``name`` otherwise."""
    out: list[InjectedFault] = []
    for f in faults:
        if not isinstance(f, InjectedFault):
            f = InjectedFault.parse(f, name=name)
        if f.kind not in _KINDS:
            raise ConfigError(
                f"{name}: a fault's kind must be 'sensor' or 'actuator'; got {describe(f.kind)}"
            )
        names = model.outputs if f.kind == "sensor" else model.inputs
        if f.channel not in names:
            raise ConfigError(
                f"{name}: a {f.kind} fault's channel must be one of {list(names)}; got "
                f"{describe(f.channel)}"
            )
        if not (np.isfinite(f.size) and f.size != 0):
            raise ConfigError(f"{name}: a fault's size must be finite and non-zero; got {f.size!r}")
        out.append(f)
    if not out:
        raise ConfigError(f"{name} must name at least one fault; got none")
    labels = [f.label for f in out]
    dup = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dup:
        raise ConfigError(f"{name} names the faults {dup} more than once")
    return out


def per_channel(value: Any, channels: Sequence[str], *, name: str) -> np.ndarray:
    """One finite value > 0 per channel (one value for all); ConfigError naming ``name``."""
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (len(channels),)).copy()
    except (TypeError, ValueError):
        arr = None
    if arr is None or not np.all(np.isfinite(arr) & (arr > 0)):
        raise ConfigError(
            f"{name} must be one finite value > 0, or one per channel {list(channels)}; got "
            f"{describe(value)}"
        )
    return arr


def _check_pair(plant: Any, model: Any, plant_name: str, model_name: str) -> None:
    if not isinstance(plant, Plant):
        raise ConfigError(f"{plant_name} must implement the Plant protocol; got {describe(plant)}")
    if not isinstance(model, PlantModel):
        raise ConfigError(f"{model_name} must be a PlantModel; got {describe(model)}")
    if (tuple(plant.input_names), tuple(plant.output_names)) != (model.inputs, model.outputs):
        raise ConfigError(
            f"{model_name}'s channels {list(model.inputs)} -> {list(model.outputs)} must be "
            f"{plant_name}'s {list(plant.input_names)} -> {list(plant.output_names)}"
        )
    if abs(float(plant.dt) - model.dt) > 1e-3 * model.dt:
        raise ConfigError(
            f"{model_name} is sampled every {model.dt:g} s and {plant_name} every "
            f"{float(plant.dt):g} s"
        )
    if not model.inputs:
        raise ConfigError(
            f"{model_name} has no inputs: the benchmark excites the plant through them"
        )


def _count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}; got {describe(value)}")
    return int(value)


def _excitation(
    rng: np.random.Generator, u0: np.ndarray, amp: np.ndarray, n_runs: int, n_samples: int
) -> np.ndarray:
    return np.stack(
        [u0 + prbs(n_samples, u0.size, amp, lead_in=10, rng=rng) for _ in range(n_runs)]
    )


def _records(name: str, u: np.ndarray, y: np.ndarray, model: PlantModel) -> Records:
    n_runs, n = u.shape[:2]
    return Records(
        names=tuple(f"{name}{k}" for k in range(n_runs)),
        u=u,
        y=y,
        inputs=model.inputs,
        outputs=model.outputs,
        dt=model.dt,
        lengths=(n,) * n_runs,
    )


def plant_benchmark(
    plant: Plant,
    model: PlantModel,
    faults: Sequence[InjectedFault | str],
    *,
    noise_sd: float | Sequence[float] | np.ndarray,
    amplitude: float | Sequence[float] | np.ndarray,
    detectors: Sequence[str] = DETECTORS,
    rate: float = 0.01,
    per: str = "sample",
    n_runs: int = 10,
    n_samples: int = 1000,
    horizon: int = 20,
    residual: str = "filter",
    seed: int = 0,
    plant_name: str = "plant",
    model_name: str = "model",
) -> PlantBenchmarkResult:
    """Every detector at one false-alarm rate on faults injected into ``plant`` (module notes).

    Parameters
    ----------
    plant
        The process.
    model
        The model the detectors read residuals of (same channels and sample interval).
    faults
        :class:`InjectedFault` or ``"KIND:CHANNEL:SIZE"`` strings.
    noise_sd
        White sensor noise per output (one value for all), in the outputs' units.
    amplitude
        PRBS level about the operating input, per input (one for all).
    detectors
        Which of :data:`~ssme_detect.workflow.detection.DETECTORS`.
    rate, per
        The false-alarm rate every detector is calibrated to, per ``"sample"`` or ``"hour"``.
    n_runs, n_samples
        Runs per set (calibration, false alarms, each fault) and their length.
    horizon
        Samples from the onset within which an alarm is a detection (module notes).
    residual
        ``"filter"`` (eq. 11) or ``"model"`` (eq. 12).
    seed
        Of the whole benchmark.
    plant_name, model_name
        How errors name the plant and the model (the command line's options).
    """
    _check_pair(plant, model, plant_name, model_name)
    fault_list = check_faults(faults, model)
    sd = per_channel(noise_sd, model.outputs, name="noise_sd")
    kinds = tuple(detectors)
    for d in kinds:
        if d not in DETECTORS:
            raise ConfigError(f"detectors must be among {list(DETECTORS)}; got {describe(d)}")
    if not kinds or len(set(kinds)) != len(kinds):
        raise ConfigError(f"detectors must name distinct detectors; got {describe(detectors)}")
    n_runs = _count("n_runs", n_runs, 1)
    mu = model.model.structure.mu
    n_samples = _count("n_samples", n_samples, 4 * (mu + 10))
    horizon = _count("horizon", horizon, 1)
    seed = _count("seed", seed, 0)
    if per not in ("sample", "hour"):
        raise ConfigError(f"per must be 'sample' or 'hour'; got {describe(per)}")
    if residual not in RESIDUALS:
        raise ConfigError(f"residual must be 'filter' or 'model'; got {describe(residual)}")
    scored = n_runs * (n_samples - mu)
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not np.isfinite(rate):
        raise ConfigError(f"rate must be a false-alarm rate > 0 (per {per}); got {describe(rate)}")
    per_sample = rate if per == "sample" else rate * model.dt / 3600.0
    if not 0 < per_sample < 1:
        raise ConfigError(f"rate must be a false-alarm rate > 0 (per {per}); got {describe(rate)}")
    if per_sample * scored < 1:
        raise ConfigError(
            f"rate {rate:g} per {per} allows no alarm over the {scored} scored samples of a set "
            "(n_runs x n_samples): give more or longer runs, or a higher rate"
        )
    u0 = model.model.operating_point[1]
    amp = per_channel(amplitude, model.inputs, name="amplitude")
    seeds = np.random.SeedSequence(seed).spawn(2 + len(fault_list))

    def normal(child: np.random.SeedSequence, name: str) -> Records:
        rng = np.random.default_rng(child)
        u = _excitation(rng, u0, amp, n_runs, n_samples)
        y = np.asarray(plant.simulate(u, rng=rng), dtype=np.float64)
        return _records(name, u, y + sd * rng.standard_normal(y.shape), model)

    stage(f"normal runs: {n_runs} to calibrate, {n_runs} to count false alarms")
    cal, fresh = normal(seeds[0], "calibration"), normal(seeds[1], "normal")
    stage(f"fault runs: {n_runs} per fault, {len(fault_list)} faults")
    fault_sets: list[tuple[InjectedFault, np.ndarray, Records]] = []
    for f, child in zip(fault_list, seeds[2:], strict=True):
        rng = np.random.default_rng(child)
        u = _excitation(rng, u0, amp, n_runs, n_samples)
        onset = rng.integers(n_samples // 4, n_samples // 2, size=n_runs)
        step = (np.arange(n_samples)[None, :] >= onset[:, None]) * f.size
        u_true = u.copy()
        if f.kind == "actuator":
            u_true[..., model.inputs.index(f.channel)] += step
        y = np.asarray(plant.simulate(u_true, rng=rng), dtype=np.float64)
        y = y + sd * rng.standard_normal(y.shape)
        if f.kind == "sensor":
            y[..., model.outputs.index(f.channel)] += step
        fault_sets.append((f, onset, _records(f"fault{len(fault_sets)}-", u, y, model)))
    hours = n_runs * (n_samples - mu) * model.dt / 3600.0
    scores = []
    for kind in kinds:
        stage(f"{kind}: calibrating at {rate:g} per {per}, then scoring")
        det = calibrate_records(model, cal, detector=kind, rate=rate, per=per, residual=residual)
        runs, _ = detect_records(model, det, fresh)
        count = sum(len(r.alarms) for r in runs)
        samples = n_runs * (n_samples - mu)
        lo = float(beta.ppf(0.025, count, samples - count + 1)) if count else 0.0
        hi = float(beta.ppf(0.975, count + 1, samples - count)) if count < samples else 1.0
        by_fault = {}
        for f, onset, rec in fault_sets:
            f_runs, _ = detect_records(model, det, rec)
            delays, early = [], 0
            for r, k0 in zip(f_runs, onset, strict=True):
                hits = np.asarray(r.alarms, dtype=np.int64)
                early += int(np.sum(hits < k0))
                within = hits[(hits >= k0) & (hits < k0 + horizon)]
                if within.size:
                    delays.append(int(within[0] - k0))
            by_fault[f.label] = FaultScore(n_runs, n_runs - len(delays), tuple(delays), early)
        scores.append(
            PlantDetectorScore(
                detector=kind,
                threshold=float(det.calibration["threshold"]),
                alarms=count,
                samples=samples,
                far_per_sample=count / samples,
                far_interval=(lo, hi),
                far_per_hour=garwood_rate(count, hours),
                faults=by_fault,
                horizon=horizon,
            )
        )
    settings = {
        "faults": [f.label for f in fault_list],
        "noise_sd": sd.tolist(),
        "amplitude": amp.tolist(),
        "rate": rate,
        "per": per,
        "n_runs": n_runs,
        "n_samples": n_samples,
        "horizon_samples": horizon,
        "residual": residual,
        "seed": seed,
    }
    return PlantBenchmarkResult(scores, model.dt, settings)
