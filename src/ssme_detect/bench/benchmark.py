r"""The benchmark: every detector at one false-alarm rate on one campaign, and the oracle.

:func:`run_benchmark` runs a :class:`~ssme_detect.bench.campaign.CampaignSettings`
campaign in four steps (:mod:`~ssme_detect.bench.steps`), the parallel ones over the
campaign's conditions (joblib by default, or a Dask cluster):

1. integrate each condition's fault-free run and its fault runs, and draw pilot
   fault-free runs (:func:`~ssme_detect.bench.steps.simulate_runs`);
2. fit the Kalman filter's :math:`q` and design every detector on the pilot runs
   (per noise level: a practitioner designs for the sensors at hand;
   :func:`~ssme_detect.bench.steps.design_detectors_per_level`);
3. calibrate every threshold on the calibration runs for the target rate
   (:func:`~ssme_detect.bench.steps.calibrate_thresholds`, with
   :mod:`~ssme_detect.bench.thresholds`);
4. count false alarms on the counting runs (disjoint seeds), and detections on the
   fault runs, with the oracle (:mod:`~ssme_detect.bench.oracle`) beside them
   (:func:`~ssme_detect.bench.steps.evaluate_runs`).

The oracle's summary and every detector's scores (:mod:`~ssme_detect.bench.summary`), and the
classifier's isolation and severity (:mod:`~ssme_detect.bench.isolation`) complete the result.
Every task is deterministic and single-threaded, so the result depends on the settings alone,
not on the scheduler or the number of workers.
"""

from __future__ import annotations

import contextlib
import sys
import time
from typing import Any

from ssme_detect.bench.campaign import CampaignSettings, fault_cases
from ssme_detect.bench.isolation import isolation_benchmark
from ssme_detect.bench.results import BenchmarkResult, DetectorScore
from ssme_detect.bench.scheduling import CONNECT_TIMEOUT_S, scheduler_context
from ssme_detect.bench.steps import N_PILOT as N_PILOT  # it lived here before steps.py
from ssme_detect.bench.steps import (
    calibrate_thresholds,
    cases_by_condition,
    design_detectors_per_level,
    evaluate_runs,
    simulate_runs,
)
from ssme_detect.bench.summary import binding_samples, case_rows, score_detectors, score_oracle
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.progress import TextReporter, active_reporter, reporting
from ssme_detect.ssme.engine_residuals import default_linked_model

__all__ = [
    "CONNECT_TIMEOUT_S",  # re-exported: it lived here in 0.2
    "BenchmarkResult",
    "DetectorScore",
    "run_benchmark",
]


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
    s = _checked_settings(settings, n_jobs, scheduler)
    t0 = time.perf_counter()
    cases = fault_cases(s)
    by_cond = cases_by_condition(s, cases)
    # a scheduler that does not answer fails first, before the linked model is loaded
    with scheduler_context(scheduler), _progress_context(progress):
        linked = default_linked_model()
        jobs = n_jobs if scheduler is None else -1
        sims = simulate_runs(s, by_cond, n_jobs=jobs)  # step 1
        designed = design_detectors_per_level(linked, sims, s)  # step 2
        calibration = calibrate_thresholds(sims, designed, s, n_jobs=jobs)  # step 3
        evals = evaluate_runs(sims, by_cond, designed, calibration, s, n_jobs=jobs)  # step 4
    bind = binding_samples(sims)
    oracle = score_oracle(evals, cases, bind, s)
    names = [d.name for d in designed.designs[s.noise_levels[0]]]
    scored = score_detectors(
        names, evals, cases, bind, oracle, calibration.thresholds, s, calibration.counts
    )
    iso = isolation_benchmark(linked, s.n_isolation, seed=s.seed)
    return BenchmarkResult(
        settings=s,
        detectors=scored.scores,
        oracle=oracle.summary,
        isolation=iso,
        n_scenarios=len(cases),
        n_binding=int((bind >= 0).sum()),
        engine_hours=float(sum(e.hours for e in evals)),
        calibration_hours=calibration.hours,
        kalman_q=designed.kalman_q,
        cases=case_rows(cases, bind, s.dt),
        delays=scored.delays,
        roc_curves=scored.curves,
        wall_s=time.perf_counter() - t0,
    )


def _checked_settings(settings: Any, n_jobs: Any, scheduler: Any) -> CampaignSettings:
    """The campaign to run, once :func:`run_benchmark`'s arguments are checked.

    Parameters
    ----------
    settings, n_jobs, scheduler
        :func:`run_benchmark`'s arguments.

    Returns
    -------
    CampaignSettings
        ``settings``, or the quick campaign where it is ``None``.

    Raises
    ------
    ConfigError
        Naming the first argument that is not what :func:`run_benchmark` takes.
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
    return s


def _progress_context(progress: bool) -> contextlib.AbstractContextManager[Any]:
    """Where progress goes while the steps run.

    Parameters
    ----------
    progress
        Show it on stderr.

    Returns
    -------
    contextlib.AbstractContextManager
        A text reporter on stderr where ``progress`` is asked for and no reporter is
        installed yet; otherwise a context that changes nothing.
    """
    if progress and active_reporter() is None:
        return reporting(TextReporter(lambda m: print(m, file=sys.stderr, flush=True)))
    return contextlib.nullcontext()
