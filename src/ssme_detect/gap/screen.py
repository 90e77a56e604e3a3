r"""Fitting a parameter that changes the prediction only in steps: a deadband's width.

A deadband's staircase stays the same while its width moves between two of the
command's excursions, so the misfit is piecewise constant in the width, with minima as
narrow as those pieces (a thousand or more over the bounds on the blind check's throttle
profiles, most of them far narrower than any grid step). A grid steps over such a
minimum and a local refinement finds no slope to follow. :func:`screen_pieces` takes every distinct
output the effect gives over its bounds (:attr:`~ssme_detect.gap.effects.Effect.pieces`)
and scores each with a linear surrogate of the simulator about the prediction without
the effect,

.. math::
    \hat y_{rkj}(\theta) = y_{rkj}(\theta_0)
    + \sum_{l=0}^{L-1} h_{rlj}\,\delta_{r,k-l}(\theta),
    \qquad \delta(\theta) = u'(\theta) - u,

one finite impulse response of :math:`L` taps per run :math:`r` and output :math:`j`,
fitted by least squares to the simulator's own responses at the grid points already run.
The surrogate only ranks: the ``confirm`` best pieces by it are run through the
simulator, and the caller keeps the best of those and of the grid.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import fftconvolve

from ssme_detect.gap.model_error import lag_matrix

__all__ = ["CONFIRM", "MEMORY_S", "fir_responses", "screen_pieces"]

#: The surrogate's memory [s]: the engine's pumps and chamber settle well within it.
MEMORY_S = 1.0
#: How many of the surrogate's best pieces the simulator runs.
CONFIRM = 8


def fir_responses(deltas: np.ndarray, changes: np.ndarray, taps: int) -> np.ndarray:
    """Per run and output, the impulse response ``(R, taps, p)`` that best maps the input
    changes ``deltas`` ``(G, R, N)`` to the output changes ``changes`` ``(G, R, N, p)``
    (least squares over the ``G`` examples and the samples; samples where any output
    change is not finite are left out)."""
    g, r, n = deltas.shape
    p = changes.shape[3]
    h = np.zeros((r, taps, p))
    for i in range(r):
        x = np.concatenate([lag_matrix(np.nan_to_num(deltas[m, i])[:, None], taps)
                            for m in range(g)])  # fmt: skip
        y = changes[:, i].reshape(g * n, p)
        ok = np.isfinite(y).all(axis=1)
        if ok.sum() >= taps:
            h[i] = np.linalg.lstsq(x[ok], y[ok], rcond=None)[0]
    return h


def screen_pieces(
    thetas: np.ndarray,
    deltas: np.ndarray,
    residual: np.ndarray,
    weights: np.ndarray,
    grid_deltas: np.ndarray,
    grid_changes: np.ndarray,
    dt: float,
    confirm: int,
) -> np.ndarray:
    """The ``confirm`` pieces with the least surrogate misfit, best first.

    Parameters
    ----------
    thetas, deltas
        Each piece's parameter ``(M,)`` and its input change ``(M, R, N)``.
    residual
        The real outputs less the prediction without the effect ``(R, N, p)``; NaN where
        a sample is missing.
    weights
        Each output's weight in the misfit ``(p,)``.
    grid_deltas, grid_changes
        The simulator's examples: input changes ``(G, R, N)`` and the output changes
        they caused ``(G, R, N, p)``.
    dt
        The sample interval [s]: the surrogate has ``MEMORY_S / dt`` taps (at least 2, at
        most half a run).
    confirm
        How many pieces to return.
    """
    n = deltas.shape[2]
    taps = int(min(max(2, math.ceil(MEMORY_S / dt)), max(2, n // 2)))
    h = fir_responses(grid_deltas, grid_changes, taps)
    ok = np.isfinite(residual)
    e = np.where(ok, residual, 0.0)
    cost = np.zeros(thetas.shape[0])
    for i in range(deltas.shape[1]):
        for j in range(residual.shape[2]):
            if weights[j] == 0:
                continue
            pred = fftconvolve(np.nan_to_num(deltas[:, i]), h[i, None, :, j], axes=1)[:, :n]
            miss = np.where(ok[None, i, :, j], e[None, i, :, j] - pred, 0.0)
            cost += weights[j] * np.sum(miss * miss, axis=1)
    order = np.argsort(cost, kind="stable")
    return np.asarray(thetas)[order[: max(int(confirm), 0)]]
