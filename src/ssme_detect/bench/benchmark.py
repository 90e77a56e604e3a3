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
import time
from typing import Any

import numpy as np

from ssme_detect.bench.campaign import CampaignSettings
from ssme_detect.bench.detectors import DetectorDesign, design_detectors
from ssme_detect.bench.isolation import isolation_benchmark
from ssme_detect.bench.metrics import detection_delays, summarise_delays
from ssme_detect.bench.results import BenchmarkResult, DetectorScore
from ssme_detect.bench.scheduling import CONNECT_TIMEOUT_S, map_conditions, scheduler_context
from ssme_detect.bench.scoring import (
    finite_or_none,
    group_summary,
    loop_groups,
    mode_groups,
    noise_variance,
    score_detector,
    severity_groups,
)
from ssme_detect.bench.sources import SourceModels, fit_kalman, residual_sources
from ssme_detect.bench.tasks import calibrate_condition, evaluate_condition, simulate_condition
from ssme_detect.bench.thresholds import calibrate_threshold
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.progress import TextReporter, active_reporter, reporting
from ssme_detect.ssme.engine_residuals import default_linked_model

__all__ = [
    "CONNECT_TIMEOUT_S",  # re-exported: it lived here in 0.2
    "BenchmarkResult",
    "DetectorScore",
    "run_benchmark",
]

#: Pilot fault-free runs per condition on which the detectors are designed.
N_PILOT = 12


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
    with scheduler_context(scheduler), report_ctx:  # a scheduler that does not answer fails first
        linked = default_linked_model()
        jobs = n_jobs if scheduler is None else -1
        sims = map_conditions(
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
        parts = map_conditions(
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
        evals = map_conditions(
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
                    noise_variance(x.condition.noise),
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
            for k, idx in [*mode_groups(cases).items(), *loop_groups(cases).items()]
            if (g := group_summary(o_delay, binds, idx)) is not None
        },
        "by_severity": {
            k: g
            for k, idx in severity_groups(cases).items()
            if (g := group_summary(o_delay, binds, idx)) is not None
        },
        "median_delay_s": None if o_sum is None else o_sum.median_s,
        "p95_delay_s": None if o_sum is None else o_sum.p95_s,
        "missed_rate": None if o_sum is None else o_sum.missed_rate,
        "asymptotic_median_delay_s": finite_or_none(float(np.nanmedian(o_asym)))
        if np.isfinite(o_asym).any()
        else None,
        "note": "first-order asymptotic delay ln(ARL0)/K, for reference only",
    }
    names = [d.name for d in designs[s.noise_levels[0]]]
    scores: dict[str, DetectorScore] = {}
    delays: dict[str, list[float | None]] = {"oracle": [finite_or_none(v) for v in o_delay]}
    curves: dict[str, dict[str, list[float]]] = {}
    for name in names:
        per_level = {f"x{lv:g}": thresholds[lv][name] for lv in s.noise_levels}
        sc, dl, cv = score_detector(name, evals, cases, bind, o_delay, per_level, s)
        scores[name] = sc
        delays[name] = [finite_or_none(v) for v in dl]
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
