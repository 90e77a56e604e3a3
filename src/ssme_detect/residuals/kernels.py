r"""Compiled step of the residual generators (:mod:`ssme_detect.residuals.generators`).

One step of the alpha-canonical recursion (eqs. 7-10),

.. math::
    x(n+1) = A_0\,x(n) + L\,[f(n) - y_0] + B\,[u(n) - u_0],\qquad
    \hat y(n+1) = y_0 + C\,x(n+1),

with :math:`f = y` (state-variable filter) or :math:`f = \hat y` (state-space model),
is :func:`advance`. :func:`residual_block` runs it over whole records (batch mode) and
:func:`stream_step` over one sample of one stream (streaming mode, with its input
checks); both call :func:`advance`, so streaming and batch are one implementation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["advance", "residual_block", "stream_step"]


@njit(cache=True)
def advance(
    a0: np.ndarray,
    gain: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    y0: np.ndarray,
    u0: np.ndarray,
    x: np.ndarray,
    f: np.ndarray,
    u: np.ndarray,
    x_new: np.ndarray,
    y_new: np.ndarray,
) -> None:
    """One step: ``x_new``, ``y_new`` from the state ``x``, the fed output ``f`` and ``u``."""
    n = x.shape[0]
    p = f.shape[0]
    m = u.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += a0[i, j] * x[j]
        for j in range(p):
            s += gain[i, j] * (f[j] - y0[j])
        for j in range(m):
            s += b[i, j] * (u[j] - u0[j])
        x_new[i] = s
    for i in range(p):
        s = y0[i]
        for j in range(n):
            s += c[i, j] * x_new[j]
        y_new[i] = s


@njit(cache=True)
def residual_block(
    a0: np.ndarray,
    gain: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    y0: np.ndarray,
    u0: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    feed: bool,
    x: np.ndarray,
    y_hat: np.ndarray,
    pred: np.ndarray,
    states: np.ndarray,
) -> None:
    """Run ``R`` records of ``K`` samples.

    The scheduled matrices carry the run and time axes (``gain`` ``(R, K, n, p)`` and so
    on; broadcast views are fine). ``x`` ``(R, n)`` and ``y_hat`` ``(R, p)`` carry the
    state in and out; ``pred`` ``(R, K, p)`` and ``states`` ``(R, K, n)`` receive the
    prediction and the state in force at each sample.
    """
    n_runs, n_samples = u.shape[0], u.shape[1]
    x_new = np.empty(x.shape[1])
    y_new = np.empty(y_hat.shape[1])
    for r in range(n_runs):
        for k in range(n_samples):
            pred[r, k, :] = y_hat[r]
            states[r, k, :] = x[r]
            f = y[r, k] if feed else y_hat[r]
            advance(
                a0, gain[r, k], b[r, k], c[r, k], y0[r, k], u0[r, k], x[r], f, u[r, k], x_new, y_new
            )
            x[r, :] = x_new
            y_hat[r, :] = y_new


@njit(cache=True)
def stream_step(
    a0: np.ndarray,
    gain: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    y0: np.ndarray,
    u0: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    feed: bool,
    x: np.ndarray,
    y_hat: np.ndarray,
    pred: np.ndarray,
    res: np.ndarray,
) -> int:
    """One sample of one stream, in place; returns 0, or 1/2 if ``u``/``y`` is not finite.

    On a non-finite input nothing changes, so the caller can raise and lose nothing.
    """
    for j in range(u.shape[0]):
        if not math.isfinite(u[j]):
            return 1
    for j in range(y.shape[0]):
        if not math.isfinite(y[j]):
            return 2
    x_new = np.empty(x.shape[0])
    y_new = np.empty(y.shape[0])
    for j in range(y.shape[0]):
        pred[j] = y_hat[j]
        res[j] = y[j] - y_hat[j]
    f = y if feed else y_hat
    advance(a0, gain, b, c, y0, u0, x, f, u, x_new, y_new)
    x[:] = x_new
    y_hat[:] = y_new
    return 0
