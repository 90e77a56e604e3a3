r"""Compiled scan of the windowed GLR (:mod:`~ssme_detect.detect.glr`).

The buffer holds the last :math:`M` whitened residuals :math:`z_j = L^{-1} r_j`, oldest
first; ``count`` of them are valid. For a window of the last :math:`n` samples,

* a **step** signature (:math:`W_i = W` for all :math:`i`) needs only the running sum
  :math:`e_n = \sum_{j>k-n} z_j`, accumulated backwards through the buffer:
  :math:`d_n = W^\top e_n`, :math:`C_n = n\,W^\top W`, so
  :math:`\ell_n = e_n^\top P\,e_n / n` with the projector
  :math:`P = W (W^\top W)^{-1} W^\top`; the scan costs :math:`O(M p^2)` per sample;
* a **dynamic** signature aligns :math:`W_0 \dots W_{n-1}` with the window:
  :math:`d_n = \sum_{i<n} W_i^\top z_{k-n+1+i}`, :math:`\ell_n = d_n^\top C_n^{-1} d_n`,
  :math:`O(M^2 p q)` per sample.

:func:`glr_scan` is the scan of one buffer; :func:`glr_block` runs the detector over a
block of samples (the streaming and batch drivers both call it). A NaN sample (a
dropout) leaves the buffer and the statistic unchanged and cannot alarm; an alarm
empties the buffer when ``restart`` is set.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["glr_block", "glr_scan"]


@njit(cache=True)
def glr_scan(
    buf: np.ndarray,
    count: int,
    w: np.ndarray,
    c_inv: np.ndarray,
    proj: np.ndarray,
    step: bool,
) -> tuple[float, int]:
    """Largest :math:`\\ell_n` over the windows ``n = 1..count`` of ``buf`` ``(M, p)``,
    and its ``n`` (1 when the buffer is empty)."""
    m, p = buf.shape
    q = w.shape[2]
    best = 0.0
    best_n = 1
    e = np.zeros(p)
    d = np.empty(q)
    for n in range(1, count + 1):
        if step:
            for j in range(p):
                e[j] += buf[m - n, j]
            s = 0.0
            for i in range(p):
                t = 0.0
                for j in range(p):
                    t += proj[i, j] * e[j]
                s += e[i] * t
            s /= n
        else:
            for a in range(q):
                d[a] = 0.0
            for i in range(n):
                row = m - n + i
                for j in range(p):
                    z = buf[row, j]
                    for a in range(q):
                        d[a] += w[i, j, a] * z
            s = 0.0
            ci = c_inv[n - 1]
            for a in range(q):
                t = 0.0
                for b in range(q):
                    t += ci[a, b] * d[b]
                s += d[a] * t
        if s > best:
            best = s
            best_n = n
    return best, best_n


@njit(cache=True)
def glr_block(
    zw: np.ndarray,
    w: np.ndarray,
    c_inv: np.ndarray,
    proj: np.ndarray,
    step: bool,
    threshold: float,
    restart: bool,
    buf: np.ndarray,
    count: np.ndarray,
    last: np.ndarray,
    last_n: np.ndarray,
    stat: np.ndarray,
    alarm: np.ndarray,
    skipped: np.ndarray,
) -> None:
    """Run ``R`` streams over ``N`` whitened samples ``zw`` ``(R, N, p)``.

    ``buf`` ``(R, M, p)``, ``count``, ``last`` (statistic) and ``last_n`` (window of the
    maximum) ``(R,)`` carry the state across blocks; ``stat``, ``alarm``, ``skipped``
    ``(R, N)`` receive the outputs.
    """
    n_runs, n_samples, p = zw.shape
    m = buf.shape[1]
    for r in range(n_runs):
        b = buf[r]
        cnt = int(count[r])
        cur = last[r]
        cur_n = last_n[r]
        for k in range(n_samples):
            missing = False
            for j in range(p):
                if math.isnan(zw[r, k, j]):
                    missing = True
            if missing:
                stat[r, k] = cur
                alarm[r, k] = False
                skipped[r, k] = True
                continue
            skipped[r, k] = False
            for i in range(m - 1):
                for j in range(p):
                    b[i, j] = b[i + 1, j]
            for j in range(p):
                b[m - 1, j] = zw[r, k, j]
            cnt = min(cnt + 1, m)
            cur, n_best = glr_scan(b, cnt, w, c_inv, proj, step)
            cur_n = float(n_best)
            fired = cur >= threshold
            stat[r, k] = cur
            alarm[r, k] = fired
            if fired and restart:
                b[:, :] = 0.0
                cnt = 0
                cur = 0.0
                cur_n = 1.0
        count[r] = cnt
        last[r] = cur
        last_n[r] = cur_n
