r"""Thresholds for a target false-alarm rate per hour, calibrated by simulation.

A per-sample false-alarm probability, or an ARL0 computed for i.i.d. residuals, is not
a rate per hour when successive residuals are correlated (deadbeat residuals are
moving-average correlated, model residuals more so). :func:`calibrate_rate` runs a
detector, restarting after each alarm, over fault-free records and finds by bisection
the threshold whose rate

.. math::
    \hat\lambda = \frac{3600\ \text{s/h} \times \text{number of alarms}}
                       {\text{valid samples} \times \Delta t}

is at most the target. The rate is a Poisson count over the records' duration: with
:math:`n` alarms in :math:`T` hours, its standard error is :math:`\sqrt{n}/T`, so the
records must span many times :math:`1/\lambda` for the calibration to mean anything.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validate import check_positive
from ..errors import ConfigError, DataError, describe
from .base import SequentialDetector

__all__ = ["RateCalibration", "calibrate_rate", "false_alarm_rate"]


def false_alarm_rate(
    det: SequentialDetector, fault_free: np.ndarray, dt: float
) -> tuple[float, int, float]:
    """Alarms per hour of ``det`` on fault-free records, the count, and the hours."""
    res = det.run(fault_free)
    valid = int((~res.skipped).sum())
    hours = valid * check_positive("dt", dt) / 3600.0
    n = int(res.n_alarms.sum())
    return n / hours, n, hours


@dataclass(frozen=True)
class RateCalibration:
    """Result of :func:`calibrate_rate`."""

    threshold: float
    rate_per_hour: float
    n_alarms: int
    hours: float
    detector: SequentialDetector

    @property
    def rate_se(self) -> float:
        """Poisson standard error of the rate (per hour)."""
        return math.sqrt(max(self.n_alarms, 1)) / self.hours


def calibrate_rate(
    make: Callable[[float], SequentialDetector],
    fault_free: np.ndarray,
    dt: float,
    target_per_hour: float,
    lo: float,
    hi: float,
    *,
    iterations: int = 40,
) -> RateCalibration:
    """Smallest threshold in ``[lo, hi]`` whose false-alarm rate is at most the target.

    Parameters
    ----------
    make
        Builds the detector for a threshold (e.g. ``lambda h: CUSUM(shift, h)``); the
        rate must not increase with the threshold.
    fault_free
        Fault-free residual records ``(n_runs, n_samples, dim)``.
    dt
        Sample interval [s].
    target_per_hour
        Target rate of false alarms per hour.
    lo, hi
        Bracket of the threshold; the rate at ``hi`` must meet the target.
    """
    check_positive("target_per_hour", target_per_hour)
    if not lo < hi:
        raise ConfigError(f"lo must be < hi; got {describe(lo)} and {hi!r}")
    rate_hi, n_hi, hours = false_alarm_rate(make(hi), fault_free, dt)
    if hours * target_per_hour < 3:
        raise DataError(
            f"the fault-free records span {hours:.3g} h: at {target_per_hour:g} alarms per "
            "hour they would hold fewer than 3 expected alarms; give longer records"
        )
    if rate_hi > target_per_hour:
        raise ConfigError(
            f"even the threshold hi={hi:g} gives {rate_hi:.3g} alarms per hour > target "
            f"{target_per_hour:g}; raise hi"
        )
    best = (hi, rate_hi, n_hi)
    a, b = lo, hi
    for _ in range(iterations):
        mid = 0.5 * (a + b)
        rate, n, _ = false_alarm_rate(make(mid), fault_free, dt)
        if rate <= target_per_hour:
            best = (mid, rate, n)
            b = mid
        else:
            a = mid
        if b - a <= 1e-6 * max(1.0, abs(b)):
            break
    thr, rate, n = best
    return RateCalibration(thr, rate, n, hours, make(thr))
