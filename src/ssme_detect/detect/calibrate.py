r"""Thresholds for a target false-alarm rate, per sample or per hour, calibrated on records.

A per-sample false-alarm probability, or an ARL0 computed for i.i.d. residuals, is not the
rate a detector has when successive residuals are correlated (deadbeat residuals are
moving-average correlated, model residuals more so). :func:`calibrate_rate` runs the
detector, restarting after each alarm, over fault-free records and finds the smallest
threshold whose alarm count, over the scored samples, is at most the allowed count

.. math::
    k = \lfloor \lambda E \rfloor, \qquad
    E = \begin{cases} n_\text{valid} & \text{per sample} \\
                      n_\text{valid}\,\Delta t / 3600\ \text{s/h} & \text{per hour,}
        \end{cases}

with :math:`n_\text{valid}` the samples without a dropout in the scored range
``samples=(first, last)`` of every record (the detector runs from each record's start, so
the samples before ``first`` warm it up). The count is a Poisson variable: with
:math:`n` alarms in exposure :math:`E` the rate's standard error is :math:`\sqrt{n}/E`, so
the records must hold many expected alarms for the calibration to mean anything
(at least 3 are required).

The search needs no bracket. A detector restarted after each alarm and the same detector
never restarted follow the same path up to the first alarm, which comes when the
statistic first reaches :math:`h`; so a record can alarm at :math:`h` at all only if its
*unrestarted* maximum :math:`M_i` (up to ``last``) reaches :math:`h`. Above the largest
maximum nothing alarms; with no scoring window, at or below the :math:`(k+1)`-th largest
more than :math:`k` records alarm, so :math:`h > M_{(k+1)}`. The bisection between the two
runs only on the records whose maximum reaches its current lower end, few of them once
the end has risen (this is exact: its answer is that of a bisection over every record).
The statistic path must not depend on the threshold (true of every detector here: the
threshold only decides when to alarm); a ``make`` that breaks this is refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_positive, real_array
from ssme_detect.detect.base import SequentialDetector

__all__ = [
    "PER",
    "FalseAlarmRate",
    "RateCalibration",
    "allowed_alarms",
    "calibrate_rate",
    "false_alarm_rate",
    "run_maxima",
    "threshold_for_alarms",
]

PER = ("sample", "hour")
_MIN_EXPECTED = 3.0


def allowed_alarms(target: float, exposure: float) -> int:
    """:math:`\\lfloor \\lambda E \\rfloor`, the alarms the calibration records may hold."""
    return math.floor(target * exposure + 1e-9)


def _window(samples: Any, n_samples: int) -> tuple[int, int]:
    if samples is None:
        return 0, n_samples
    try:
        first, last = (int(v) for v in samples)
    except (TypeError, ValueError):
        raise ConfigError(
            f"samples must be a pair (first, last); got {describe(samples)}"
        ) from None
    if first < 0:
        first += n_samples
    if last <= 0:
        last += n_samples
    if not 0 <= first < last <= n_samples:
        raise ConfigError(
            f"samples must select a non-empty range of the {n_samples} samples of each record; "
            f"got {describe(samples)}"
        )
    return first, last


def _records(fault_free: Any) -> np.ndarray:
    arr = real_array("fault_free", fault_free, error=DataError)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1] == 0:
        raise DataError(
            f"fault_free must be records (n_runs, n_samples, dim) or one (n_samples, dim); got "
            f"{describe(fault_free)}"
        )
    if np.isinf(arr).any():
        raise DataError("fault_free must not hold inf (NaN marks a dropout)")
    return arr


def run_maxima(
    make: Callable[[float], SequentialDetector], records: np.ndarray, *, last: int | None = None
) -> np.ndarray:
    """Largest unrestarted statistic of each record up to ``last`` (``-inf`` if none valid)."""
    det = make(1.0)
    det.restart = False
    res = det.run(records)
    stat = np.where(res.skipped, -np.inf, res.statistic)[:, :last]
    return stat.max(axis=1) if stat.shape[1] else np.full(stat.shape[0], -np.inf)


def _count(det: SequentialDetector, records: np.ndarray, first: int, last: int) -> int:
    res = det.run(records[:, :last])
    return int(res.alarm[:, first:last].sum())


def threshold_for_alarms(
    make: Callable[[float], SequentialDetector],
    candidates: np.ndarray,
    maxima: np.ndarray,
    allowed: int,
    *,
    samples: tuple[int, int] | None = None,
    iterations: int = 60,
) -> tuple[float, int]:
    """The smallest threshold with at most ``allowed`` alarms (module notes); its count.

    Parameters
    ----------
    make
        Builds the detector for a threshold.
    candidates
        Records ``(R, N, dim)`` that hold at least every record whose maximum is among the
        ``allowed + 1`` largest (all records will do).
    maxima
        Unrestarted maxima of *every* calibration record (:func:`run_maxima`).
    allowed
        The alarms allowed over the scored samples.
    samples
        ``(first, last)``: only alarms in this range are counted (default: all).
    """
    m = np.sort(np.asarray(maxima, dtype=np.float64))[::-1]
    if m.size == 0 or not np.isfinite(m[0]):
        raise DataError("fault_free: the records hold no valid sample")
    first, last = _window(samples, candidates.shape[1])
    cand_max = run_maxima(make, candidates, last=last)

    def count(h: float) -> int:
        keep = cand_max >= h
        if not keep.any():
            return 0
        return _count(make(h), candidates[keep], first, last)

    floor = 1e-12
    hi = float(m[0]) + 1e-9 * max(1.0, abs(float(m[0]))) + floor  # above every maximum
    n_hi = 0
    if first == 0 and m.size > allowed:
        lo = max(float(np.nextafter(m[allowed], np.inf)), floor)
        n_lo = count(lo)
        if n_lo <= allowed:
            return lo, n_lo
    else:  # no order-statistic bound: halve down from above until too many alarm
        lo = hi
        while True:
            lo = max(0.5 * lo, floor)
            n_lo = count(lo)
            if n_lo > allowed:
                break
            hi, n_hi = lo, n_lo
            if lo == floor:
                return lo, n_lo
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        n = count(mid)
        if n <= allowed:
            hi, n_hi = mid, n
        else:
            lo = mid
        if hi - lo <= 1e-9 * max(1.0, abs(hi)):
            break
    return hi, n_hi


@dataclass(frozen=True)
class RateCalibration:
    """Result of :func:`calibrate_rate`.

    Attributes
    ----------
    threshold
        The calibrated threshold.
    n_alarms, allowed
        Alarms at the threshold over the scored samples, and the count the target allows.
    exposure
        Scored valid samples (``per="sample"``) or hours (``per="hour"``).
    per
        ``"sample"`` or ``"hour"``.
    target
        The target rate (per sample or per hour).
    hours
        Scored valid hours (``nan`` per sample without ``dt``).
    detector
        The detector at the threshold.
    """

    threshold: float
    n_alarms: int
    allowed: int
    exposure: float
    per: str
    target: float
    hours: float
    detector: SequentialDetector

    @property
    def rate(self) -> float:
        """Alarms per scored sample or per hour, as ``per`` says."""
        return self.n_alarms / self.exposure

    @property
    def rate_per_hour(self) -> float:
        """Alarms per hour (``nan`` without a sample interval)."""
        return self.n_alarms / self.hours if self.hours > 0 else math.nan

    @property
    def rate_se(self) -> float:
        """Poisson standard error of :attr:`rate`."""
        return math.sqrt(max(self.n_alarms, 1)) / self.exposure


class FalseAlarmRate(NamedTuple):
    """A detector's false alarms on fault-free records (:func:`false_alarm_rate`); it unpacks
    as ``rate, n_alarms, exposure`` as the tuple of 0.2 did."""

    rate: float
    n_alarms: int
    exposure: float


def false_alarm_rate(
    det: SequentialDetector,
    fault_free: np.ndarray,
    dt: float | None = None,
    *,
    per: str = "hour",
    samples: tuple[int, int] | None = None,
) -> FalseAlarmRate:
    """Alarms per hour (or per sample) of ``det`` on fault-free records, the count and the
    exposure (hours or samples) over the scored samples."""
    arr = _records(fault_free)
    if per not in PER:
        raise ConfigError(f"per must be 'sample' or 'hour'; got {describe(per)}")
    first, last = _window(samples, arr.shape[1])
    res = det.run(arr[:, :last])
    valid = int((~res.skipped[:, first:last]).sum())
    n = int(res.alarm[:, first:last].sum())
    exposure = float(valid) if per == "sample" else valid * check_positive("dt", dt) / 3600.0
    if exposure <= 0:
        raise DataError("fault_free: no valid sample in the scored range")
    return FalseAlarmRate(n / exposure, n, exposure)


def calibrate_rate(
    make: Callable[[float], SequentialDetector],
    fault_free: np.ndarray,
    dt: float | None = None,
    target: float | None = None,
    lo: float | None = None,
    hi: float | None = None,
    *,
    per: str = "hour",
    samples: Sequence[int] | None = None,
    iterations: int = 60,
    target_per_hour: float | None = None,
) -> RateCalibration:
    """Smallest threshold whose false-alarm rate on ``fault_free`` is at most ``target``.

    Parameters
    ----------
    make
        Builds the detector for a threshold (e.g. ``lambda h: CUSUM(shift, h)``); only the
        threshold may depend on ``h``.
    fault_free
        Fault-free residual records ``(n_runs, n_samples, dim)`` (or one record).
    dt
        Sample interval [s]; needed for ``per="hour"``.
    target
        Target rate: alarms per sample (``per="sample"``, e.g. 0.01) or per hour.
    lo, hi
        Optional bracket of the threshold (the search needs none, module notes); when given,
        the rate at ``hi`` must meet the target and the answer is kept in ``[lo, hi]``.
    per
        ``"sample"`` or ``"hour"``.
    samples
        ``(first, last)`` sample range scored in every record (negative counts from the
        end); the detector runs from each record's start.
    iterations
        Most bisection steps.
    target_per_hour
        The name of ``target`` before 0.3 (per hour).

    Returns
    -------
    RateCalibration
    """
    if target_per_hour is not None:
        if target is not None:
            raise ConfigError("give target or target_per_hour, not both")
        target, per = target_per_hour, "hour"
    if target is None:
        raise ConfigError("target must be given: the false-alarm rate to calibrate to")
    if per not in PER:
        raise ConfigError(f"per must be 'sample' or 'hour'; got {describe(per)}")
    target = check_positive("target", target)
    if per == "sample" and target >= 1.0:
        raise ConfigError(f"target per sample must be below 1; got {describe(target)}")
    if per == "hour" or dt is not None:
        dt = check_positive("dt", dt)
    arr = _records(fault_free)
    first, last = _window(samples, arr.shape[1])
    probe = make(1.0)
    if not isinstance(probe, SequentialDetector):
        raise ConfigError(f"make must return a detector; got {describe(probe)}")
    valid_rows = ~np.isnan(arr[:, first:last]).any(axis=2)
    valid = int(valid_rows.sum())
    hours = valid * dt / 3600.0 if dt is not None else math.nan
    exposure = float(valid) if per == "sample" else hours
    unit = "sample" if per == "sample" else "hour"
    if target * exposure < _MIN_EXPECTED:
        span = f"{valid} valid samples" + (f" ({hours:.3g} h)" if dt is not None else "")
        raise DataError(
            f"the fault-free records hold {span} in the scored range: at {target:g} alarms per "
            f"{unit} they would hold fewer than {_MIN_EXPECTED:g} expected alarms; give longer "
            "records"
        )
    k = allowed_alarms(target, exposure)
    ref = make(2.0)
    ref.restart = False
    probe.restart = False
    if not np.array_equal(probe.run(arr[:1]).statistic, ref.run(arr[:1]).statistic, equal_nan=True):
        raise ConfigError("make(h) must change only the threshold: its statistic depends on h")
    maxima = run_maxima(make, arr, last=last)
    h, n = threshold_for_alarms(make, arr, maxima, k, samples=(first, last), iterations=iterations)
    if hi is not None:
        hi_f = float(hi)
        lo_f = float(lo) if lo is not None else -math.inf
        if not lo_f < hi_f:
            raise ConfigError(f"lo must be < hi; got {describe(lo)} and {describe(hi)}")
        if h > hi_f:
            n_hi = _count(make(hi_f), arr, first, last)
            raise ConfigError(
                f"even the threshold hi={hi_f:g} gives {n_hi / exposure:.3g} alarms per {unit} "
                f"> target {target:g}; raise hi (or leave the bracket out: the search needs none)"
            )
        if h < lo_f:
            h, n = lo_f, _count(make(lo_f), arr, first, last)
    return RateCalibration(
        threshold=float(h),
        n_alarms=int(n),
        allowed=k,
        exposure=exposure,
        per=per,
        target=target,
        hours=hours,
        detector=make(float(h)),
    )
