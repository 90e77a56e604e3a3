r"""Sensor noise of real runs when nobody knows it: from steady stretches, or second differences.

For a record :math:`y_k = s_k + e_k`, a signal :math:`s` plus white noise of standard
deviation :math:`\sigma`, two estimates, each from a robust scale (the median absolute
deviation, times 1.4826 for a normal law), so that steps and spikes do not count:

``steady``
    Where every input has held its value for a while, the output settles and its first
    differences are the noise's, of variance :math:`2\sigma^2`:
    :math:`\hat\sigma = 1.4826\,\operatorname{MAD}(\Delta y) / \sqrt 2` over the second half
    of every stretch of at least ``min_hold`` samples with constant inputs (the first half
    is left to the transient). Used where such stretches give at least 50 differences.
``second differences``
    Otherwise: :math:`\Delta^2 y_k = y_{k+1} - 2 y_k + y_{k-1}` carries :math:`\Delta^2 e`, of
    variance :math:`6\sigma^2`, and :math:`\Delta^2 s`, small where :math:`s` is slow against
    the sampling: :math:`\hat\sigma = 1.4826\,\operatorname{MAD}(\Delta^2 y)/\sqrt 6`. Where
    the signal moves fast between samples :math:`\Delta^2 s` adds to it, so this one is an
    upper bound.

The report says which was used for each output.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import DataError
from ssme_detect.core.intake import RealRuns

__all__ = ["NoiseEstimate", "estimate_noise_sd"]

_MAD_TO_SD = 1.482602218505602  # 1 / Phi^-1(3/4)
_MIN_DIFFS = 50


@dataclass(frozen=True)
class NoiseEstimate:
    """One output's estimated noise SD and how it was estimated."""

    sd: float
    method: str  # "steady" or "second differences"
    n: int  # the differences it rests on


def _mad_sd(x: np.ndarray) -> float:
    return _MAD_TO_SD * float(np.median(np.abs(x - np.median(x))))


def _steady_rows(u: np.ndarray, min_hold: int) -> np.ndarray:
    """``(N,)`` mask: the second half of every stretch of constant inputs of >= min_hold."""
    n = u.shape[0]
    mask = np.zeros(n, dtype=bool)
    if u.shape[1] == 0 or n < 2:
        return mask
    scale = max(float(np.nanmax(np.abs(u))), 1.0)
    moved = np.any(np.abs(np.diff(u, axis=0)) > 1e-12 * scale, axis=1)
    edges = np.flatnonzero(moved) + 1  # first sample of each new hold
    starts = np.r_[0, edges]
    ends = np.r_[edges, n]
    for a, b in zip(starts, ends, strict=True):
        if b - a >= min_hold:
            mask[a + (b - a) // 2 : b] = True
    return mask


def estimate_noise_sd(
    runs: RealRuns, *, outputs: Sequence[str] | None = None, min_hold: int = 10
) -> dict[str, NoiseEstimate]:
    """The noise SD of the ``outputs`` of ``runs`` (all by default), pooled over the runs
    (module notes)."""
    out = {}
    steady = [_steady_rows(runs.u[i], min_hold) for i in range(runs.n_runs)]
    names = runs.outputs if outputs is None else tuple(outputs)
    for name in names:
        j = runs.outputs.index(name)
        d1 = []
        for i in range(runs.n_runs):
            y = runs.y[i, :, j]
            both = steady[i][1:] & steady[i][:-1]  # a difference inside a steady half
            d1.append(np.diff(y)[both])
        first = np.concatenate(d1) if d1 else np.zeros(0)
        first = first[np.isfinite(first)]
        if first.size >= _MIN_DIFFS:
            out[name] = NoiseEstimate(_mad_sd(first) / np.sqrt(2.0), "steady", int(first.size))
            continue
        d2 = np.concatenate([np.diff(runs.y[i, :, j], n=2) for i in range(runs.n_runs)])
        d2 = d2[np.isfinite(d2)]
        if d2.size < 10:
            raise DataError(
                f"output {name!r}: {d2.size} second differences are too few to estimate its "
                "noise; give its noise level"
            )
        out[name] = NoiseEstimate(_mad_sd(d2) / np.sqrt(6.0), "second differences", int(d2.size))
    return out
