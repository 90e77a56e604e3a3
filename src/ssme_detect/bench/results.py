"""The benchmark's result types: one detector's scores, and the whole campaign's."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ssme_detect.bench.campaign import CampaignSettings
from ssme_detect.bench.isolation import IsolationResult

__all__ = ["BenchmarkResult", "DetectorScore"]


@dataclass(frozen=True)
class DetectorScore:
    """One detector's scores (None where a value does not exist).

    ``false_alarms`` is counted as the campaign's ``false_alarms`` setting says (by
    default the fault-free firings a false alarm ended); ``restarted_alarms`` is every
    alarm of the detector restarted after each, at the same threshold;
    ``calibration_alarms`` is, per noise level, ``[alarms, allowed]`` on the calibration
    runs (fewer than allowed: the target is out of the statistic's reach).
    """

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
    by_condition: dict[str, dict[str, Any]] = field(default_factory=dict)
    by_profile: dict[str, dict[str, Any]] = field(default_factory=dict)
    restarted_alarms: int | None = None
    calibration_alarms: dict[str, list[int]] | None = None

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
            "restarted_alarms": self.restarted_alarms,
            "calibration_alarms": self.calibration_alarms,
            "early_alarm_runs": self.early_alarm_runs,
            "thresholds": self.thresholds,
            "by_severity": self.by_severity,
            "by_mode": self.by_mode,
            "by_condition": self.by_condition,
            "by_profile": self.by_profile,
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
