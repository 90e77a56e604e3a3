"""The benchmark's units of work, one condition each, run by joblib or a Dask cluster.

Each function takes plain, picklable arguments and returns plain results, and limits
the BLAS thread pool to one thread, so its result is the same bit for bit whichever
worker, process or machine runs it (:mod:`ssme_detect.bench.benchmark` relies on that
for identical results across schedulers).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.bench.campaign import BenchCase, CampaignSettings, Condition, nominal_seeds
from ssme_detect.bench.detectors import DetectorDesign
from ssme_detect.bench.oracle import oracle_delays
from ssme_detect.bench.runs import RunArrays, fault_runs, nominal_runs, nominal_truth
from ssme_detect.bench.sources import SourceModels, residual_sources
from ssme_detect.bench.thresholds import allowed_alarms, run_maxima, top_runs

__all__ = [
    "CalibrationPart",
    "ConditionRuns",
    "EvaluationPart",
    "calibrate_condition",
    "evaluate_condition",
    "simulate_condition",
]


def _one_thread():  # type: ignore[no-untyped-def]
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


@dataclass(frozen=True, eq=False)
class ConditionRuns:
    """A condition's noise-free fault-free trajectory, its fault runs and a pilot set."""

    condition: Condition
    index: int
    truth: np.ndarray
    faults: RunArrays | None
    pilot: RunArrays


def simulate_condition(
    cond: Condition,
    index: int,
    cases: Sequence[BenchCase],
    settings: CampaignSettings,
) -> ConditionRuns:
    """Integrate the condition's fault-free run and its fault runs; draw the pilot runs
    (:data:`~ssme_detect.bench.campaign.PILOT_RUNS`) that the designs are fitted on."""
    with _one_thread():
        truth = nominal_truth(cond, settings)
        faults = fault_runs(cond, cases, settings, truth) if cases else None
        seeds = nominal_seeds(settings, "pilot", index)
        pilot = nominal_runs(cond, settings, seeds, truth)
    return ConditionRuns(cond, index, truth, faults, pilot)


@dataclass(frozen=True, eq=False)
class CalibrationPart:
    """One condition's share of a threshold calibration: every run's unrestarted maximum
    per design, the records of its top runs, and the valid hours."""

    maxima: dict[str, np.ndarray]
    candidates: dict[str, np.ndarray]
    hours: float


def _hours(src: np.ndarray, dt: float) -> float:
    return float(np.isfinite(src).all(axis=2).sum()) * dt / 3600.0


def calibrate_condition(
    cond: Condition,
    index: int,
    truth: np.ndarray,
    settings: CampaignSettings,
    models: SourceModels,
    designs: Sequence[DetectorDesign],
    total_hours: float,
) -> CalibrationPart:
    """Unrestarted maxima of every design on the condition's calibration runs."""
    with _one_thread():
        seeds = nominal_seeds(settings, "calibration", index)
        runs = nominal_runs(cond, settings, seeds, truth)
        src = residual_sources(runs, models, settings.dt, settings.burn_in_s)
        k = allowed_alarms(settings.target_per_hour, total_hours)
        maxima, cand = {}, {}
        for d in designs:
            m = run_maxima(d, src[d.source])
            maxima[d.name] = m
            # a count of one alarm per firing needs the maxima alone
            keep = top_runs(m, k) if settings.false_alarms == "restart" else np.zeros(0, int)
            cand[d.name] = src[d.source][keep]
        return CalibrationPart(maxima, cand, _hours(src["dy2"], settings.dt))


@dataclass(frozen=True, eq=False)
class EvaluationPart:
    """One condition's results at the calibrated thresholds.

    ``alarms``/``alarmed_runs``/``hours``/``nominal_scores``: counting runs (every alarm
    of the detector restarted after each, and the runs with at least one: the count when
    a false alarm ends the firing); ``first``/``early``/``scores``: fault runs (first alarm
    at or after binding, alarms before it, largest unrestarted statistic within the horizon
    after binding); ``oracle_*``: the oracle.
    """

    alarms: dict[str, int]
    alarmed_runs: dict[str, int]
    hours: float
    nominal_scores: dict[str, np.ndarray]
    first: dict[str, np.ndarray]
    early: dict[str, np.ndarray]
    scores: dict[str, np.ndarray]
    oracle_first: np.ndarray
    oracle_early: np.ndarray
    oracle_asymptotic_s: np.ndarray


def _fault_stats(
    d: DetectorDesign, threshold: float, src: np.ndarray, bind: np.ndarray, horizon: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    alarm = d.build(threshold).run(src).alarm
    stat = d.build(threshold, restart=False).run(src)
    first = np.full(src.shape[0], -1, dtype=np.intp)
    early = np.zeros(src.shape[0], dtype=np.intp)
    score = np.full(src.shape[0], np.nan)
    for i, b in enumerate(bind):
        if b < 0:
            continue
        idx = np.nonzero(alarm[i])[0]
        early[i] = int(np.sum(idx < b))
        after = idx[idx >= b]
        first[i] = int(after[0]) if after.size else -1
        window = slice(b, b + horizon + 1)  # a delay of exactly the horizon counts
        seg = np.where(stat.skipped[i, window], -np.inf, stat.statistic[i, window])
        score[i] = float(seg.max()) if seg.size else np.nan
    return first, early, score


def evaluate_condition(
    cond: Condition,
    index: int,
    truth: np.ndarray,
    faults: RunArrays | None,
    cases: Sequence[BenchCase],
    settings: CampaignSettings,
    models: SourceModels,
    designs: Sequence[DetectorDesign],
    thresholds: Mapping[str, float],
    noise_var: np.ndarray,
) -> EvaluationPart:
    """False alarms on the counting runs and detections on the fault runs."""
    with _one_thread():
        runs = nominal_runs(cond, settings, nominal_seeds(settings, "counting", index), truth)
        src = residual_sources(runs, models, settings.dt, settings.burn_in_s)
        alarms, alarmed, nominal_scores = {}, {}, {}
        for d in designs:
            fired = d.build(thresholds[d.name]).run(src[d.source]).n_alarms
            alarms[d.name] = int(fired.sum())
            alarmed[d.name] = int(np.count_nonzero(fired))
            nominal_scores[d.name] = run_maxima(d, src[d.source])
        hours = _hours(src["dy2"], settings.dt)
        first: dict[str, np.ndarray] = {}
        early: dict[str, np.ndarray] = {}
        scores: dict[str, np.ndarray] = {}
        empty = np.zeros(0, dtype=np.intp)
        o_first, o_early, o_asym = empty, empty, np.zeros(0)
        if faults is not None:
            fsrc = residual_sources(faults, models, settings.dt, settings.burn_in_s)
            horizon = round(settings.horizon_s / settings.dt)
            for d in designs:
                first[d.name], early[d.name], scores[d.name] = _fault_stats(
                    d, thresholds[d.name], fsrc[d.source], faults.bind, horizon
                )
            orc = oracle_delays(
                fsrc["oracle"],
                faults.y_true - faults.y_nominal[None],
                faults.bind,
                noise_var,
                dt=settings.dt,
                target_per_hour=settings.target_per_hour,
                nominal_hours=settings.nominal_hours,
                seeds=np.array([c.seed for c in cases]),
                per_firing=settings.false_alarms == "firing",
            )
            o_first, o_early, o_asym = orc.first_alarm, orc.early, orc.asymptotic_s
        return EvaluationPart(
            alarms, alarmed, hours, nominal_scores, first, early, scores, o_first, o_early, o_asym
        )
