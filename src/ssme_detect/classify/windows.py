r"""The classifier's input window, chosen by the detector's alarm and the GLR onset.

The paper's networks see the first 8 s of the run, with the fault present from the
start. In operation the fault starts at an unknown time, so the window must be placed
by the detector. :class:`AlarmWindows` does this in three steps on the residual
:math:`\delta y_2` of eq. (12) (all ``p`` channels):

1. **Alarm.** A windowed GLR for a step in the mean of any channel (Willsky & Jones;
   :class:`~ssme_detect.detect.GLR` with :math:`G = I_p`) raises the alarm at
   :math:`n_a`, the first sample with :math:`2 \ln \Lambda \ge h`.
2. **Onset.** The GLR's maximum-likelihood onset :math:`\hat n_0` from the window that
   ends ``delay`` samples after the alarm (:meth:`~ssme_detect.detect.GLR.estimate`;
   estimating later than the alarm avoids the at-alarm selection bias).
3. **Window.** The ``length`` samples from :math:`\hat n_0 - \text{lead}` (from 0 if
   that is before the record): a little of the fault-free residual, then the fault's
   transient, aligned across runs whatever the fault's onset time was. The onset is
   searched within the GLR window, so it lies at most ``glr_window - 1 - delay``
   samples before the alarm: for a slow fault (a drift, a small leak) the window starts
   near the alarm rather than at the true onset, the same way in training and in use.

The threshold :math:`h` is set on fault-free records (:meth:`AlarmWindows.calibrate`):
the empirical :math:`(1 - \alpha)` quantile of the per-record maximum of the statistic,
so a fault-free record of that length alarms with probability at most :math:`\alpha`
(up to the quantile's sampling error, binomial with :math:`n` records). The empirical
quantile, not the :math:`\chi^2` tail, is used because the fault-free residual carries
model error during transients besides white sensor noise.

A record without an alarm is "none". A record whose alarm comes too late for a whole
window (``start + length`` beyond its end) is *pending*: ``complete`` is False.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssme_detect.classify._checks import check_count
from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.detect import GLR

__all__ = ["AlarmWindows", "WindowSelection"]


@dataclass(frozen=True, eq=False)
class WindowSelection:
    """Where the windows of ``n`` records lie.

    Attributes
    ----------
    alarm
        First alarm per record (-1 without one).
    onset
        GLR onset estimate per record (-1 without an alarm).
    start
        First sample of the window (-1 without an alarm).
    complete
        Whether the record holds the whole window (False without an alarm).
    """

    alarm: np.ndarray
    onset: np.ndarray
    start: np.ndarray
    complete: np.ndarray

    @property
    def alarmed(self) -> np.ndarray:
        """Whether each record alarmed."""
        out: np.ndarray = self.alarm >= 0
        return out


class AlarmWindows:
    """Alarm, onset and window of residual records (see the module docstring).

    Parameters
    ----------
    cov
        Fault-free residual covariance ``(p, p)``.
    threshold
        GLR threshold :math:`h` on :math:`2 \\ln \\Lambda`.
    glr_window
        GLR window :math:`M` (candidate onsets); 25 samples (1 s) by default.
    length
        Window length (200 samples = 8 s at 0.04 s, as in the paper).
    lead
        Samples kept before the estimated onset.
    delay
        Samples after the alarm at which the onset is estimated.
    """

    def __init__(
        self,
        cov: np.ndarray,
        threshold: float,
        *,
        glr_window: int = 25,
        length: int = 200,
        lead: int = 10,
        delay: int = 10,
    ) -> None:
        self.glr = GLR(cov, threshold, window=check_count("glr_window", glr_window))
        self.length = check_count("length", length)
        self.lead = check_count("lead", lead, minimum=0)
        self.delay = check_count("delay", delay, minimum=0)
        if self.lead >= self.length:
            raise ConfigError(f"lead must be < length ({self.length}); got {lead}")

    @property
    def dim(self) -> int:
        """Number of residual channels ``p``."""
        return self.glr.dim

    @property
    def threshold(self) -> float:
        """The GLR threshold :math:`h`."""
        return float(self.glr.threshold)

    @property
    def cov(self) -> np.ndarray:
        """The fault-free covariance."""
        out: np.ndarray = self.glr._chol @ self.glr._chol.T
        return out

    @classmethod
    def calibrate(
        cls,
        fault_free: np.ndarray,
        *,
        alpha: float = 0.01,
        glr_window: int = 25,
        length: int = 200,
        lead: int = 10,
        delay: int = 10,
    ) -> AlarmWindows:
        r"""Covariance and threshold from fault-free records ``(n_runs, n_samples, p)``.

        The covariance is the sample covariance of all samples; :math:`h` is the
        :math:`(1-\alpha)` empirical quantile (the ``"higher"`` order statistic) of
        the records' maximum statistic. ``alpha * n_runs`` should be at least a few
        for the quantile to mean anything; fewer than ``1 / alpha`` records is an error.
        """
        r = _records("fault_free", fault_free)
        a = float(alpha)
        if not 0.0 < a < 1.0:
            raise ConfigError(f"alpha must be in (0, 1); got {describe(alpha)}")
        if r.shape[0] * a < 1.0:
            raise DataError(
                f"fault_free must hold at least 1/alpha = {1 / a:g} records to set a "
                f"(1 - alpha) quantile; got {r.shape[0]}"
            )
        flat = r.reshape(-1, r.shape[2])
        flat = flat[np.isfinite(flat).all(axis=1)]
        cov = np.atleast_2d(np.cov(flat.T))
        probe = GLR(cov, 1.0, window=check_count("glr_window", glr_window), restart=False)
        stat = probe.run(r).statistic
        peak = np.nanmax(stat, axis=1)
        h = float(np.quantile(peak, 1.0 - a, method="higher"))
        return cls(cov, h, glr_window=glr_window, length=length, lead=lead, delay=delay)

    def select(self, dy: np.ndarray) -> WindowSelection:
        """Alarm, onset and window start of each record ``(n_runs, n_samples, p)``."""
        r = _records("dy", dy, dim=self.dim)
        n, t = r.shape[:2]
        first = np.asarray(self.glr.run(r).first_alarm, dtype=np.int64)
        onset = np.full(n, -1, dtype=np.int64)
        start = np.full(n, -1, dtype=np.int64)
        complete = np.zeros(n, dtype=bool)
        for i in np.flatnonzero(first >= 0):
            end = min(int(first[i]) + self.delay, t - 1)
            onset[i] = self.glr.estimate(r[i], end).onset
            start[i] = max(0, int(onset[i]) - self.lead)
            complete[i] = start[i] + self.length <= t
        return WindowSelection(first, onset, start, complete)

    def extract(self, records: np.ndarray, selection: WindowSelection) -> np.ndarray:
        """The complete windows ``(n_complete, length, c)`` of ``records (n, T, c)``."""
        x = np.asarray(records, dtype=np.float64)
        if x.ndim != 3 or x.shape[0] != selection.start.shape[0]:
            raise DataError(
                f"records must be (n_runs={selection.start.shape[0]}, n_samples, channels); "
                f"got {describe(records)}"
            )
        idx = np.flatnonzero(selection.complete)
        if idx.size and int(selection.start[idx].max()) + self.length > x.shape[1]:
            raise DataError(
                f"records hold {x.shape[1]} samples, fewer than the selection's windows need "
                f"({int(selection.start[idx].max()) + self.length}): pass the records the "
                "selection was made on"
            )
        out = np.empty((idx.size, self.length, x.shape[2]))
        for k, i in enumerate(idx):
            s = int(selection.start[i])
            out[k] = x[i, s : s + self.length]
        return out


def _records(name: str, value: object, *, dim: int | None = None) -> np.ndarray:
    try:
        r = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be a numeric array; got {describe(value)}") from None
    if r.ndim == 2:
        r = r[None]
    if r.ndim != 3 or (dim is not None and r.shape[2] != dim) or r.shape[1] < 2:
        want = f"p={dim}" if dim is not None else "p"
        raise DataError(f"{name} must be (n_runs, n_samples, {want}); got {describe(value)}")
    return r
