r"""Time alignment of paired simulated and real runs, by cross-correlation of the inputs.

Paired runs share their inputs, so the inputs fix the time offset between the two
records, whatever the outputs do (a lag of the real outputs behind the simulated ones is
an unmodelled effect, ``delay`` or ``sensor-lag``, and must not be aligned away). With
:math:`d_a, d_b` the first differences of the inputs (offsets and slow drifts cancel),
each channel scaled by its standard deviation, the lag maximises

.. math::  c(\tau) = \frac{\sum_j \sum_k d_{a,j}(k)\, d_{b,j}(k - \tau)}
                          {\sqrt{\sum_j\sum_k d_{a,j}^2 \;\sum_j\sum_k d_{b,j}^2}},
           \qquad |\tau| \le \tau_{\max},

refined to a fraction of a sample by a parabola through the peak and its neighbours;
:math:`a(k) \approx b(k - \tau)`. A peak below ``min_peak`` (inputs without the
transients that would date them) leaves the run unshifted and says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import DataError, describe
from ssme_detect.core.intake import RealRuns

__all__ = ["Alignment", "align_runs", "estimate_lag", "run_length", "shift"]


def _diff_scaled(x: np.ndarray) -> np.ndarray:
    d = np.diff(np.asarray(x, dtype=np.float64), axis=0)
    d = np.where(np.isfinite(d), d, 0.0)
    sd = d.std(axis=0)
    return d / np.where(sd > 0, sd, 1.0)


def estimate_lag(a: np.ndarray, b: np.ndarray, max_lag: int) -> tuple[float, float]:
    """Lag :math:`\\tau` [samples] with :math:`a(k) \\approx b(k - \\tau)`, and the peak
    normalised correlation, from records ``(N, c)`` (see the module notes)."""
    aa, bb = (
        np.atleast_2d(np.asarray(a, dtype=np.float64)),
        np.atleast_2d(np.asarray(b, dtype=np.float64)),
    )
    if aa.shape != bb.shape or aa.shape[0] < 3:
        raise DataError(
            f"a and b must be records of one shape (N >= 3, c); got {describe(a)} and {describe(b)}"
        )
    da, db = _diff_scaled(aa), _diff_scaled(bb)
    norm = float(np.sqrt((da * da).sum() * (db * db).sum()))
    if norm == 0.0:
        return 0.0, 0.0
    n = da.shape[0]
    lags = np.arange(-max_lag, max_lag + 1)
    c = np.empty(lags.size)
    for i, tau in enumerate(lags):
        if tau >= 0:
            c[i] = float((da[tau:] * db[: n - tau]).sum())
        else:
            c[i] = float((da[: n + tau] * db[-tau:]).sum())
    c /= norm
    k = int(np.argmax(c))
    frac = 0.0
    if 0 < k < c.size - 1:
        y0, y1, y2 = c[k - 1], c[k], c[k + 1]
        den = y0 - 2.0 * y1 + y2
        if den < 0:
            frac = float(np.clip(0.5 * (y0 - y2) / den, -0.5, 0.5))
    return float(lags[k]) + frac, float(c[k])


def shift(x: np.ndarray, lag: float) -> np.ndarray:
    """``x`` ``(N, c)`` delayed by ``lag`` samples (:math:`x'(k) = x(k - \\tau)`), linear
    interpolation, NaN where it reaches outside the record."""
    arr = np.asarray(x, dtype=np.float64)
    n = arr.shape[0]
    src = np.arange(n) - lag
    out = np.full_like(arr, np.nan)
    inside = (src >= 0) & (src <= n - 1)
    for j in range(arr.shape[1]):
        out[inside, j] = np.interp(src[inside], np.arange(n), arr[:, j])
    return out


@dataclass(frozen=True, eq=False)
class Alignment:
    """Simulated runs shifted onto the real ones' time base.

    ``lag_s`` per run: the simulated record was delayed by it (:math:`s'(t) = s(t -
    \\text{lag})`); ``peak``: the inputs' correlation at the lag; ``dated``: whether the
    inputs had transients enough to fix the lag (``peak >= min_peak``).
    """

    sim: RealRuns
    lag_s: np.ndarray
    peak: np.ndarray
    dated: np.ndarray


def run_length(runs: RealRuns, i: int) -> int:
    """Samples of run ``i`` before the padding of shorter runs."""
    if runs.report and "samples" in runs.report[i]:
        return int(runs.report[i]["samples"])
    return int(runs.t_s.size)


def align_runs(
    real: RealRuns, sim: RealRuns, *, max_lag_s: float = 1.0, min_peak: float = 0.5
) -> Alignment:
    """Shift each simulated run so that its inputs line up with the real run's."""
    if sim.n_runs != real.n_runs or sim.inputs != real.inputs or sim.outputs != real.outputs:
        raise DataError(
            f"sim must pair real run for run with the same columns; got {sim.n_runs} runs of "
            f"{sim.inputs + sim.outputs} against {real.n_runs} of {real.inputs + real.outputs}"
        )
    if sim.names != real.names:
        raise DataError(
            f"sim must pair real run for run by name; got {list(sim.names)} against "
            f"{list(real.names)}"
        )
    n = min(real.t_s.size, sim.t_s.size)
    max_lag = min(max(round(max_lag_s / real.dt), 1), n - 2)
    for i, name in enumerate(real.names):
        # a record that starts or ends late by up to the lag searched is a time offset the
        # alignment measures; a longer difference is another record, not to be compared on
        # its overlap alone
        a, b = run_length(real, i), run_length(sim, i)
        if abs(a - b) > max_lag:
            raise DataError(
                f"real run {name!r} has {a} samples and its simulated pair {b} (at "
                f"{real.dt:g} s): paired runs may differ by at most the {max_lag} samples of "
                f"the time alignment ({max_lag_s:g} s); trim the longer one"
            )
    u, y = np.full_like(real.u, np.nan), np.full_like(real.y, np.nan)
    lags, peaks = np.zeros(real.n_runs), np.zeros(real.n_runs)
    for i in range(real.n_runs):
        tau, peak = estimate_lag(real.u[i, :n], sim.u[i, :n], max_lag)
        if peak < min_peak:
            tau = 0.0
        lags[i], peaks[i] = tau * real.dt, peak
        u[i, :n] = shift(sim.u[i, :n], tau)
        y[i, :n] = shift(sim.y[i, :n], tau)
    # inputs reaching outside the shifted record hold their edge values
    for i in range(real.n_runs):
        for j in range(u.shape[2]):
            col = u[i, :, j]
            ok = np.isfinite(col)
            if ok.any():
                first, last = int(np.argmax(ok)), int(ok.size - 1 - np.argmax(ok[::-1]))
                col[:first], col[last + 1 :] = col[first], col[last]
    shifted = RealRuns(sim.names, real.t_s, u, y, sim.inputs, sim.outputs, sim.report)
    return Alignment(shifted, lags, peaks, peaks >= min_peak)
