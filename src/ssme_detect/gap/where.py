r"""Where the simulator and the real runs differ: channel, time segment, region, frequency.

With :math:`e = y^{real} - y^{sim}` on the common grid (NaN samples left out):

Per channel
    :math:`\mathrm{NRMSE}_j = \sqrt{\overline{e_j^2}} / \sigma(y^{real}_j)`, the gap as a
    fraction of the channel's own variation over the runs (1 is a model no better than
    the channel's mean).
Per time segment
    Change points of the simulated record's rates (first differences of the inputs and
    outputs, each standardised: holds and ramps are piecewise constant in them) by PELT
    on a piecewise-constant cost (``ruptures``, penalty ``penalty`` :math:`\times c\ln N`
    for :math:`c` channels); a segment is *steady* when the inputs vary over it by less than
    ``steady_tol`` of their range and it lasts at least ``min_steady_s``, *transient*
    otherwise; NRMSE per class (over the channel's overall standard deviation, so the
    classes compare on one scale).
Per operating region
    Quantile bins of a variable (the first output by default) on the real runs; NRMSE
    per bin.
Per frequency band
    The magnitude-squared coherence of each residual channel with each input (Welch,
    ``scipy.signal.coherence``), averaged over runs and over each band: high coherence
    means the gap is linearly driven by that input there (wrong dynamics), low means
    noise or a nonlinear effect. The model-error model (:mod:`~ssme_detect.gap.model_error`)
    gives the same by frequency with a confidence region.
Whiteness and cross-correlation (Ljung)
    The residual's autocorrelation and its cross-correlation with each input over lags
    :math:`-L \dots L`, with the 99 % band :math:`\pm 2.576/\sqrt{N}` of a white
    residual; the Ljung-Box statistic of each channel (``statsmodels``). Peaks at
    negative lags (the residual leading the input) point to feedback.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from ssme_detect.core.errors import DataError, describe

__all__ = [
    "Z99",
    "band_coherence",
    "channel_nrmse",
    "correlations",
    "region_nrmse",
    "segment_nrmse",
    "segments",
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


def segments(
    u: np.ndarray,
    y_sim: np.ndarray,
    dt: float,
    *,
    steady_tol: float = 0.03,
    min_steady_s: float = 1.0,
    min_size: int = 5,
    penalty: float = 0.3,
) -> list[tuple[int, int, str]]:
    """Change-point segments ``(start, end, "steady"|"transient")`` of one run."""
    import ruptures as rpt

    x = np.concatenate(
        [np.asarray(u, dtype=np.float64), np.asarray(y_sim, dtype=np.float64)], axis=1
    )
    x = np.where(np.isfinite(x), x, np.nanmean(x, axis=0))
    # holds and ramps are piecewise constant in the rates: segment the first differences
    d = np.diff(x, axis=0)
    sd = d.std(axis=0)
    z = d / np.where(sd > 0, sd, 1.0)
    n, c = z.shape
    algo = rpt.Pelt(model="l2", min_size=min_size, jump=1).fit(z)
    ends = [e + 1 for e in algo.predict(pen=penalty * c * np.log(n))]  # samples, not rates
    ends[-1] = x.shape[0]
    u_arr = np.asarray(u, dtype=np.float64)
    span = np.nanmax(u_arr, axis=0) - np.nanmin(u_arr, axis=0)
    span = np.where(span > 0, span, 1.0)
    out, start = [], 0
    for end in ends:
        seg = u_arr[start:end]
        moves = (np.nanmax(seg, axis=0) - np.nanmin(seg, axis=0)) / span
        steady = bool(np.all(moves <= steady_tol)) and (end - start) * dt >= min_steady_s
        out.append((start, end, "steady" if steady else "transient"))
        start = end
    return out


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
    """NRMSE per channel in quantile bins of ``variable`` ``(n_runs, n_samples)``."""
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
        bins.append({"lo": float(lo), "hi": float(hi), "fraction": float(m.mean()),
                     "nrmse": _nrmse(ee, r, _overall_std(r)).tolist()})  # fmt: skip
    return {"bins": bins}


def band_coherence(
    residual: np.ndarray,
    u: np.ndarray,
    dt: float,
    bands_hz: Sequence[tuple[float, float]],
    *,
    nperseg: int = 64,
) -> np.ndarray:
    """Coherence ``(bands, residual channels, inputs)`` averaged over runs and each band."""
    from scipy.signal import coherence

    e = np.asarray(residual, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    if e.ndim == 2:
        e, uu = e[None], uu[None]
    fs = 1.0 / dt
    out = np.zeros((len(bands_hz), e.shape[2], uu.shape[2]))
    count = np.zeros_like(out)
    for i in range(e.shape[0]):
        ok = np.isfinite(e[i]).all(axis=1)
        if ok.sum() < nperseg:
            continue
        ei = np.where(np.isfinite(e[i]), e[i], 0.0)
        for j in range(e.shape[2]):
            for m in range(uu.shape[2]):
                if np.std(uu[i, :, m]) == 0 or np.std(ei[:, j]) == 0:
                    continue
                f, cxy = coherence(ei[:, j], uu[i, :, m], fs=fs, nperseg=nperseg)
                for b, (lo, hi) in enumerate(bands_hz):
                    sel = (f >= lo) & (f < hi)
                    if sel.any():
                        out[b, j, m] += float(cxy[sel].mean())
                        count[b, j, m] += 1
    return np.where(count > 0, out / np.maximum(count, 1), np.nan)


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
