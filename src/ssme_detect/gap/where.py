r"""Where the simulator and the real runs differ: channel, time segment, region, frequency.

With :math:`e = y^{real} - y^{sim}` on the common grid (NaN samples left out):

Per channel
    :math:`\mathrm{NRMSE}_j = \sqrt{\overline{e_j^2}} / \sigma(y^{real}_j)`, the gap as a
    fraction of the channel's own variation over the runs (1 is a model no better than
    the channel's mean).
Per run
    The same, run by run, over the channel's overall standard deviation.
Per time segment
    A sample is *steady* when it lies in a window of at least ``min_steady_s`` (by
    default 2 % of the run) over which the inputs and the simulated outputs move by at
    most ``steady_tol`` of their range over the run, *transient* otherwise (running
    maxima and minima: linear in the record); NRMSE per class (over the channel's
    overall standard deviation, so the classes compare on one scale).
Per operating level and per amplitude
    Quantile bins of a variable on the real runs (its level), and quantile bins of its
    local amplitude (the RMS excursion about its median over a short window: small to
    large excursions of either sign, an oscillation's envelope); NRMSE per bin.
Per frequency band
    The coherence of the residual with each input on bands set by the sampling rate,
    masked where the input has no power (:mod:`~ssme_detect.gap.bands`). The model-error
    model (:mod:`~ssme_detect.gap.model_error`) gives the same by frequency with a
    confidence region.
Whiteness and cross-correlation (Ljung)
    The residual's autocorrelation and its cross-correlation with each input over lags
    :math:`-L \dots L`, with the 99 % band :math:`\pm 2.576/\sqrt{N}` of a white
    residual; the Ljung-Box statistic of each channel (``statsmodels``). Peaks at
    negative lags (the residual leading the input) point to feedback.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from ssme_detect.core.errors import DataError, describe
from ssme_detect.gap.bands import band_coherence

__all__ = [
    "Z99",
    "amplitude_nrmse",
    "band_coherence",
    "channel_nrmse",
    "correlations",
    "local_amplitude",
    "region_nrmse",
    "run_nrmse",
    "segment_nrmse",
    "segments",
    "steady_mask",
]

#: Two-sided 99 % point of the standard normal: the whiteness band is +-Z99/sqrt(N).
Z99 = 2.5758293035489004


def _check(real: np.ndarray, sim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(real, dtype=np.float64)
    s = np.asarray(sim, dtype=np.float64)
    if r.ndim == 2:
        r, s = r[None], s[None]
    if r.ndim != 3 or r.shape != s.shape:
        raise DataError(
            f"real and sim must be (n_runs, n_samples, channels) of one shape; got "
            f"{describe(real)} and {describe(sim)}"
        )
    return r, s


def _nrmse(e: np.ndarray, y: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """RMS of ``e`` per channel over ``scale`` (by default the std of ``y`` where ``e``
    is valid; the segment and region summaries pass the channel's overall std, so that
    their classes are compared on one scale)."""
    ok = np.isfinite(e) & np.isfinite(y)
    out = np.full(e.shape[-1], np.nan)
    for j in range(e.shape[-1]):
        m = ok[..., j]
        if m.sum() < 2:
            continue
        sd = float(np.std(y[..., j][m])) if scale is None else float(scale[j])
        rms = float(np.sqrt(np.mean(e[..., j][m] ** 2)))
        out[j] = rms / sd if sd > 0 else np.inf
    return out


def _overall_std(y: np.ndarray) -> np.ndarray:
    return np.array([np.nanstd(y[..., j]) for j in range(y.shape[-1])])


def channel_nrmse(real: np.ndarray, sim: np.ndarray) -> np.ndarray:
    """NRMSE per channel over every run ``(channels,)``."""
    r, s = _check(real, sim)
    return _nrmse(r - s, r)


def run_nrmse(real: np.ndarray, sim: np.ndarray) -> np.ndarray:
    """NRMSE per run and channel ``(n_runs, channels)``, each over the channel's standard
    deviation over every run (so that the runs compare on one scale)."""
    r, s = _check(real, sim)
    scale = _overall_std(r)
    return np.array([_nrmse(r[i] - s[i], r[i], scale) for i in range(r.shape[0])])


def steady_mask(
    x: np.ndarray, window: int, tol: float, span: np.ndarray | None = None
) -> np.ndarray:
    r"""``(N,)`` mask of the samples that lie in a steady window of ``x`` ``(N, c)``.

    A window of ``window`` samples (made odd) is steady when every column moves over it
    by at most ``tol`` of its range (``span``, by default the column's range over ``x``):
    :math:`\max_W x_q - \min_W x_q \le \mathrm{tol}\, \mathrm{span}_q`. A sample is
    steady when some steady window covers it. Running maxima and minima
    (``scipy.ndimage``) make it linear in :math:`N`.
    """
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    w = max(int(window), 1) | 1
    if n < w:
        return np.zeros(n, dtype=bool)
    if span is None:
        span = np.nanmax(x, axis=0) - np.nanmin(x, axis=0)
    span = np.where(np.asarray(span) > 0, span, 1.0)
    moves = (maximum_filter1d(x, w, axis=0) - minimum_filter1d(x, w, axis=0)) / span
    h = w // 2
    centre = np.all(moves <= tol, axis=1)
    centre[:h] = False  # windows that reach beyond the record
    centre[n - h :] = False
    return maximum_filter1d(centre.astype(np.uint8), w).astype(bool)


def segments(
    u: np.ndarray,
    y_sim: np.ndarray,
    dt: float,
    *,
    steady_tol: float = 0.03,
    min_steady_s: float | None = None,
    min_share: float = 0.02,
    min_size: int = 5,
) -> list[tuple[int, int, str]]:
    """Steady and transient segments ``(start, end, "steady"|"transient")`` of one run.

    Steady: the inputs and the simulated outputs ``y_sim`` (so that a response still
    settling after a step counts as transient) move by at most ``steady_tol`` of their
    range over the run, for at least ``min_steady_s`` (by default ``min_share`` of the
    run, at least ``min_size`` samples: a hold is long or short against the record it
    lies in, whatever the sampling); :func:`steady_mask`. Linear in the run's length.
    """
    x = np.concatenate(
        [np.asarray(u, dtype=np.float64), np.asarray(y_sim, dtype=np.float64)], axis=1
    )
    x = np.where(np.isfinite(x), x, np.nanmean(x, axis=0))
    x = np.where(np.isfinite(x), x, 0.0)  # an all-gap column does not move
    n = x.shape[0]
    if min_steady_s is None:
        window = max(min_size, int(np.ceil(min_share * n)))
    else:
        window = max(min_size, int(np.ceil(min_steady_s / dt)))
    steady = steady_mask(x, window, steady_tol)
    cuts = np.flatnonzero(np.diff(steady.astype(np.int8))) + 1
    bounds = [0, *cuts.tolist(), n]
    return [(a, b, "steady" if steady[a] else "transient") for a, b in itertools.pairwise(bounds)]


def segment_nrmse(
    real: np.ndarray, sim: np.ndarray, u: np.ndarray, dt: float, **kw: Any
) -> dict[str, Any]:
    """NRMSE per channel over the steady and the transient segments, and the segments."""
    r, s = _check(real, sim)
    uu = np.asarray(u, dtype=np.float64)
    if uu.ndim == 2:
        uu = uu[None]
    mask = {"steady": np.zeros(r.shape[:2], bool), "transient": np.zeros(r.shape[:2], bool)}
    segs = []
    for i in range(r.shape[0]):
        run = segments(uu[i], s[i], dt, **kw)
        segs.append([(a * dt, b * dt, kind) for a, b, kind in run])
        for a, b, kind in run:
            mask[kind][i, a:b] = True
    e = r - s
    out: dict[str, Any] = {"segments_s": segs}
    for kind, m in mask.items():
        ee = np.where(m[..., None], e, np.nan)
        out[kind] = {"nrmse": _nrmse(ee, r, _overall_std(r)).tolist(), "fraction": float(m.mean())}
    return out


def region_nrmse(
    real: np.ndarray, sim: np.ndarray, variable: np.ndarray, *, n_bins: int = 4
) -> dict[str, Any]:
    """NRMSE per channel in quantile bins of ``variable`` ``(n_runs, n_samples)``, and
    each run's share of its samples in each bin (``run_fractions``)."""
    r, s = _check(real, sim)
    v = np.asarray(variable, dtype=np.float64).reshape(r.shape[:2])
    ok = np.isfinite(v)
    if ok.sum() < n_bins:
        raise DataError(f"variable must hold at least {n_bins} finite samples to bin")
    edges = np.unique(np.quantile(v[ok], np.linspace(0.0, 1.0, n_bins + 1)))
    e = r - s
    bins = []
    for lo, hi in itertools.pairwise(edges):
        last = hi == edges[-1]
        m = ok & (v >= lo) & ((v <= hi) if last else (v < hi))
        ee = np.where(m[..., None], e, np.nan)
        per_run = m.sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
        bins.append({"lo": float(lo), "hi": float(hi), "fraction": float(m.mean()),
                     "nrmse": _nrmse(ee, r, _overall_std(r)).tolist(),
                     "run_fractions": per_run.tolist()})  # fmt: skip
    return {"bins": bins}


def local_amplitude(variable: np.ndarray, window: int) -> tuple[np.ndarray, float]:
    r"""The local amplitude of ``variable`` ``(n_runs, n_samples)`` and its centre.

    :math:`a(k) = \sqrt{\overline{(v - \tilde v)^2}}` over a centred window of
    ``window`` samples of each run, :math:`\tilde v` the median over every run: the size
    of the excursions about the usual level, whichever their sign (a signed quantile
    would show "large" as its two outer bins), and for an oscillation its envelope, not
    its passing through zero. Gaps (NaN) are left out of the windows and stay gaps.
    """
    from scipy.ndimage import uniform_filter1d

    v = np.asarray(variable, dtype=np.float64)
    centre = float(np.nanmedian(v))
    ok = np.isfinite(v)
    sq = np.where(ok, (v - centre) ** 2, 0.0)
    w = max(int(window), 1)
    num = np.maximum(uniform_filter1d(sq, w, axis=-1, mode="nearest"), 0.0)  # rounding
    den = uniform_filter1d(ok.astype(np.float64), w, axis=-1, mode="nearest")
    amp = np.sqrt(num / np.where(den > 0, den, 1.0))
    return np.where(ok, amp, np.nan), centre


def amplitude_nrmse(
    real: np.ndarray,
    sim: np.ndarray,
    variable: np.ndarray,
    *,
    n_bins: int = 4,
    window: int | None = None,
    min_share: float = 0.02,
) -> dict[str, Any]:
    """NRMSE per channel in quantile bins of the local amplitude of ``variable``
    (:func:`local_amplitude`, over ``window`` samples: by default ``min_share`` of the
    runs, at least 5), from small to large excursions."""
    v = np.asarray(variable, dtype=np.float64)
    if v.ndim == 1:
        v = v[None]
    w = window if window is not None else max(5, int(np.ceil(min_share * v.shape[-1])))
    amp, centre = local_amplitude(v, w)
    out = region_nrmse(real, sim, amp, n_bins=n_bins)
    out["centre"] = centre
    out["window"] = w
    return out


def correlations(residual: np.ndarray, u: np.ndarray, *, max_lag: int = 25) -> dict[str, Any]:
    """Autocorrelation, input cross-correlation (lags ``-max_lag..max_lag``), 99 % band,
    and Ljung-Box p-values per residual channel, pooled over runs."""
    from statsmodels.stats.diagnostic import acorr_ljungbox

    e = np.asarray(residual, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    if e.ndim == 2:
        e, uu = e[None], uu[None]
    lags = np.arange(-max_lag, max_lag + 1)
    p, m = e.shape[2], uu.shape[2]
    acf = np.zeros((p, max_lag + 1))
    ccf = np.zeros((p, m, lags.size))
    n_tot = 0
    lb_p = []
    for j in range(p):
        num_a = np.zeros(max_lag + 1)
        den_a = 0.0
        num_c = np.zeros((m, lags.size))
        den_c = np.zeros(m)
        pooled = []
        for i in range(e.shape[0]):
            ok = np.isfinite(e[i, :, j])
            x = np.where(ok, e[i, :, j] - np.nanmean(e[i, :, j]), 0.0)
            pooled.append(x[ok])
            n = x.size
            den_a += float(x @ x)
            for k in range(max_lag + 1):
                num_a[k] += float(x[k:] @ x[: n - k])
            for q in range(m):
                v = uu[i, :, q] - uu[i, :, q].mean()
                den_c[q] += float(np.sqrt((x @ x) * (v @ v)))
                for li, tau in enumerate(lags):
                    # r_xu(tau) = sum x(k) u(k - tau): the input leading the residual by tau
                    num_c[q, li] += (
                        float(x[tau:] @ v[: n - tau])
                        if tau >= 0
                        else float(x[: n + tau] @ v[-tau:])
                    )
        acf[j] = num_a / den_a if den_a > 0 else np.nan
        ccf[j] = num_c / np.where(den_c > 0, den_c, np.nan)[:, None]
        series = np.concatenate(pooled)
        n_tot = max(n_tot, series.size)
        lb = acorr_ljungbox(series, lags=[max_lag], return_df=True)
        lb_p.append(float(lb["lb_pvalue"].iloc[0]))
    n_eff = max(int(np.isfinite(e).all(axis=2).sum()), 1)
    band = Z99 / np.sqrt(n_eff)
    return {
        "lags": lags.tolist(),
        "band_99": float(band),
        "autocorrelation": acf.tolist(),
        "cross_correlation": ccf.tolist(),
        "ljung_box_pvalue": lb_p,
        "white": [bool(np.all(np.abs(a[1:]) <= band)) for a in acf],
        "input_correlated": [bool(np.any(np.abs(c) > band)) for c in ccf],
    }
