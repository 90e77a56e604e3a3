"""The benchmark's four steps, each over every condition of the campaign.

:func:`~ssme_detect.bench.benchmark.run_benchmark` calls them in order: :func:`simulate_runs`,
:func:`design_detectors_per_level`, :func:`calibrate_thresholds`, :func:`evaluate_runs`.
The parallel ones hand one task per condition (:mod:`~ssme_detect.bench.tasks`) to
:func:`~ssme_detect.bench.scheduling.map_conditions`, whose results come back in condition
order, so every pooled array below is in the same order whichever scheduler ran the tasks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ssme_detect.bench.campaign import PILOT_RUNS, BenchCase, CampaignSettings
from ssme_detect.bench.detectors import DetectorDesign, design_detectors
from ssme_detect.bench.runs import RunArrays
from ssme_detect.bench.scheduling import map_conditions
from ssme_detect.bench.scoring import noise_variance
from ssme_detect.bench.sources import (
    SourceModels,
    fit_conditional,
    fit_kalman,
    fit_request_error,
    pilot_residuals,
    residual_sources,
)
from ssme_detect.bench.tasks import (
    ConditionRuns,
    EvaluationPart,
    calibrate_condition,
    evaluate_condition,
    simulate_condition,
)
from ssme_detect.bench.thresholds import calibrate_threshold
from ssme_detect.detect.kalman_scheduled import ScheduledKalman
from ssme_detect.ident.linked import LinkedModel

__all__ = [
    "N_PILOT",
    "Calibration",
    "LevelDesigns",
    "calibrate_thresholds",
    "cases_by_condition",
    "design_detectors_per_level",
    "design_level",
    "evaluate_runs",
    "simulate_runs",
]

#: Pilot fault-free runs per condition on which the detectors are designed.
N_PILOT = PILOT_RUNS


@dataclass(frozen=True, eq=False)
class LevelDesigns:
    """What step 2 designed, per sensor-noise level of the campaign.

    Attributes
    ----------
    models
        The residual sources' models (the linked model and its fitted Kalman filter).
    designs
        Every detector designed on that level's pilot runs, in the same order at every level.
    kalman_q
        The Kalman filter's fitted :math:`q`, keyed ``"x<level>"``.
    """

    models: dict[float, SourceModels]
    designs: dict[float, list[DetectorDesign]]
    kalman_q: dict[str, float]


@dataclass(frozen=True, eq=False)
class Calibration:
    """What step 3 calibrated.

    Attributes
    ----------
    thresholds
        Per noise level, every detector's threshold for the target rate.
    hours
        The fault-free engine-hours the thresholds were calibrated on.
    counts
        Per noise level, every detector's calibration alarms at its threshold and the
        alarms allowed. Fewer than allowed means the statistic has an atom there (a
        deterministic or mostly-zero statistic): no threshold gives the target rate.
    """

    thresholds: dict[float, dict[str, float]]
    hours: float
    counts: dict[float, dict[str, tuple[int, int]]] = field(default_factory=dict)


def cases_by_condition(
    settings: CampaignSettings, cases: Sequence[BenchCase]
) -> dict[str, list[BenchCase]]:
    """The fault cases of each condition of the campaign.

    Parameters
    ----------
    settings
        The campaign.
    cases
        Its fault cases (:func:`~ssme_detect.bench.campaign.fault_cases`).

    Returns
    -------
    dict
        Condition key -> that condition's cases, in campaign order (empty where it has none).
    """
    return {c.key: [x for x in cases if x.condition == c] for c in settings.conditions()}


def simulate_runs(
    settings: CampaignSettings, by_cond: dict[str, list[BenchCase]], *, n_jobs: int
) -> list[ConditionRuns]:
    """Step 1: integrate each condition's fault-free run and its fault runs; draw pilot runs.

    Parameters
    ----------
    settings
        The campaign.
    by_cond
        Its fault cases per condition (:func:`cases_by_condition`).
    n_jobs
        joblib workers (-1: every core, or the Dask cluster's).

    Returns
    -------
    list of ConditionRuns
        One per condition, in the order of ``settings.conditions()``, with
        :data:`N_PILOT` pilot fault-free runs each.
    """
    return map_conditions(
        simulate_condition,
        [(c, i, by_cond[c.key], settings) for i, c in enumerate(settings.conditions())],
        n_jobs=n_jobs,
        label="simulate",
    )


def design_detectors_per_level(
    linked: LinkedModel, sims: Sequence[ConditionRuns], settings: CampaignSettings
) -> LevelDesigns:
    """Step 2: fit the Kalman filter's :math:`q` and design every detector, per noise level.

    A practitioner designs for the sensors at hand: each level's designs see only the pilot
    runs of that level's conditions, pooled after the burn-in.

    Parameters
    ----------
    linked
        The linked model every residual source is built on.
    sims
        Step 1's runs (:func:`simulate_runs`).
    settings
        The campaign.

    Returns
    -------
    LevelDesigns
        The source models, the designs and the fitted :math:`q` of every level.
    """
    models: dict[float, SourceModels] = {}
    designs: dict[float, list[DetectorDesign]] = {}
    kalman_q: dict[str, float] = {}
    for level in settings.noise_levels:
        pilots = [x.pilot for x in sims if x.condition.noise == level]
        kf, q = fit_kalman(linked, pilots, level)
        kalman_q[f"x{level:g}"] = q
        models[level], designs[level] = design_level(linked, pilots, kf, settings)
    return LevelDesigns(models=models, designs=designs, kalman_q=kalman_q)


def design_level(
    linked: LinkedModel,
    pilots: Sequence[RunArrays],
    kalman: ScheduledKalman,
    settings: CampaignSettings,
    *,
    request_error: bool = True,
) -> tuple[SourceModels, list[DetectorDesign]]:
    """One noise level's source models and designs from its pilot runs.

    The pilots' ``dy2`` is computed once for the request-driven prediction and the cells;
    ``request_error=False`` leaves the prediction out (``dy2c`` = the cells alone, what
    ``scripts/fault_free_peaks.py`` compares against).
    """
    dt, burn = settings.dt, settings.burn_in_s
    dy2 = pilot_residuals(linked, pilots, dt, burn)
    err = fit_request_error(linked, pilots, dt, burn, dy2=dy2) if request_error else None
    cond = fit_conditional(linked, pilots, dt, burn, err, dy2=dy2)
    models = SourceModels(linked, kalman, cond, err)
    srcs = [residual_sources(p, models, dt, burn) for p in pilots]
    pooled = {k: np.concatenate([x[k] for x in srcs]) for k in srcs[0]}
    designs = design_detectors(
        pooled, models, window=settings.glr_window, design_deficit_deg=settings.design_deficits
    )
    return models, designs


def _level_hours(settings: CampaignSettings) -> dict[float, float]:
    """The calibration engine-hours of each noise level (every condition has as many runs)."""
    conds = settings.conditions()
    n_valid = round(settings.duration_s / settings.dt) - round(settings.burn_in_s / settings.dt)
    per_cond_hours = settings.runs_per_condition("calibration") * n_valid * settings.dt / 3600.0
    return {
        lv: per_cond_hours * sum(1 for c in conds if c.noise == lv) for lv in settings.noise_levels
    }


def calibrate_thresholds(
    sims: Sequence[ConditionRuns],
    designed: LevelDesigns,
    settings: CampaignSettings,
    *,
    n_jobs: int,
) -> Calibration:
    """Step 3: calibrate every threshold on the calibration runs for the target rate.

    Each condition's task returns its runs' maxima and candidate alarms; the thresholds of a
    noise level are searched on the pooled parts of its conditions
    (:func:`~ssme_detect.bench.thresholds.calibrate_threshold`).

    Parameters
    ----------
    sims
        Step 1's runs.
    designed
        Step 2's designs.
    settings
        The campaign (its ``target_per_hour`` is the rate calibrated for).
    n_jobs
        joblib workers (-1: every core, or the Dask cluster's).

    Returns
    -------
    Calibration
        Every level's thresholds and the engine-hours they rest on.
    """
    level_hours = _level_hours(settings)
    parts = map_conditions(
        calibrate_condition,
        [
            (
                x.condition,
                x.index,
                x.truth,
                settings,
                designed.models[x.condition.noise],
                designed.designs[x.condition.noise],
                level_hours[x.condition.noise],
            )
            for x in sims
        ],
        n_jobs=n_jobs,
        label="calibrate",
    )
    thresholds: dict[float, dict[str, float]] = {}
    counts: dict[float, dict[str, tuple[int, int]]] = {}
    for level in settings.noise_levels:
        mine = [p for p, x in zip(parts, sims, strict=True) if x.condition.noise == level]
        thresholds[level] = {}
        counts[level] = {}
        for d in designed.designs[level]:
            th = calibrate_threshold(
                d,
                np.concatenate([p.maxima[d.name] for p in mine]),
                [p.candidates[d.name] for p in mine],
                target_per_hour=settings.target_per_hour,
                hours=sum(p.hours for p in mine),
                per_firing=settings.false_alarms == "firing",
            )
            thresholds[level][d.name] = th.value
            counts[level][d.name] = (th.count, th.allowed)
    hours = float(sum(p.hours for p in parts))
    return Calibration(thresholds=thresholds, hours=hours, counts=counts)


def evaluate_runs(
    sims: Sequence[ConditionRuns],
    by_cond: dict[str, list[BenchCase]],
    designed: LevelDesigns,
    calibration: Calibration,
    settings: CampaignSettings,
    *,
    n_jobs: int,
) -> list[EvaluationPart]:
    """Step 4: count false alarms on the counting runs and detections on the fault runs.

    The counting runs' seeds are disjoint from the calibration runs'; the oracle
    (:mod:`~ssme_detect.bench.oracle`) runs on the same fault runs beside the detectors.

    Parameters
    ----------
    sims
        Step 1's runs.
    by_cond
        The fault cases per condition (:func:`cases_by_condition`).
    designed
        Step 2's designs.
    calibration
        Step 3's thresholds.
    settings
        The campaign.
    n_jobs
        joblib workers (-1: every core, or the Dask cluster's).

    Returns
    -------
    list of EvaluationPart
        One per condition, in the order of ``sims``.
    """
    return map_conditions(
        evaluate_condition,
        [
            (
                x.condition,
                x.index,
                x.truth,
                x.faults,
                by_cond[x.condition.key],
                settings,
                designed.models[x.condition.noise],
                designed.designs[x.condition.noise],
                calibration.thresholds[x.condition.noise],
                noise_variance(x.condition.noise),
            )
            for x in sims
        ],
        n_jobs=n_jobs,
        label="evaluate",
    )
