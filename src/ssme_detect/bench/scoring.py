"""Scoring a detector on the campaign: delays, misses, false alarms, ROC, per group of cases."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ssme_detect.bench.campaign import BenchCase, CampaignSettings
from ssme_detect.bench.metrics import detection_delays, garwood_rate, roc, summarise_delays
from ssme_detect.bench.results import DetectorScore
from ssme_detect.bench.runs import sensor_model
from ssme_detect.engine.plant import PAPER_OUTPUTS

__all__ = [
    "condition_groups",
    "finite_or_none",
    "group_summary",
    "loop_groups",
    "mode_groups",
    "noise_variance",
    "profile_groups",
    "score_detector",
    "severity_groups",
    "summaries",
]


def noise_variance(level: float) -> np.ndarray:
    noise = sensor_model(level).noise
    return np.array([noise[c] ** 2 for c in PAPER_OUTPUTS])


def finite_or_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _grouped(
    cases: Sequence[BenchCase], key: Callable[[BenchCase], str], *, stuck_only: bool = True
) -> dict[str, np.ndarray]:
    """Case indices by ``key(case)``, in first-seen order (stuck valves only by default)."""
    groups: dict[str, list[int]] = {}
    for c in cases:
        if c.is_stuck or not stuck_only:
            groups.setdefault(key(c), []).append(c.index)
    return {k: np.array(v) for k, v in groups.items()}


def severity_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    """Stuck-valve runs by deficit: ``"stuck:0.05deg"``, ..."""
    return _grouped(cases, lambda c: f"stuck:{c.severity:g}deg")


def mode_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    """Every fault run by mode: ``"opov-stuck"``, ``"ox-leak"``, ..."""
    return _grouped(cases, lambda c: c.label, stuck_only=False)


def loop_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    """Stuck-valve runs by loop: ``"stuck/replay"``, ``"stuck/closed"``."""
    return _grouped(cases, lambda c: f"stuck/{c.condition.mode}")


def condition_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    """Stuck-valve runs by loop and deficit: ``"replay:0.05deg"``, ``"closed:1deg"``, ..."""
    return _grouped(cases, lambda c: f"{c.condition.mode}:{c.severity:g}deg")


def profile_groups(cases: Sequence[BenchCase]) -> dict[str, np.ndarray]:
    """Stuck-valve runs by loop and profile: ``"replay:paper"``, ``"closed:steady:104"``, ..."""
    return _grouped(cases, lambda c: f"{c.condition.mode}:{c.condition.profile}")


def summaries(
    groups: dict[str, np.ndarray],
    delay: np.ndarray,
    binds: np.ndarray,
    oracle: np.ndarray | None = None,
) -> dict[str, dict[str, Any]]:
    """:func:`group_summary` of every group that has a binding run."""
    return {k: g for k, idx in groups.items() if (g := group_summary(delay, binds, idx, oracle))}


def group_summary(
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


def score_detector(
    name: str,
    parts: Sequence[Any],
    cases: Sequence[BenchCase],
    bind: np.ndarray,
    oracle_delay: np.ndarray,
    thresholds: dict[str, float],
    settings: CampaignSettings,
) -> tuple[DetectorScore, np.ndarray, dict[str, list[float]]]:
    restarted = sum(p.alarms[name] for p in parts)
    firing = settings.false_alarms == "firing"
    alarms = sum(p.alarmed_runs[name] for p in parts) if firing else restarted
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
    modes = {**mode_groups(cases), **loop_groups(cases)}
    by_sev = summaries(severity_groups(cases), delay, binds, oracle_delay)
    by_mode = summaries(modes, delay, binds, oracle_delay)
    by_cond = summaries(condition_groups(cases), delay, binds, oracle_delay)
    by_prof = summaries(profile_groups(cases), delay, binds, oracle_delay)
    score = DetectorScore(
        far_per_hour=rate.per_hour,
        far_ci=(rate.lo, rate.hi),
        false_alarms=int(alarms),
        restarted_alarms=int(restarted),
        median_delay_s=None if summ is None else summ.median_s,
        p95_delay_s=None if summ is None else summ.p95_s,
        missed_rate=1.0 if summ is None else summ.missed_rate,
        auc=auc,
        bound_delay_s=finite_or_none(bound),
        delay_to_bound=finite_or_none(ratio),
        early_alarm_runs=int(np.sum(early > 0)),
        thresholds=thresholds,
        by_severity=by_sev,
        by_mode=by_mode,
        by_condition=by_cond,
        by_profile=by_prof,
    )
    return score, delay, curve
