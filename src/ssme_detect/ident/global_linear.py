r"""The peer baseline: one global linear model identified by N4SID (``sippy-unipi``).

A single linear time-invariant model fitted to all the identification records at once,

.. math::  x(n+1) = A x(n) + B \tilde u(n), \qquad \tilde y(n) = C x(n) + D \tilde u(n),

in channels normalised by the pooled mean and standard deviation
(:math:`\tilde u = (u - \bar u)/\sigma_u`, likewise :math:`y`), with the records
concatenated. Its order is chosen by k-fold cross-validation over the records: each
candidate order is fitted on the other folds and scored by the free-run NRMSE on the
held-out records. It is what the linked quasilinear model has to beat.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError

__all__ = ["GlobalLinearModel", "fit_n4sid", "nrmse", "select_order_cv"]


def nrmse(y_true: np.ndarray, y_pred: np.ndarray) -> np.ndarray:
    """RMS error per channel divided by the channel's range over the record (a fraction)."""
    yt = np.asarray(y_true, dtype=float).reshape(-1, np.shape(y_true)[-1])
    yp = np.asarray(y_pred, dtype=float).reshape(-1, np.shape(y_pred)[-1])
    rng = np.ptp(yt, axis=0)
    rms = np.sqrt(np.mean((yt - yp) ** 2, axis=0))
    return rms / np.where(rng > 0, rng, np.nan)


@dataclass(frozen=True, eq=False)
class GlobalLinearModel:
    """An N4SID state-space model in normalised channels."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    u_mean: np.ndarray
    u_std: np.ndarray
    y_mean: np.ndarray
    y_std: np.ndarray

    @property
    def order(self) -> int:
        """State dimension."""
        return int(self.a.shape[0])

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Free-run outputs for inputs ``u`` ``(n_samples, m)``, from the steady state of
        ``u[0]`` (raises if the model has no steady state there)."""
        us = (np.asarray(u, dtype=float) - self.u_mean) / self.u_std
        n = self.order
        try:
            x = np.linalg.solve(np.eye(n) - self.a, self.b @ us[0])
        except np.linalg.LinAlgError:
            raise DataError("the global linear model has a pole at 1: no steady state") from None
        ys = np.empty((us.shape[0], self.c.shape[0]))
        for k in range(us.shape[0]):
            ys[k] = self.c @ x + self.d @ us[k]
            x = self.a @ x + self.b @ us[k]
        return ys * self.y_std + self.y_mean


def _stats(parts: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    allv = np.concatenate(parts)
    std = allv.std(axis=0)
    return allv.mean(axis=0), np.where(std > 0, std, 1.0)


def fit_n4sid(
    records_u: Sequence[np.ndarray],
    records_y: Sequence[np.ndarray],
    order: int,
    *,
    block_rows: int = 10,
) -> GlobalLinearModel:
    """N4SID on the concatenated records (each ``(n_samples, m)`` / ``(n_samples, p)``).

    Uses ``sippy_unipi.OLSims_methods.OLSims`` with N4SID weights, ``block_rows`` future
    block rows, the given order and no feed-through (the engine is strictly proper).
    (``nfoursid`` was tried first: its cost grows with the square of the record length,
    about 2 s and 0.7 GB at 6,000 samples, against 0.1 s here.)
    """
    import contextlib
    import io

    from sippy_unipi.OLSims_methods import OLSims

    if order < 1 or order > block_rows * records_y[0].shape[1]:
        raise ConfigError(
            f"order must be in [1, block_rows * n_outputs = {block_rows * records_y[0].shape[1]}]"
            f"; got {order}"
        )
    um, us = _stats(records_u)
    ym, ys = _stats(records_y)
    u = (np.concatenate(records_u) - um) / us
    y = (np.concatenate(records_y) - ym) / ys
    with contextlib.redirect_stdout(io.StringIO()):  # sippy prints Kalman-gain notes
        a, b, c, d = OLSims(
            y.T, u.T, block_rows, weights="N4SID", fixed_order=order, D_required=False
        )[:4]
    return GlobalLinearModel(
        np.asarray(a, dtype=float),
        np.asarray(b, dtype=float),
        np.asarray(c, dtype=float),
        np.asarray(d, dtype=float),
        um,
        us,
        ym,
        ys,
    )


def select_order_cv(
    records_u: Sequence[np.ndarray],
    records_y: Sequence[np.ndarray],
    orders: Sequence[int],
    *,
    folds: int = 5,
    block_rows: int = 10,
) -> tuple[int, dict[int, float]]:
    """Order with the lowest mean held-out free-run NRMSE over ``folds`` folds of records."""
    n_rec = len(records_u)
    if n_rec < folds:
        raise ConfigError(f"need at least folds={folds} records; got {n_rec}")
    fold_of = np.arange(n_rec) % folds
    scores: dict[int, float] = {}
    for order in orders:
        errs = []
        for f in range(folds):
            train = [i for i in range(n_rec) if fold_of[i] != f]
            test = [i for i in range(n_rec) if fold_of[i] == f]
            model = fit_n4sid(
                [records_u[i] for i in train],
                [records_y[i] for i in train],
                order,
                block_rows=block_rows,
            )
            if np.max(np.abs(np.linalg.eigvals(model.a))) >= 1.0:
                errs.append(np.inf)
                continue
            for i in test:
                errs.append(float(np.nanmean(nrmse(records_y[i], model.simulate(records_u[i])))))
        scores[int(order)] = float(np.mean(errs))
    best = min(scores, key=scores.__getitem__)
    return best, scores
