r"""The benchmark: every detector at one false-alarm rate on one campaign, and the oracle.

:func:`run_benchmark` runs a :class:`~ssme_detect.bench.campaign.CampaignSettings`
campaign in four steps, each parallel over the campaign's conditions (joblib by
default, or a Dask cluster):

1. integrate each condition's fault-free run and its fault runs, and draw pilot
   fault-free runs;
2. fit the Kalman filter's :math:`q` and design every detector on the pilot runs
   (per noise level: a practitioner designs for the sensors at hand);
3. calibrate every threshold on the calibration runs for the target rate
   (:mod:`~ssme_detect.bench.thresholds`);
4. count false alarms on the counting runs (disjoint seeds), and detections on the
   fault runs, with the oracle (:mod:`~ssme_detect.bench.oracle`) beside them.

The classifier's isolation and severity (:mod:`~ssme_detect.bench.isolation`) complete
the result. Every task is deterministic and single-threaded, so the result depends on
the settings alone, not on the scheduler or the number of workers.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssme_detect.bench.campaign import BenchCase, CampaignSettings
from ssme_detect.bench.detectors import DetectorDesign, design_detectors
from ssme_detect.bench.isolation import IsolationResult, isolation_benchmark
from ssme_detect.bench.metrics import detection_delays, garwood_rate, roc, summarise_delays
from ssme_detect.bench.runs import sensor_model
from ssme_detect.bench.sources import SourceModels, fit_kalman, residual_sources
from ssme_detect.bench.tasks import calibrate_condition, evaluate_condition, simulate_condition
from ssme_detect.bench.thresholds import calibrate_threshold
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.progress import TextReporter, active_reporter, reporting, track
from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.ssme.engine_residuals import default_linked_model

__all__ = ["BenchmarkResult", "DetectorScore", "run_benchmark"]

#: Pilot fault-free runs per condition on which the detectors are designed.
N_PILOT = 12


@dataclass(frozen=True)
class DetectorScore:
    """One detector's scores (None where a value does not exist)."""

    far_per_hour: float
    far_ci: tuple[float, float]
    false_alarms: int
    median_delay_s: float | None
    p95_delay_s: float | None
    missed_rate: float
    auc: float | None
    bound_delay_s: float | None
    delay_to_bound: float | None
    early_alarm_runs: int
    thresholds: dict[str, float]
    by_severity: dict[str, dict[str, Any]]
    by_mode: dict[str, dict[str, Any]]

    def to_dict(self) -> dict[str, Any]:
        """Plain form (the JSON contract's fields first)."""
        return {
            "far_per_hour": self.far_per_hour,
            "median_delay_s": self.median_delay_s,
            "p95_delay_s": self.p95_delay_s,
            "missed_rate": self.missed_rate,
            "auc": self.auc,
            "bound_delay_s": self.bound_delay_s,
            "delay_to_bound": self.delay_to_bound,
            "far_ci_per_hour": list(self.far_ci),
            "false_alarms": self.false_alarms,
            "early_alarm_runs": self.early_alarm_runs,
            "thresholds": self.thresholds,
            "by_severity": self.by_severity,
            "by_mode": self.by_mode,
        }


@dataclass(frozen=True)
class BenchmarkResult:
    """Everything :func:`run_benchmark` measured."""

    settings: CampaignSettings
    detectors: dict[str, DetectorScore]
    oracle: dict[str, Any]
    isolation: IsolationResult
    n_scenarios: int
    n_binding: int
    engine_hours: float
    calibration_hours: float
    kalman_q: dict[str, float]
    cases: list[dict[str, Any]] = field(repr=False)
    delays: dict[str, list[float | None]] = field(repr=False)
    roc_curves: dict[str, dict[str, list[float]]] = field(repr=False)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of ``ssme-detect benchmark``."""
        iso = self.isolation
        return {
            "detectors": {k: v.to_dict() for k, v in self.detectors.items()},
            "isolation": {
                "accuracy": iso.accuracy,
                "confusion": iso.confusion,
                "baseline": "sklearn MLPClassifier(32)",
                "baseline_accuracy": iso.baseline_accuracy,
                "baseline_confusion": iso.baseline_confusion,
                "n_test": iso.n_test,
            },
            "severity": {
                "mae_deg": iso.mae_deg,
                "baseline": "sklearn MLPRegressor(32) per valve",
                "baseline_mae_deg": iso.baseline_mae_deg,
            },
            "n_scenarios": self.n_scenarios,
            "engine_hours": self.engine_hours,
            "calibration_hours": self.calibration_hours,
            "n_binding": self.n_binding,
            "oracle": self.oracle,
            "kalman_q": self.kalman_q,
            "settings": self.settings.to_dict(),
            "wall_s": self.wall_s,
        }


# -- scheduling --------------------------------------------------------------------------
@contextlib.contextmanager
def _scheduler(scheduler: Any) -> Iterator[Any]:
    """``None``: joblib's processes; ``"local:N"``: a Dask LocalCluster of N workers;
    ``"tcp://..."``: that Dask scheduler; a ``distributed.Client``: that client."""
    if scheduler is None:
        yield None
        return
    try:
        import joblib
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError(
            "scheduler needs dask.distributed (pip install 'ssme-detect[cluster]')"
        ) from None
    if isinstance(scheduler, Client):
        with joblib.parallel_config(backend="dask"):
            yield scheduler
        return
    if not isinstance(scheduler, str):
        raise ConfigError(
            f"scheduler must be 'local:N', a 'tcp://host:port' address or a Client; got "
            f"{describe(scheduler)}"
        )
    if scheduler.startswith("local:"):
        try:
            n = int(scheduler.split(":", 1)[1])
        except ValueError:
            n = 0
        if n < 1:
            raise ConfigError(
                f"scheduler 'local:N' needs N >= 1 workers; got {describe(scheduler)}"
            )
        with (
            LocalCluster(n_workers=n, threads_per_worker=1, dashboard_address=None) as cluster,
            Client(cluster) as client,
            joblib.parallel_config(backend="dask"),
        ):
            yield client
        return
    if not scheduler.startswith("tcp://"):
        raise ConfigError(
            f"scheduler must be 'local:N' or a 'tcp://host:port' address; got {describe(scheduler)}"
        )
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(
            f"scheduler {scheduler!r} did not answer within {CONNECT_TIMEOUT_S:g} s "
            f"({type(exc).__name__}); is a Dask scheduler listening there?"
        ) from None
    with client, joblib.parallel_config(backend="dask"):
        yield client


CONNECT_TIMEOUT_S = 5.0
"""How long a ``tcp://`` Dask scheduler has to answer before the benchmark gives up."""


def _map(
    fn: Callable[..., Any],
    args: Sequence[tuple[Any, ...]],
    *,
    n_jobs: int,
    label: str,
) -> list[Any]:
    from joblib import Parallel, delayed

    # results arrive in submission order, one per condition, as the workers finish them
    gen = Parallel(n_jobs=n_jobs, return_as="generator")(delayed(fn)(*a) for a in args)
    return list(track(gen, label, total=len(args)))


def _noise_var(level: float) -> np.ndarray:
    noise = sensor_model(level).noise
    return np.array([noise[c] ** 2 for c in PAPER_OUTPUTS])


# -- assembly -------------------------------------------------------------------------------
def _opt(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _severity_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    groups: dict[str, list[int]] = {}
    for c in cases:
        if c.is_stuck:
            groups.setdefault(f"stuck:{c.severity:g}deg", []).append(c.index)
    return {k: np.array(v) for k, v in groups.items()}


def _mode_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    groups: dict[str, list[int]] = {}
    for c in cases:
        groups.setdefault(c.label, []).append(c.index)
    return {k: np.array(v) for k, v in groups.items()}


def _loop_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    groups: dict[str, list[int]] = {}
    for c in cases:
        if c.is_stuck:
            groups.setdefault(f"stuck/{c.condition.mode}", []).append(c.index)
    return {k: np.array(v) for k, v in groups.items()}


def _group_summary(
    delay: np.ndarray, binds: np.ndarray, idx: np.ndarray, oracle: np.ndarray | None = None
) -> dict[str, Any] | None:
    """Delays of the runs ``idx`` that bind; with the oracle's delays, also
    ``delay_to_bound`` on the runs both detect (medians over each one's own detections
    cover different runs: the oracle detects more of the faintest faults)."""
    idx = idx[binds[idx]]
    if not idx.size:
        return None
    s = summarise_delays(delay[idx])
    out: dict[str, Any] = {"n": s.n, "median_delay_s": s.median_s, "p95_delay_s": s.p95_s,
                           "missed_rate": s.missed_rate}  # fmt: skip
    if oracle is not None:
        pair = idx[np.isfinite(delay[idx]) & np.isfinite(oracle[idx])]
        ref = float(np.median(oracle[pair])) if pair.size else 0.0
        out["delay_to_bound"] = float(np.median(delay[pair])) / ref if ref > 0 else None
    return out


def _score(
    name: str,
    parts: Sequence[Any],
    cases: Sequence[BenchCase],
    bind: np.ndarray,
    oracle_delay: np.ndarray,
    thresholds: dict[str, float],
    settings: CampaignSettings,
) -> tuple[DetectorScore, np.ndarray, dict[str, list[float]]]:
    alarms = sum(p.alarms[name] for p in parts)
    hours = sum(p.hours for p in parts)
    rate = garwood_rate(int(alarms), hours)
    first = np.concatenate([p.first.get(name, np.zeros(0, np.intp)) for p in parts])
    early = np.concatenate([p.early.get(name, np.zeros(0, np.intp)) for p in parts])
    scores = np.concatenate([p.scores.get(name, np.zeros(0)) for p in parts])
    nominal = np.concatenate([p.nominal_scores[name] for p in parts])
    delay, _ = detection_delays(first, bind, settings.dt, settings.horizon_s)
    binds = bind >= 0
    summ = summarise_delays(delay[binds]) if binds.any() else None
    ok = binds & np.isfinite(scores)
    auc = None
    curve: dict[str, list[float]] = {"fpr": [], "tpr": []}
    if ok.any():
        fpr, tpr, _, a = roc(scores[ok], nominal[np.isfinite(nominal)])
        auc, curve = a, {"fpr": fpr.tolist(), "tpr": tpr.tolist()}
    both = binds & np.isfinite(delay) & np.isfinite(oracle_delay)
    bound = float(np.median(oracle_delay[both])) if both.any() else math.nan
    ratio = float(np.median(delay[both])) / bound if both.any() and bound > 0 else math.nan
    by_sev = {
        k: g
        for k, idx in _severity_groups(cases).items()
        if (g := _group_summary(delay, binds, idx, oracle_delay)) is not None
    }
    by_mode = {
        k: g
        for k, idx in [*_mode_groups(cases).items(), *_loop_groups(cases).items()]
        if (g := _group_summary(delay, binds, idx, oracle_delay)) is not None
    }
    score = DetectorScore(
        far_per_hour=rate.per_hour,
        far_ci=(rate.lo, rate.hi),
        false_alarms=int(alarms),
        median_delay_s=None if summ is None else summ.median_s,
        p95_delay_s=None if summ is None else summ.p95_s,
        missed_rate=1.0 if summ is None else summ.missed_rate,
        auc=auc,
        bound_delay_s=_opt(bound),
        delay_to_bound=_opt(ratio),
        early_alarm_runs=int(np.sum(early > 0)),
        thresholds=thresholds,
        by_severity=by_sev,
        by_mode=by_mode,
    )
    return score, delay, curve


def run_benchmark(
    settings: CampaignSettings | None = None,
    *,
    n_jobs: int = -1,
    scheduler: Any = None,
    progress: bool = False,
) -> BenchmarkResult:
    """Run the campaign ``settings`` (the quick one by default); see the module notes.

    Parameters
    ----------
    settings
        The campaign.
    n_jobs
        joblib workers (-1: every core); with a Dask ``scheduler``, the cluster's.
    scheduler
        ``None`` (joblib), ``"local:N"`` (a Dask LocalCluster of N workers),
        ``"tcp://host:port"`` or a ``distributed.Client``.
    progress
        Report progress on stderr (one line per stage with the time left), unless a
        reporter is installed already (:func:`ssme_detect.core.progress.reporting`, as the
        command line does).
    """
    s = settings if settings is not None else CampaignSettings.quick()
    if not isinstance(s, CampaignSettings):
        raise ConfigError(f"settings must be a CampaignSettings; got {describe(settings)}")
    if not isinstance(n_jobs, int) or isinstance(n_jobs, bool) or n_jobs == 0 or n_jobs < -1:
        raise ConfigError(
            f"n_jobs must be -1 (every core) or an integer >= 1; got {describe(n_jobs)}"
        )
    if isinstance(scheduler, str) and not scheduler.startswith(("local:", "tcp://")):
        raise ConfigError(
            f"scheduler must be 'local:N' or a 'tcp://host:port' address; got {describe(scheduler)}"
        )
    t0 = time.perf_counter()
    from ssme_detect.bench.campaign import fault_cases

    conds = s.conditions()
    cases = fault_cases(s)
    by_cond = {c.key: [x for x in cases if x.condition == c] for c in conds}

    report_ctx: Any = contextlib.nullcontext()
    if progress and active_reporter() is None:
        import sys

        report_ctx = reporting(TextReporter(lambda m: print(m, file=sys.stderr, flush=True)))
    with _scheduler(scheduler), report_ctx:  # a scheduler that does not answer fails first
        linked = default_linked_model()
        jobs = n_jobs if scheduler is None else -1
        sims = _map(
            simulate_condition,
            [(c, i, by_cond[c.key], s, N_PILOT) for i, c in enumerate(conds)],
            n_jobs=jobs,
            label="simulate",
        )
        models: dict[float, SourceModels] = {}
        designs: dict[float, list[DetectorDesign]] = {}
        kalman_q: dict[str, float] = {}
        for level in s.noise_levels:
            pilots = [x.pilot for x in sims if x.condition.noise == level]
            kf, q = fit_kalman(linked, pilots, level)
            kalman_q[f"x{level:g}"] = q
            models[level] = SourceModels(linked, kf)
            srcs = [residual_sources(p, models[level], s.dt, s.burn_in_s) for p in pilots]
            pooled = {k: np.concatenate([x[k] for x in srcs]) for k in srcs[0]}
            designs[level] = design_detectors(
                pooled, models[level], window=s.glr_window, design_deficit_deg=s.design_deficit_deg
            )
        n_valid = round(s.duration_s / s.dt) - round(s.burn_in_s / s.dt)
        per_cond_hours = s.runs_per_condition() * n_valid * s.dt / 3600.0
        level_hours = {
            lv: per_cond_hours * sum(1 for c in conds if c.noise == lv) for lv in s.noise_levels
        }
        parts = _map(
            calibrate_condition,
            [
                (
                    x.condition,
                    x.index,
                    x.truth,
                    s,
                    models[x.condition.noise],
                    designs[x.condition.noise],
                    level_hours[x.condition.noise],
                )
                for x in sims
            ],
            n_jobs=jobs,
            label="calibrate",
        )
        thresholds: dict[float, dict[str, float]] = {}
        for level in s.noise_levels:
            mine = [p for p, x in zip(parts, sims, strict=True) if x.condition.noise == level]
            thresholds[level] = {}
            for d in designs[level]:
                th = calibrate_threshold(
                    d,
                    np.concatenate([p.maxima[d.name] for p in mine]),
                    [p.candidates[d.name] for p in mine],
                    target_per_hour=s.target_per_hour,
                    hours=sum(p.hours for p in mine),
                )
                thresholds[level][d.name] = th.value
        evals = _map(
            evaluate_condition,
            [
                (
                    x.condition,
                    x.index,
                    x.truth,
                    x.faults,
                    by_cond[x.condition.key],
                    s,
                    models[x.condition.noise],
                    designs[x.condition.noise],
                    thresholds[x.condition.noise],
                    _noise_var(x.condition.noise),
                )
                for x in sims
            ],
            n_jobs=jobs,
            label="evaluate",
        )
    bind = np.concatenate([x.faults.bind for x in sims if x.faults is not None])
    o_first = np.concatenate([e.oracle_first for e in evals])
    o_delay, _ = detection_delays(o_first, bind, s.dt, s.horizon_s)
    o_asym = np.concatenate([e.oracle_asymptotic_s for e in evals])
    binds = bind >= 0
    o_sum = summarise_delays(o_delay[binds]) if binds.any() else None
    oracle = {
        "by_mode": {
            k: g
            for k, idx in [*_mode_groups(cases).items(), *_loop_groups(cases).items()]
            if (g := _group_summary(o_delay, binds, idx)) is not None
        },
        "by_severity": {
            k: g
            for k, idx in _severity_groups(cases).items()
            if (g := _group_summary(o_delay, binds, idx)) is not None
        },
        "median_delay_s": None if o_sum is None else o_sum.median_s,
        "p95_delay_s": None if o_sum is None else o_sum.p95_s,
        "missed_rate": None if o_sum is None else o_sum.missed_rate,
        "asymptotic_median_delay_s": _opt(float(np.nanmedian(o_asym)))
        if np.isfinite(o_asym).any()
        else None,
        "note": "first-order asymptotic delay ln(ARL0)/K, for reference only",
    }
    names = [d.name for d in designs[s.noise_levels[0]]]
    scores: dict[str, DetectorScore] = {}
    delays: dict[str, list[float | None]] = {"oracle": [_opt(v) for v in o_delay]}
    curves: dict[str, dict[str, list[float]]] = {}
    for name in names:
        per_level = {f"x{lv:g}": thresholds[lv][name] for lv in s.noise_levels}
        sc, dl, cv = _score(name, evals, cases, bind, o_delay, per_level, s)
        scores[name] = sc
        delays[name] = [_opt(v) for v in dl]
        curves[name] = cv
    iso = isolation_benchmark(linked, s.n_isolation, seed=s.seed)
    case_rows = [
        {
            "index": c.index,
            "condition": c.condition.key,
            "label": c.label,
            "severity": c.severity,
            "unit": c.unit,
            "onset_s": c.onset_s,
            "bind_s": None if b < 0 else float(b) * s.dt,
            "seed": c.seed,
        }
        for c, b in zip(cases, bind, strict=True)
    ]
    return BenchmarkResult(
        settings=s,
        detectors=scores,
        oracle=oracle,
        isolation=iso,
        n_scenarios=len(cases),
        n_binding=int(binds.sum()),
        engine_hours=float(sum(e.hours for e in evals)),
        calibration_hours=float(sum(p.hours for p in parts)),
        kalman_q=kalman_q,
        cases=case_rows,
        delays=delays,
        roc_curves=curves,
        wall_s=time.perf_counter() - t0,
    )
