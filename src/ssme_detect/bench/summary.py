"""The campaign's evaluation gathered: the oracle's summary, every detector's scores, the cases.

:func:`~ssme_detect.bench.benchmark.run_benchmark` turns the evaluation parts of
:func:`~ssme_detect.bench.steps.evaluate_runs` into the fields of a
:class:`~ssme_detect.bench.results.BenchmarkResult` with these; each detector is scored by
:func:`~ssme_detect.bench.scoring.score_detector` against the oracle's delays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ssme_detect.bench.campaign import BenchCase, CampaignSettings
from ssme_detect.bench.metrics import detection_delays, summarise_delays
from ssme_detect.bench.results import DetectorScore
from ssme_detect.bench.scoring import (
    condition_groups,
    finite_or_none,
    loop_groups,
    mode_groups,
    profile_groups,
    score_detector,
    severity_groups,
    summaries,
)
from ssme_detect.bench.tasks import ConditionRuns, EvaluationPart

__all__ = [
    "DetectorScores",
    "OracleScore",
    "binding_samples",
    "case_rows",
    "score_detectors",
    "score_oracle",
]


@dataclass(frozen=True, eq=False)
class OracleScore:
    """The oracle on the fault runs.

    Attributes
    ----------
    summary
        Its delays and misses overall, per mode and per severity (the result's ``oracle``).
    delay
        Its delay on every fault run (s; ``nan`` where it missed or the fault never binds),
        the bound each detector's delays are compared with.
    """

    summary: dict[str, Any]
    delay: np.ndarray


@dataclass(frozen=True, eq=False)
class DetectorScores:
    """Every detector scored on the campaign, in design order.

    Attributes
    ----------
    scores
        Each detector's :class:`~ssme_detect.bench.results.DetectorScore`.
    delays
        Each fault run's delay (s, ``None`` where missed), the oracle's first.
    curves
        Each detector's ROC curve (``fpr``, ``tpr``).
    """

    scores: dict[str, DetectorScore]
    delays: dict[str, list[float | None]]
    curves: dict[str, dict[str, list[float]]]


def binding_samples(sims: Sequence[ConditionRuns]) -> np.ndarray:
    """The sample at which each fault run's fault binds (-1: never), in case order.

    Parameters
    ----------
    sims
        Step 1's runs (:func:`~ssme_detect.bench.steps.simulate_runs`).

    Returns
    -------
    numpy.ndarray
        One integer per fault case of the campaign.
    """
    return np.concatenate([x.faults.bind for x in sims if x.faults is not None])


def score_oracle(
    evals: Sequence[EvaluationPart],
    cases: Sequence[BenchCase],
    bind: np.ndarray,
    settings: CampaignSettings,
) -> OracleScore:
    """The oracle's delays and misses on the runs whose fault binds, overall and per group.

    Parameters
    ----------
    evals
        Step 4's parts (:func:`~ssme_detect.bench.steps.evaluate_runs`).
    cases
        The campaign's fault cases.
    bind
        Their binding samples (:func:`binding_samples`).
    settings
        The campaign (its sample interval and horizon).

    Returns
    -------
    OracleScore
        The summary the result reports and the per-run delays.
    """
    o_first = np.concatenate([e.oracle_first for e in evals])
    o_delay, _ = detection_delays(o_first, bind, settings.dt, settings.horizon_s)
    o_asym = np.concatenate([e.oracle_asymptotic_s for e in evals])
    binds = bind >= 0
    o_sum = summarise_delays(o_delay[binds]) if binds.any() else None
    summary = {
        "by_mode": summaries({**mode_groups(cases), **loop_groups(cases)}, o_delay, binds),
        "by_severity": summaries(severity_groups(cases), o_delay, binds),
        "by_condition": summaries(condition_groups(cases), o_delay, binds),
        "by_profile": summaries(profile_groups(cases), o_delay, binds),
        "median_delay_s": None if o_sum is None else o_sum.median_s,
        "p95_delay_s": None if o_sum is None else o_sum.p95_s,
        "missed_rate": None if o_sum is None else o_sum.missed_rate,
        "asymptotic_median_delay_s": finite_or_none(float(np.nanmedian(o_asym)))
        if np.isfinite(o_asym).any()
        else None,
        "note": "first-order asymptotic delay ln(ARL0)/K, for reference only",
    }
    return OracleScore(summary=summary, delay=o_delay)


def score_detectors(
    names: Sequence[str],
    evals: Sequence[EvaluationPart],
    cases: Sequence[BenchCase],
    bind: np.ndarray,
    oracle: OracleScore,
    thresholds: dict[float, dict[str, float]],
    settings: CampaignSettings,
    counts: dict[float, dict[str, tuple[int, int]]] | None = None,
) -> DetectorScores:
    """Score every detector: false alarms, delays against the oracle's, misses, ROC.

    Parameters
    ----------
    names
        The detectors, in design order.
    evals
        Step 4's parts.
    cases
        The campaign's fault cases.
    bind
        Their binding samples (:func:`binding_samples`).
    oracle
        The oracle's score (:func:`score_oracle`).
    thresholds
        Per noise level, every detector's threshold (step 3's).
    settings
        The campaign.
    counts
        Per noise level, every detector's calibration alarms and the alarms allowed
        (step 3's), kept in each score.

    Returns
    -------
    DetectorScores
        The scores, the per-run delays (the oracle's first) and the ROC curves.
    """
    scores: dict[str, DetectorScore] = {}
    delays: dict[str, list[float | None]] = {"oracle": [finite_or_none(v) for v in oracle.delay]}
    curves: dict[str, dict[str, list[float]]] = {}
    for name in names:
        per_level = {f"x{lv:g}": thresholds[lv][name] for lv in settings.noise_levels}
        sc, dl, cv = score_detector(name, evals, cases, bind, oracle.delay, per_level, settings)
        if counts is not None:
            cal = {f"x{lv:g}": list(counts[lv][name]) for lv in settings.noise_levels}
            sc = replace(sc, calibration_alarms=cal)
        scores[name] = sc
        delays[name] = [finite_or_none(v) for v in dl]
        curves[name] = cv
    return DetectorScores(scores=scores, delays=delays, curves=curves)


def case_rows(cases: Sequence[BenchCase], bind: np.ndarray, dt: float) -> list[dict[str, Any]]:
    """The table of fault cases the result carries (the report's plots read it).

    Parameters
    ----------
    cases
        The campaign's fault cases.
    bind
        Their binding samples (:func:`binding_samples`).
    dt
        The sample interval (s).

    Returns
    -------
    list of dict
        One row per case: index, condition, label, severity, unit, onset, binding time
        (``None``: never binds) and seed.
    """
    return [
        {
            "index": c.index,
            "condition": c.condition.key,
            "label": c.label,
            "severity": c.severity,
            "unit": c.unit,
            "onset_s": c.onset_s,
            "bind_s": None if b < 0 else float(b) * dt,
            "seed": c.seed,
        }
        for c, b in zip(cases, bind, strict=True)
    ]
