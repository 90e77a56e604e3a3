r"""Residual statistics scheduled on the operating condition and its rate.

An identified model's residual is not white noise about zero: where the model fits less
well (in transients, far from the identification points) it carries a deterministic
error, so one covariance for every condition is too wide where the model fits and too
narrow where it does not. :class:`ConditionalStats` learns, from fault-free runs, a bias
and a covariance per *cell* of a condition vector :math:`\rho_k` (for instance the
schedule and its recent rate of change, :func:`condition_features`),

.. math::
    b_c = \overline{r_k}\big|_{\rho_k \in c}, \qquad
    S_c = \overline{(r_k - b_c)(r_k - b_c)^\top}\big|_{\rho_k \in c},

and whitens each sample by its own cell,

.. math::  z_k = L_{c(k)}^{-1}\,(r_k - b_{c(k)}), \qquad S_c = L_c L_c^\top ,

so that :math:`z` is close to :math:`N(0, I)` in every cell on fault-free data and any
test built for Gaussian residuals (chi-square, CUSUM, GLR) runs on it with one threshold,
calibrated as before to the total false-alarm rate. A cell with fewer than
``min_samples`` fault-free samples takes the pooled bias and covariance. A sample whose
residual or condition is missing (NaN) is left out of the fit and is NaN in :math:`z`
(the detectors' policy for a missing sample).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg import solve_triangular

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_positive, real_array
from ssme_detect.detect.gaussian import cholesky_factor

__all__ = ["ConditionalStats", "condition_features"]


def condition_features(sched: np.ndarray, dt: float, memory_s: float) -> np.ndarray:
    r"""The schedule and its rate over the last ``memory_s`` seconds, per sample.

    .. math::  \rho_k = \left(s_k,\ \frac{s_k - s_{k-m}}{m\,\Delta t}\right),
               \qquad m = \mathrm{round}(\text{memory\_s}/\Delta t),

    with :math:`s_{k-m}` held at :math:`s_0` before the record starts. A rate over a
    window, not the instantaneous one, keeps a transient's cells for the time the model's
    error takes to settle after the schedule stops moving.

    Parameters
    ----------
    sched
        Schedule ``(R, N, c)`` (or ``(N, c)``).
    dt
        Sample interval [s].
    memory_s
        Window of the rate [s].

    Returns
    -------
    numpy.ndarray
        ``(R, N, 2c)`` (or ``(N, 2c)``): the schedule, then its rate per second.
    """
    s = real_array("sched", sched)
    if s.ndim not in (2, 3) or s.shape[-2] == 0 or not np.all(np.isfinite(s)):
        raise DataError(f"sched must be a finite (N, c) or (R, N, c) array; got {describe(sched)}")
    step = check_positive("dt", dt)
    m = max(1, round(check_positive("memory_s", memory_s) / step))
    past = np.concatenate([np.repeat(s[..., :1, :], m, axis=-2), s], axis=-2)
    past = past[..., : s.shape[-2], :]
    return np.concatenate([s, (s - past) / (m * step)], axis=-1)


class ConditionalStats:
    """Bias and covariance of fault-free residuals per cell of a condition vector.

    Parameters
    ----------
    edges
        Bin edges per condition variable (strictly increasing); values below the first
        or above the last edge fall in the end bins. A variable with no interior edge
        (``[]``) is one bin.
    min_samples
        Fewest fault-free samples a cell needs for its own estimate; others take the
        pooled one.

    Attributes
    ----------
    bias_, chol_
        Per cell ``(n_cells, p)`` and ``(n_cells, p, p)``, after :meth:`fit`.
    counts_
        Fault-free samples per cell.
    """

    def __init__(self, edges: Sequence[Sequence[float]], *, min_samples: int = 200) -> None:
        if isinstance(edges, str | bytes) or not isinstance(edges, Sequence | np.ndarray):
            raise ConfigError(
                f"edges must be a list of bin edges per condition variable; got {describe(edges)}"
            )
        self.edges = []
        for i, e in enumerate(edges):
            if isinstance(e, str | bytes) or not isinstance(e, Sequence | np.ndarray):
                raise ConfigError(
                    f"edges[{i}] must be a sequence of bin edges (e.g. [85.0], or [] for one "
                    f"bin); got {describe(e)}"
                )
            a = real_array(f"edges[{i}]", e).reshape(-1) if len(e) else np.zeros(0)
            if not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0):
                raise ConfigError(
                    f"edges[{i}] must be finite and strictly increasing; got {describe(e)}"
                )
            self.edges.append(a)
        if not self.edges:
            raise ConfigError("edges must give the bins of at least one condition variable")
        if isinstance(min_samples, bool) or not isinstance(min_samples, int) or min_samples < 2:
            raise ConfigError(f"min_samples must be an integer >= 2; got {describe(min_samples)}")
        self.min_samples = min_samples
        self._shape = tuple(len(e) + 1 for e in self.edges)

    @property
    def n_cells(self) -> int:
        """Number of cells (the product of the bins per variable)."""
        return int(np.prod(self._shape))

    def cells(self, condition: np.ndarray) -> np.ndarray:
        """The cell of each sample of ``condition`` ``(..., c)``; -1 where a variable is NaN."""
        rho = real_array("condition", condition, error=DataError)
        if rho.ndim < 1 or rho.shape[-1] != len(self.edges):
            raise DataError(
                f"condition must have {len(self.edges)} variables in its last axis; got "
                f"{describe(condition)}"
            )
        idx = [np.searchsorted(e, rho[..., i], side="right") for i, e in enumerate(self.edges)]
        cell = np.ravel_multi_index(tuple(idx), self._shape)
        return np.where(np.all(np.isfinite(rho), axis=-1), cell, -1)

    def fit(self, residual: np.ndarray, condition: np.ndarray) -> ConditionalStats:
        """Estimate each cell's bias and covariance from fault-free ``residual``.

        ``residual`` is ``(R, N, p)`` (NaN samples are left out) and ``condition``
        ``(R, N, c)`` or ``(1, N, c)`` (shared by every run).
        """
        r, cell = self._aligned(residual, condition)
        ok = np.all(np.isfinite(r), axis=-1) & (cell >= 0)
        flat, cflat = r[ok], cell[ok]
        p = r.shape[-1]
        if flat.shape[0] < max(self.min_samples, p + 1):
            raise DataError(
                f"residual has {flat.shape[0]} finite samples; fitting needs at least "
                f"{max(self.min_samples, p + 1)}"
            )
        pooled_b = flat.mean(axis=0)
        pooled_s = _cov(flat - pooled_b)
        self.bias_ = np.broadcast_to(pooled_b, (self.n_cells, p)).copy()
        self.chol_ = np.broadcast_to(cholesky_factor(pooled_s), (self.n_cells, p, p)).copy()
        self.counts_ = np.bincount(cflat, minlength=self.n_cells)
        for c in np.flatnonzero(self.counts_ >= self.min_samples):
            x = flat[cflat == c]
            b = x.mean(axis=0)
            self.bias_[c] = b
            self.chol_[c] = cholesky_factor(_cov(x - b, floor=pooled_s))
        return self

    def transform(self, residual: np.ndarray, condition: np.ndarray) -> np.ndarray:
        """:math:`z_k = L_{c(k)}^{-1}(r_k - b_{c(k)})`, the shape of ``residual``."""
        if not hasattr(self, "chol_"):
            raise ConfigError("ConditionalStats must be fitted before transform (call fit)")
        r, cell = self._aligned(residual, condition)
        if r.shape[-1] != self.bias_.shape[1]:
            raise DataError(f"residual must have {self.bias_.shape[1]} channels; got {r.shape[-1]}")
        out = np.full(r.shape, np.nan)
        ok = np.all(np.isfinite(r), axis=-1) & (cell >= 0)
        for c in np.unique(cell[ok]):
            sel = ok & (cell == c)
            x = r[sel] - self.bias_[c]
            out[sel] = solve_triangular(self.chol_[c], x.T, lower=True).T
        return out

    def whitened(self, vector: np.ndarray, condition: np.ndarray) -> np.ndarray:
        """:math:`L_c^{-1} v` (no bias) for the cell of one ``condition`` ``(c,)``: a
        fault's shift or signature seen in the whitened residual there."""
        if not hasattr(self, "chol_"):
            raise ConfigError("ConditionalStats must be fitted before whitened (call fit)")
        at = real_array("condition", condition, error=DataError)
        if at.shape != (len(self.edges),) or not np.all(np.isfinite(at)):
            raise DataError(
                f"condition must be one finite point of {len(self.edges)} variables; got "
                f"{describe(condition)}"
            )
        c = int(self.cells(at[None])[0])
        v = real_array("vector", vector, error=DataError)
        p = self.bias_.shape[1]
        if v.ndim < 1 or v.shape[-1] != p or not np.all(np.isfinite(v)):
            raise DataError(
                f"vector must be finite with {p} channels in its last axis; got {describe(vector)}"
            )
        flat = v.reshape(-1, p)
        w = solve_triangular(self.chol_[c], flat.T, lower=True).T
        return w.reshape(v.shape)

    def _aligned(
        self, residual: np.ndarray, condition: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        r = real_array("residual", residual, error=DataError)
        if r.ndim != 3:
            raise DataError(f"residual must be (R, N, p); got {describe(residual)}")
        cell = self.cells(condition)
        if cell.shape[-1] != r.shape[1] or cell.ndim != 2 or cell.shape[0] not in (1, r.shape[0]):
            raise DataError(
                f"condition must be (R, N, c) or (1, N, c) for a residual of shape {r.shape}; "
                f"got {np.shape(condition)}"
            )
        return r, np.broadcast_to(cell, r.shape[:2])


def _cov(x: np.ndarray, floor: np.ndarray | None = None) -> np.ndarray:
    s = np.atleast_2d(x.T @ x / max(x.shape[0] - 1, 1))
    # a nearly constant channel in one cell (a noise-free one, a saturated one) gets a
    # floor from the pooled covariance so that the cell stays positive definite
    ref = s if floor is None else floor
    return s + 1e-9 * np.diag(np.maximum(np.diag(ref), 1e-300))
