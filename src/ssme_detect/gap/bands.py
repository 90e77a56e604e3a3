r"""The gap by frequency: bands set by the sampling rate, masked where the input is silent.

Bands
    With the Nyquist frequency :math:`f_N = 1/(2\Delta t)`, four octave-pairs down from it:
    :math:`[0, f_N/64), [f_N/64, f_N/16), [f_N/16, f_N/4), [f_N/4, f_N]`. At 25 Hz these
    are 0-0.2, 0.2-0.8, 0.8-3.1 and 3.1-12.5 Hz (the SSME's throttle, valve, feed-system
    and sensor ranges); at 610 Hz 0-4.8, 4.8-19, 19-76 and 76-305 Hz; at 0.25 Hz the
    same fractions of 0.125 Hz.
Welch segments
    ``nperseg`` is the power of two nearest a quarter of the shortest run, within 64-1024
    samples (four segments, halved again by Welch's overlap: seven averages). Its bins
    lie :math:`f_s/\mathrm{nperseg}` apart; the 0 Hz bin is left out of every band (the
    segments' means are removed), so the lowest band holds a bin once ``nperseg`` is 256
    or more (runs of about 1,000 samples) and is NaN below that.
Input power
    The Welch spectrum :math:`S_{uu}(f)` of each input, averaged over the runs. A band or
    frequency where it is more than ``floor_db`` (40 dB) below the input's peak carries
    no excitation: coherence and model error there say nothing and are masked (NaN, and
    left out of the significant frequencies).
Coherence
    The magnitude-squared coherence :math:`|S_{eu}|^2/(S_{ee}S_{uu})` of each residual
    channel with each input (``scipy.signal.coherence``), averaged over the runs and over
    each band: high means the gap is linearly driven by that input there (wrong
    dynamics), low means noise or a nonlinear effect.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

__all__ = ["FLOOR_DB", "band_coherence", "bands_for", "input_power", "welch_nperseg"]

#: An input more than this far below its peak [dB] carries no excitation.
FLOOR_DB = 40.0


def bands_for(dt: float) -> tuple[tuple[float, float], ...]:
    """The four bands of the sampling interval ``dt`` [s] (see the module notes)."""
    f_n = 0.5 / dt
    edges = [0.0, f_n / 64, f_n / 16, f_n / 4, f_n]
    return tuple((float(a), float(b)) for a, b in itertools.pairwise(edges))


def welch_nperseg(n_samples: int) -> int:
    """Welch segment length for runs of ``n_samples`` (see the module notes)."""
    target = max(n_samples, 1) / 4
    return int(min(1024, max(64, 2 ** round(np.log2(max(target, 1.0))))))


def input_power(u: np.ndarray, dt: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies ``(F,)`` and the inputs' Welch spectra in dB below each one's peak
    ``(F, m)`` (0 at the peak), averaged over the runs ``u`` ``(R, N, m)``."""
    from scipy.signal import welch

    uu = np.asarray(u, dtype=np.float64)
    if uu.ndim == 2:
        uu = uu[None]
    seg = min(nperseg, uu.shape[1])
    x = np.where(np.isfinite(uu), uu, np.nanmean(uu, axis=1, keepdims=True))
    f, p = welch(np.nan_to_num(x), fs=1.0 / dt, nperseg=seg, axis=1, detrend="constant")
    mean = p.mean(axis=0)  # (F, m)
    peak = mean.max(axis=0)
    with np.errstate(divide="ignore"):
        db = 10.0 * np.log10(np.where(peak > 0, mean / np.where(peak > 0, peak, 1.0), 0.0))
    return f, np.where(np.isfinite(db), db, -np.inf)


def _in_band(f: np.ndarray, lo: float, hi: float, *, last: bool) -> np.ndarray:
    """The bins of ``[lo, hi)`` (``[lo, hi]`` for the last band), never 0 Hz."""
    return (f > 0) & (f >= lo) & ((f <= hi) if last else (f < hi))


def band_coherence(
    residual: np.ndarray,
    u: np.ndarray,
    dt: float,
    bands_hz: Sequence[tuple[float, float]],
    *,
    nperseg: int = 64,
    floor_db: float | None = None,
) -> np.ndarray:
    """Coherence ``(bands, residual channels, inputs)`` averaged over runs and each band;
    with ``floor_db``, NaN in a band where the input is that far below its peak."""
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
                    sel = _in_band(f, lo, hi, last=b == len(bands_hz) - 1)
                    if sel.any():
                        out[b, j, m] += float(cxy[sel].mean())
                        count[b, j, m] += 1
    coh = np.where(count > 0, out / np.maximum(count, 1), np.nan)
    if floor_db is not None:
        f, db = input_power(uu, dt, nperseg)
        for b, (lo, hi) in enumerate(bands_hz):
            sel = _in_band(f, lo, hi, last=b == len(bands_hz) - 1)
            for m in range(uu.shape[2]):
                if not sel.any() or float(db[sel, m].max()) < -floor_db:
                    coh[b, :, m] = np.nan
    return coh
