r"""The benchmark's metrics: delays from the binding time, false alarms per hour, ROC, confusion.

Detection delay
    Counted from the time the fault *binds* (a stuck valve: when its command first
    passes the stuck angle; :func:`ssme_detect.engine.faults.bind_time`), not from the
    nominal onset, which may precede any effect by seconds. A run whose first alarm
    comes before the binding is a false alarm, not a detection; a run without an alarm
    within the horizon after the binding is a miss.

False alarms per engine-hour
    :math:`\hat\lambda = k / T` for :math:`k` alarms in :math:`T` hours of fault-free
    running, with the exact (Garwood) Poisson interval
    :math:`[\tfrac12 \chi^2_{2k}(\beta/2),\ \tfrac12 \chi^2_{2k+2}(1 - \beta/2)] / T`.

ROC
    Over runs: the score of a run is its largest statistic (fault runs: within the
    horizon after binding), and a threshold :math:`h` detects a run when its score
    reaches :math:`h`. The curve and the area under it come from
    :func:`sklearn.metrics.roc_curve` and :func:`sklearn.metrics.roc_auc_score`
    (the AUC is the Mann-Whitney probability that a fault run outscores a fault-free one).

Confusion
    :func:`sklearn.metrics.confusion_matrix` over a fixed label order (rows true,
    columns predicted), as ``{"labels": [...], "matrix": [[...]]}``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = [
    "DelaySummary",
    "RateEstimate",
    "confusion",
    "detection_delays",
    "false_alarm_rate",
    "garwood_rate",
    "roc",
    "summarise_delays",
]


def detection_delays(
    first_alarm: np.ndarray, bind: np.ndarray, dt: float, horizon_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Delays [s] from binding to the first alarm, and which runs alarmed too early.

    Parameters
    ----------
    first_alarm
        First alarm sample per run (-1 without one).
    bind
        Binding sample per run (NaN or -1 if the fault never binds).
    dt
        Sample interval [s].
    horizon_s
        Longest delay that counts as a detection.

    Returns
    -------
    delay
        Delay [s] per run; NaN for a miss (no alarm within the horizon after binding,
        or a fault that never binds).
    early
        True where the first alarm precedes the binding (a false alarm).
    """
    a = _vector("first_alarm", first_alarm)
    b = _vector("bind", bind, n=a.size)
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(horizon_s) and horizon_s > 0):
        raise ConfigError(f"dt and horizon_s must be > 0; got {describe(dt)} and {horizon_s!r}")
    binds = np.isfinite(b) & (b >= 0)
    alarmed = a >= 0
    early = alarmed & binds & (a < b)
    delay = np.where(binds & alarmed & ~early, (a - b) * dt, np.nan)
    delay[delay > horizon_s] = np.nan
    return delay, early


@dataclass(frozen=True)
class DelaySummary:
    """Delays of one group of runs: median, 95th percentile, misses."""

    n: int
    median_s: float | None
    p95_s: float | None
    missed_rate: float


def summarise_delays(delay: np.ndarray) -> DelaySummary:
    """Median and 95th percentile of the detected runs' delays, and the miss rate.

    The percentiles are over the detected runs; None when no run was detected.
    """
    d = np.asarray(delay, dtype=np.float64).ravel()
    if d.size == 0:
        raise DataError("delay must hold at least one run")
    hit = d[np.isfinite(d)]
    if hit.size == 0:
        return DelaySummary(int(d.size), None, None, 1.0)
    return DelaySummary(
        int(d.size),
        float(np.median(hit)),
        float(np.percentile(hit, 95)),
        float(1.0 - hit.size / d.size),
    )


@dataclass(frozen=True)
class RateEstimate:
    """A Poisson rate per hour with its exact confidence interval."""

    per_hour: float
    lo: float
    hi: float
    count: int
    hours: float


def garwood_rate(count: int, hours: float, *, level: float = 0.95) -> RateEstimate:
    """False alarms per hour from ``count`` alarms in ``hours``, Garwood interval."""
    if not isinstance(count, int | np.integer) or count < 0:
        raise ConfigError(f"count must be an integer >= 0; got {describe(count)}")
    if not (np.isfinite(hours) and hours > 0):
        raise ConfigError(f"hours must be > 0; got {describe(hours)}")
    if not 0.0 < level < 1.0:
        raise ConfigError(f"level must be in (0, 1); got {describe(level)}")
    beta = 1.0 - level
    k = int(count)
    lo = 0.0 if k == 0 else 0.5 * float(chi2.ppf(beta / 2, 2 * k))
    hi = 0.5 * float(chi2.ppf(1 - beta / 2, 2 * k + 2))
    return RateEstimate(k / hours, lo / hours, hi / hours, k, float(hours))


def false_alarm_rate(count: int, hours: float, *, level: float = 0.95) -> RateEstimate:
    """Deprecated name of :func:`garwood_rate` (0.2; it goes in 0.4): one name, one meaning,
    and :func:`ssme_detect.detect.calibrate.false_alarm_rate` is a detector's rate."""
    import warnings

    warnings.warn(
        "ssme_detect.bench.metrics.false_alarm_rate is now garwood_rate",
        DeprecationWarning,
        stacklevel=2,
    )
    return garwood_rate(count, hours, level=level)


def roc(
    fault_scores: np.ndarray, nominal_scores: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """ROC over runs: ``(false-positive rate, true-positive rate, thresholds, AUC)``."""
    from sklearn.metrics import roc_auc_score, roc_curve

    f = np.asarray(fault_scores, dtype=np.float64).ravel()
    g = np.asarray(nominal_scores, dtype=np.float64).ravel()
    if f.size == 0 or g.size == 0:
        raise DataError(
            f"fault_scores and nominal_scores must both hold runs; got {f.size} and {g.size}"
        )
    if not (np.isfinite(f).all() and np.isfinite(g).all()):
        raise DataError("scores must be finite (use the largest statistic of each run)")
    y = np.r_[np.ones(f.size), np.zeros(g.size)]
    s = np.r_[f, g]
    fpr, tpr, thr = roc_curve(y, s)
    return fpr, tpr, thr, float(roc_auc_score(y, s))


def confusion(
    true: Sequence[str], predicted: Sequence[str], labels: Sequence[str]
) -> dict[str, list]:
    """``{"labels": [...], "matrix": [[...]]}``: rows true, columns predicted."""
    from sklearn.metrics import confusion_matrix

    t, p = list(true), list(predicted)
    if len(t) != len(p):
        raise DataError(f"true and predicted must have one entry each; got {len(t)} and {len(p)}")
    stray = sorted((set(t) | set(p)) - set(labels))
    if stray:
        raise DataError(f"labels must name every class seen; missing {stray}")
    m = confusion_matrix(t, p, labels=list(labels))
    return {"labels": list(labels), "matrix": m.astype(int).tolist()}


def _vector(name: str, value: object, n: int | None = None) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be a numeric vector; got {describe(value)}") from None
    if v.ndim != 1 or (n is not None and v.size != n):
        want = f"({n},)" if n is not None else "1-D"
        raise DataError(f"{name} must be {want}; got {describe(value)}")
    return v
