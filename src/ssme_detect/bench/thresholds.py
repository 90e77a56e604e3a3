r"""Thresholds for a false-alarm rate per engine-hour, calibrated exactly and cheaply.

With :math:`T` hours of fault-free calibration running and a target of :math:`\lambda`
alarms per hour, at most :math:`k = \lfloor \lambda T \rfloor` alarms may fire; the
threshold is the smallest :math:`h` at which the detector, restarted after each alarm,
fires at most :math:`k` times over the calibration runs (the rule of
:func:`~ssme_detect.detect.calibrate.calibrate_rate`).

A detector restarted after each alarm and the same detector never restarted follow the
same path up to the first alarm, and that first alarm comes when the statistic first
reaches :math:`h`. A run can therefore alarm at :math:`h` at all only if its
*unrestarted* maximum :math:`M_i` reaches :math:`h`. Let :math:`M_{(k+1)}` be the
:math:`(k+1)`-th largest maximum: at or below it more than :math:`k` runs alarm, so
:math:`h > M_{(k+1)}`, and only the runs with :math:`M_i \ge M_{(k+1)}` (at most
:math:`k + 1` plus ties) can alarm at any admissible :math:`h`. The bisection runs on
those few runs alone, and
its answer is that of a bisection over every run. The search itself is the library's one
threshold calibrator, :func:`~ssme_detect.detect.calibrate.threshold_for_alarms`; this module
only feeds it the benchmark's runs, whose maxima are computed part by part.

Where a false alarm ends the firing (``CampaignSettings.false_alarms == "firing"``), a run
alarms at :math:`h` exactly when :math:`M_i \ge h` and at most once, so the count is
:math:`\#\{i : M_i \ge h\}` and no search is needed: the smallest threshold with at most
:math:`k` alarms lies just above :math:`M_{(k+1)}` (:func:`firing_threshold`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.bench.detectors import DetectorDesign
from ssme_detect.core.errors import DataError
from ssme_detect.detect.calibrate import allowed_alarms as _allowed
from ssme_detect.detect.calibrate import threshold_for_alarms

__all__ = [
    "Threshold",
    "allowed_alarms",
    "calibrate_threshold",
    "firing_threshold",
    "run_maxima",
    "top_runs",
]


@dataclass(frozen=True)
class Threshold:
    """A calibrated threshold and what it gave on the calibration runs."""

    value: float
    count: int
    allowed: int
    hours: float


def allowed_alarms(target_per_hour: float, hours: float) -> int:
    """:math:`\\lfloor \\lambda T \\rfloor`, the alarms the calibration runs may hold."""
    return _allowed(target_per_hour, hours)


def run_maxima(design: DetectorDesign, source: np.ndarray) -> np.ndarray:
    """Largest unrestarted statistic of each run ``(R,)`` (``-inf`` for an empty run)."""
    res = design.build(1.0, restart=False).run(source)
    stat = np.where(res.skipped, -np.inf, res.statistic)
    return stat.max(axis=1)


def top_runs(maxima: np.ndarray, k: int) -> np.ndarray:
    """Indices of the runs whose maximum is among the ``k + 1`` largest (ties kept)."""
    m = np.asarray(maxima, dtype=np.float64)
    if m.size <= k + 1:
        return np.arange(m.size)
    cut = np.partition(m, m.size - (k + 1))[m.size - (k + 1)]
    return np.nonzero(m >= cut)[0]


def firing_threshold(maxima: np.ndarray, k: int) -> tuple[float, int]:
    r"""The smallest threshold at which at most ``k`` runs reach it, and how many do.

    .. math:: h = \min\{h : \#\{i : M_i \ge h\} \le k\} = M_{(k+1)}^{+},

    the next float above the :math:`(k+1)`-th largest maximum (every run alarms at most
    once: a false alarm ends the firing), and never below :math:`10^{-9}` (with at most
    ``k`` runs, or a cut at :math:`-\infty`, any threshold will do and that floor is
    returned).

    Parameters
    ----------
    maxima
        Unrestarted maximum of each run ``(R,)`` (``-inf`` for a run without a valid
        sample).
    k
        Runs allowed to alarm.

    Returns
    -------
    tuple
        The threshold and the number of runs whose maximum reaches it.
    """
    m = np.asarray(maxima, dtype=np.float64)
    if m.size <= k:
        h = 1e-9
    else:
        cut = float(np.partition(m, m.size - (k + 1))[m.size - (k + 1)])
        h = max(float(np.nextafter(cut, np.inf)), 1e-9) if np.isfinite(cut) else 1e-9
    return h, int(np.sum(m >= h))


def calibrate_threshold(
    design: DetectorDesign,
    maxima: np.ndarray,
    candidates: Sequence[np.ndarray],
    *,
    target_per_hour: float,
    hours: float,
    iterations: int = 60,
    per_firing: bool = False,
) -> Threshold:
    """The smallest threshold with at most :func:`allowed_alarms` false alarms.

    Parameters
    ----------
    design
        The detector.
    maxima
        Unrestarted maxima of *every* calibration run (:func:`run_maxima`).
    candidates
        Source records ``(R_i, N, p)`` holding at least every run among the
        ``k + 1`` largest maxima (:func:`top_runs` of each part).
    target_per_hour, hours
        Target rate and the calibration runs' valid hours.
    iterations
        Bisection steps of the restarted count's search.
    per_firing
        Count at most one alarm per run (a false alarm ends the firing;
        :func:`firing_threshold`, exact, no search and no candidates needed) instead of
        every alarm of the detector restarted after each.
    """
    k = allowed_alarms(target_per_hour, hours)
    m = np.asarray(maxima, dtype=np.float64)
    if m.size == 0 or not np.isfinite(m.max()):
        raise DataError(f"{design.name}: the calibration runs hold no valid sample")
    if per_firing:
        value, count = firing_threshold(m, k)
        return Threshold(value, count, k, hours)
    pool = [c for c in candidates if c.shape[0]]
    if not pool:
        raise DataError(f"{design.name}: no candidate runs to calibrate on")
    value, count = threshold_for_alarms(
        design.build, np.concatenate(pool), m, k, iterations=iterations
    )
    return Threshold(value, count, k, hours)
