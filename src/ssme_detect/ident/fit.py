r"""Least-squares identification of alpha-canonical models from input-output data.

Eliminating the states of eqs. (1)-(3) along the chain of output :math:`i` gives, for
:math:`n \ge \mu` (:math:`l` counted from 1 here, as in the theory page),

.. math::

    y_i(n) + \sum_{j<i,\ \mu_j>\mu_i} H_{ij}\, y_j(n)
    = \sum_{k=1}^{\mu_i} \Big[ L_{(i,\mu_i-k+1)}\, y(n-k) + B_{(i,\mu_i-k+1)}\, u(n-k) \Big],

with :math:`L = KH` and the entries :math:`L_{(i,l),j}`, :math:`l > \mu_j`, left out (they
are zero). Each output is one linear regression; :math:`K = L H^{-1}` follows by a
triangular solve. The regressors are column-scaled and solved by SVD; a numerical rank below
the number of regressors (singular values under :math:`10^{-10}` of the largest) means the
input does not excite the system and raises :class:`~ssme_detect.errors.DataError`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import scipy.linalg

from ..errors import ConfigError, DataError, describe
from .alpha import AlphaModel, AlphaStructure

__all__ = [
    "AlphaFit",
    "IndexSelection",
    "fit_alpha",
    "identifiability_rank",
    "output_jacobian",
    "select_indices",
]

RANK_RTOL = 1e-10
HOLDOUT_FRACTION = 0.7
_VAR_FLOOR = 1e-24  # relative floor on residual variances (noise-free data)


@dataclass(frozen=True, eq=False)
class AlphaFit:
    """Result of :func:`fit_alpha`.

    Attributes
    ----------
    model
        The identified :class:`~ssme_detect.ident.alpha.AlphaModel`.
    rank, n_regressors
        Per output: numerical rank of the scaled regressor matrix and its number of columns
        (equal after a successful fit).
    residual_std
        ``(p,)`` standard deviation of each output's regression residual (the equation
        error :math:`(H\\,e)_i` of the one-step prediction error :math:`e`), with
        ``n_samples_used - n_regressors[i]`` degrees of freedom.
    n_samples_used
        Rows of every regression: samples from :math:`n = \\mu` on, summed over records.
    condition
        Per output: 2-norm condition number of the column-scaled regressor matrix.
    """

    model: AlphaModel
    rank: tuple[int, ...]
    n_regressors: tuple[int, ...]
    residual_std: np.ndarray
    n_samples_used: int
    condition: tuple[float, ...]


@dataclass(frozen=True, eq=False)
class IndexSelection:
    """Result of :func:`select_indices`.

    Attributes
    ----------
    best
        The index tuple with the lowest score (ties go to fewer parameters).
    scores
        Index tuple -> score (lower is better; ``inf`` where the fit failed).
    criterion
        ``"bic"`` or ``"holdout"``.
    rejected
        Index tuple -> why its fit failed (rank deficiency, too few samples).
    fit
        :func:`fit_alpha` of ``best`` on all the data.
    """

    best: tuple[int, ...]
    scores: Mapping[tuple[int, ...], float]
    criterion: str
    rejected: Mapping[tuple[int, ...], str]
    fit: AlphaFit


# -- data checks -------------------------------------------------------------------------
def _records(name: str, a: Any) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be a real array; got {describe(a)}") from None
    if arr.ndim not in (2, 3):
        raise DataError(
            f"{name} must have shape (n_samples, n_channels) or (n_records, n_samples, "
            f"n_channels); got {describe(arr)}"
        )
    if not np.all(np.isfinite(arr)):
        bad = int(np.sum(~np.isfinite(arr)))
        raise DataError(f"{name} must be finite; got NaN or inf in {bad} entries")
    return arr if arr.ndim == 3 else arr[None]


def _operating_point(name: str, value: Any, size: int) -> np.ndarray:
    if value is None:
        return np.zeros(size)
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise DataError(f"{name} must be a finite array of shape ({size},); got {describe(arr)}")
    return arr


def _prepare(
    u: Any, y: Any, y0: Any, u0: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    u3, y3 = _records("u", u), _records("y", y)
    if np.ndim(u) != np.ndim(y) or u3.shape[:2] != y3.shape[:2]:
        raise DataError(
            f"u and y must have the same records and samples (leading axes); got u "
            f"{np.shape(u)} and y {np.shape(y)}"
        )
    y0a = _operating_point("y0", y0, y3.shape[2])
    u0a = _operating_point("u0", u0, u3.shape[2])
    return u3 - u0a, y3 - y0a, y0a, u0a


def _structure(indices: Any, m: int) -> AlphaStructure:
    if isinstance(indices, int | np.integer):
        indices = (indices,)
    return AlphaStructure(tuple(indices) if isinstance(indices, Iterable) else indices, m)


# -- the regression ------------------------------------------------------------------------
def _regressors(
    st: AlphaStructure, i: int, du: np.ndarray, dy: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int, int]]]:
    """Target, regressor matrix and the meaning of each column for output ``i``."""
    mu, mu_i = st.mu, st.indices[i]
    n_samples = du.shape[1]
    cols: list[np.ndarray] = []
    meaning: list[tuple[str, int, int]] = []
    for j in range(i):
        if st.h_mask[i, j]:
            cols.append(dy[:, mu:, j])
            meaning.append(("h", i, j))
    for k in range(1, mu_i + 1):
        pos = mu_i - k  # 0-based chain position feeding y_i(n) through y(n - k)
        state = st.chain_index(i, pos)
        for j, mu_j in enumerate(st.indices):
            if pos < mu_j:
                cols.append(dy[:, mu - k : n_samples - k, j])
                meaning.append(("l", state, j))
        for q in range(st.m):
            cols.append(du[:, mu - k : n_samples - k, q])
            meaning.append(("b", state, q))
    x = np.stack([c.ravel() for c in cols], axis=1)
    return dy[:, mu:, i].ravel(), x, meaning


def _solve(
    x: np.ndarray, target: np.ndarray, ridge: float = 0.0
) -> tuple[np.ndarray, int, float, float]:
    r"""Least squares with column scaling and SVD: coefficients, rank, condition, RSS.

    With ``ridge`` > 0 the scaled problem is Tikhonov-regularised with
    :math:`\lambda = \mathrm{ridge}\cdot s_1^2` (relative to the largest singular value),
    i.e. the filter factors :math:`s_i/(s_i^2 + \lambda)` replace :math:`1/s_i`.
    """
    norms = np.sqrt(np.sum(x * x, axis=0))
    norms[norms == 0.0] = 1.0
    xs = x / norms
    uu, s, vt = np.linalg.svd(xs, full_matrices=False)
    rank = int(np.sum(s > RANK_RTOL * s[0])) if s[0] > 0 else 0
    cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    if rank < x.shape[1]:
        return np.empty(0), rank, cond, math.nan
    lam = ridge * s[0] ** 2
    coef = (vt.T @ ((uu.T @ target) * s / (s * s + lam))) / norms
    resid = target - x @ coef
    return coef, rank, cond, float(resid @ resid)


def fit_alpha(
    u: np.ndarray,
    y: np.ndarray,
    indices: Sequence[int],
    *,
    dt: float = 1.0,
    y0: np.ndarray | None = None,
    u0: np.ndarray | None = None,
    ridge: float = 0.0,
) -> AlphaFit:
    r"""Identify :math:`H`, :math:`K` and :math:`B` of an alpha-canonical model.

    Each output's regression (module docstring) is solved separately by linear least
    squares on all samples :math:`n \ge \mu` of every record; then

    .. math:: K = L H^{-1} \quad (\text{triangular solve } K H = L).

    Parameters
    ----------
    u, y
        Inputs ``(N, m)`` and outputs ``(N, p)``, or several records ``(R, N, m)`` and
        ``(R, N, p)`` whose regressions are stacked (each from its own :math:`n = \mu`).
    indices
        Observability indices :math:`(\mu_1, \dots, \mu_p)`.
    dt
        Sample interval [s] stored in the model.
    y0, u0
        Operating point, subtracted before the regression and stored in the model.

    Returns
    -------
    AlphaFit

    Raises
    ------
    DataError
        NaN or inf, mismatched or wrong shapes, fewer rows than regressors
        (:math:`R(N - \mu) \le` the largest regression's column count), or rank-deficient
        regressors (the input does not excite the system).
    ConfigError
        Bad indices (e.g. a zero), or ``len(indices)`` different from ``p``.
    """
    du, dy, y0a, u0a = _prepare(u, y, y0, u0)
    st = _structure(indices, du.shape[2])
    if st.p != dy.shape[2]:
        raise ConfigError(
            f"indices must have one entry per output: y has {dy.shape[2]} outputs; got "
            f"{len(st.indices)} indices {st.indices}"
        )
    n_rec, n_samples = du.shape[:2]
    rows = n_rec * (n_samples - st.mu)
    widths = [
        int(st.h_mask[i].sum() + sum(min(mu_i, mj) for mj in st.indices)) + mu_i * st.m
        for i, mu_i in enumerate(st.indices)
    ]
    if rows <= max(widths):
        need = st.mu + max(widths) // n_rec + 1
        raise DataError(
            f"u and y have {n_samples} samples per record ({n_rec} record(s)); indices "
            f"{st.indices} need at least {need} (mu = {st.mu} start-up samples, then more "
            f"rows than the {max(widths)} regressors of the largest output regression)"
        )
    h = np.eye(st.p)
    l_mat = np.zeros((st.n, st.p))
    b = np.zeros((st.n, st.m))
    ranks, conds, stds = [], [], []
    for i in range(st.p):
        target, x, meaning = _regressors(st, i, du, dy)
        coef, rank, cond, rss = _solve(x, target, ridge)
        ranks.append(rank)
        conds.append(cond)
        if rank < x.shape[1]:
            raise DataError(
                f"u: the regressors of output {i} are rank-deficient (rank {rank} of "
                f"{x.shape[1]}): the input does not excite the system enough for indices "
                f"{st.indices}; use a richer input (PRBS, multisine) or smaller indices"
            )
        stds.append(math.sqrt(rss / (rows - x.shape[1])))
        for c, (kind, r, col) in zip(coef, meaning, strict=True):
            if kind == "h":
                h[i, col] = -c
            elif kind == "l":
                l_mat[r, col] = c
            else:
                b[r, col] = c
    k = scipy.linalg.solve_triangular(h.T, l_mat.T, lower=False, unit_diagonal=True).T
    scale = max(1.0, float(np.max(np.abs(k))))
    if np.any(np.abs(k[~st.k_mask]) > 1e-12 * scale):  # pragma: no cover - algebraic identity
        raise RuntimeError("K = L H^-1 broke the zero pattern of eq. (3); this is a bug")
    k[~st.k_mask] = 0.0
    model = AlphaModel(st, k, h, b, dt=dt, y0=y0a, u0=u0a)
    return AlphaFit(
        model=model,
        rank=tuple(ranks),
        n_regressors=tuple(widths),
        residual_std=np.array(stds),
        n_samples_used=rows,
        condition=tuple(conds),
    )


# -- order selection -----------------------------------------------------------------------
def _prediction_error(model: AlphaModel, du: np.ndarray, dy: np.ndarray, start: int) -> np.ndarray:
    """One-step prediction errors :math:`y - C x_f` from ``start`` on, rows stacked."""
    xf = model.deadbeat_states(du, dy)
    e = dy - xf @ model.c.T
    return e[:, start:].reshape(-1, model.p)


def _candidates(p: int, max_index: int, n_total: int, m: int) -> list[tuple[int, ...]]:
    out = []
    for tup in itertools.product(range(1, max_index + 1), repeat=p):
        if AlphaStructure(tup, m).n_params < n_total / 10:
            out.append(tup)
    return out


def select_indices(
    u: np.ndarray,
    y: np.ndarray,
    *,
    max_index: int = 3,
    criterion: str = "bic",
    dt: float = 1.0,
    y0: np.ndarray | None = None,
    u0: np.ndarray | None = None,
    candidates: Iterable[Sequence[int]] | None = None,
) -> IndexSelection:
    r"""Choose observability indices by an information criterion or a hold-out test.

    ``"bic"``: fit every candidate on all the data and take its one-step prediction errors
    :math:`e(n) = y(n) - C x_f(n)` (eqs. 7-8) on the samples common to all candidates
    (:math:`n \ge` the largest :math:`\mu`, :math:`N_c` rows in all). Their images
    :math:`r = H e` are the residuals of the per-output regressions, and the score is the
    Gaussian BIC of these equation errors taken as independent,

    .. math::

        \mathrm{BIC} = N_c \sum_{i=1}^p \log \hat\sigma_i^2 + k \log N_c,
        \qquad \hat\sigma_i^2 = \frac{1}{N_c} \sum_n r_i(n)^2,

    with :math:`k` = ``n_params``. (By Hadamard's inequality the sum is
    :math:`\ge \log\det\hat\Sigma_e`, with equality when the :math:`r_i` are
    uncorrelated; the log-determinant itself is avoided because an under-fitted structure
    can leave exactly collinear errors and :math:`\log\det = -\infty`.) Each
    :math:`\hat\sigma_i^2` is floored at :math:`10^{-24}` times the variance of
    :math:`y_i`, so that noise-free data give finite scores.

    ``"holdout"``: fit on the first 70 % of every record and score the mean over outputs of
    the one-step NRMSE (RMS error over the standard deviation of the output) on the rest.

    Parameters
    ----------
    u, y
        As :func:`fit_alpha`.
    max_index
        Largest index of the default candidates: every tuple with entries
        ``1..max_index`` with ``n_params`` under a tenth of the number of samples.
    criterion
        ``"bic"`` or ``"holdout"``.
    dt, y0, u0
        As :func:`fit_alpha`.
    candidates
        Index tuples to compare instead of the default set.

    Returns
    -------
    IndexSelection
    """
    if criterion not in ("bic", "holdout"):
        raise ConfigError(f"criterion must be 'bic' or 'holdout'; got {describe(criterion)}")
    du, dy, _, _ = _prepare(u, y, y0, u0)
    n_rec, n_samples, p = dy.shape
    m = du.shape[2]
    if isinstance(max_index, bool) or not isinstance(max_index, int) or max_index < 1:
        raise ConfigError(f"max_index must be an integer >= 1; got {describe(max_index)}")
    if candidates is None:
        cands = _candidates(p, max_index, n_rec * n_samples, m)
    else:
        cands = [_structure(c, m).indices for c in candidates]
        bad = [c for c in cands if len(c) != p]
        if bad:
            raise ConfigError(f"candidates must have {p} indices each (one per output); got {bad}")
    if not cands:
        raise ConfigError(
            "candidates is empty: no index tuple has n_params under a tenth of the "
            f"{n_rec * n_samples} samples; give candidates or more data"
        )
    cands = sorted(set(cands), key=lambda c: (AlphaStructure(c, m).n_params, c))
    start = max(max(c) for c in cands)
    n_fit = int(HOLDOUT_FRACTION * n_samples)
    scores: dict[tuple[int, ...], float] = {}
    rejected: dict[tuple[int, ...], str] = {}
    for cand in cands:
        try:
            if criterion == "bic":
                model = fit_alpha(du, dy, cand, dt=dt).model
                e = _prediction_error(model, du, dy, start)
                r = e @ model.h.T
                var_y = np.var(dy[:, start:].reshape(-1, p), axis=0)
                sig2 = np.maximum(np.mean(r * r, axis=0), _VAR_FLOOR * var_y)
                log_var = float(np.sum(np.log(np.maximum(sig2, np.finfo(float).tiny))))
                k = AlphaStructure(cand, m).n_params
                scores[cand] = float(e.shape[0] * log_var + k * math.log(e.shape[0]))
            else:
                model = fit_alpha(du[:, :n_fit], dy[:, :n_fit], cand, dt=dt).model
                e = _prediction_error(model, du, dy, max(n_fit, start))
                ref = dy[:, max(n_fit, start) :].reshape(-1, p)
                rms = np.sqrt(np.mean(e * e, axis=0))
                scores[cand] = float(np.mean(rms / np.maximum(np.std(ref, axis=0), 1e-300)))
        except DataError as exc:
            scores[cand] = math.inf
            rejected[cand] = str(exc)
    best = min(cands, key=lambda c: scores[c])
    if math.isinf(scores[best]):
        raise DataError(
            f"no candidate index tuple could be fitted to u and y; first failure: "
            f"{next(iter(rejected.values()))}"
        )
    return IndexSelection(
        best=best,
        scores=MappingProxyType(scores),
        criterion=criterion,
        rejected=MappingProxyType(rejected),
        fit=fit_alpha(u, y, best, dt=dt, y0=y0, u0=u0),
    )


# -- identifiability ---------------------------------------------------------------------
def _derivative_matrices(model: AlphaModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``dA``, ``dB``, ``dC`` for each free parameter, in :meth:`AlphaModel.params` order."""
    st = model.structure
    n, p, m = st.n, st.p, st.m
    n_h, n_k = int(st.h_mask.sum()), int(st.k_mask.sum())
    n_par = st.n_params
    d_h = np.zeros((n_par, p, p))
    d_k = np.zeros((n_par, n, p))
    d_b = np.zeros((n_par, n, m))
    for idx, (r, c) in enumerate(np.argwhere(st.h_mask)):
        d_h[idx, r, c] = 1.0
    for idx, (r, c) in enumerate(np.argwhere(st.k_mask)):
        d_k[n_h + idx, r, c] = 1.0
    d_b.reshape(n_par, -1)[n_h + n_k :, :] = np.eye(n * m)
    h_inv = model.c[:, n - p :]
    d_c = np.zeros((n_par, p, n))
    d_c[:, :, n - p :] = -h_inv @ d_h @ h_inv
    d_l = d_k @ model.h + model.k @ d_h
    d_a = d_l @ model.c + model.l @ d_c
    return d_a, d_b, d_c


def output_jacobian(model: AlphaModel, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    r"""Exact Jacobian of the simulated outputs with respect to :meth:`AlphaModel.params`.

    Forward-mode sensitivities of eqs. (1)-(2) with :math:`x_0` held fixed:

    .. math::

        \partial x(n+1) = A\,\partial x(n) + \partial A\, x(n) + \partial B\, u(n), \qquad
        \partial y(n) = \partial C\, x(n) + C\,\partial x(n),

    with :math:`\partial A = \partial L\, C + L\, \partial C`,
    :math:`\partial L = \partial K\, H + K\, \partial H` and
    :math:`\partial C = [0 : -H^{-1}\, \partial H\, H^{-1}]`.

    Returns
    -------
    numpy.ndarray
        ``(n_samples * p, n_params)`` for ``u`` ``(n_samples, m)``: rows are
        ``y(0), y(1), ...`` stacked time-major (records stacked too for ``(R, N, m)``).
    """
    x_traj = _state_trajectory(model, u, x0)
    uu = np.asarray(u, dtype=np.float64)
    uu = uu[None] if uu.ndim == 2 else uu
    d_a, d_b, d_c = _derivative_matrices(model)
    n_par = d_a.shape[0]
    blocks = []
    for rec in range(uu.shape[0]):
        xs, us = x_traj[rec], uu[rec]
        dx = np.zeros((n_par, model.n))
        jac = np.empty((xs.shape[0], model.p, n_par))
        for t in range(xs.shape[0]):
            jac[t] = (d_c @ xs[t] + dx @ model.c.T).T
            dx = dx @ model.a.T + d_a @ xs[t] + d_b @ us[t]
        blocks.append(jac.reshape(-1, n_par))
    return np.concatenate(blocks, axis=0)


def _state_trajectory(model: AlphaModel, u: np.ndarray, x0: np.ndarray | None) -> np.ndarray:
    """States ``(R, N, n)`` of the recursion, validated like :meth:`AlphaModel.simulate`."""
    uu = model._check_u(u)
    uu = uu[None] if uu.ndim == 2 else uu
    x = np.zeros((uu.shape[0], model.n)) if x0 is None else np.asarray(x0, dtype=np.float64)
    if x.shape not in ((model.n,), (uu.shape[0], model.n)) or not np.all(np.isfinite(x)):
        raise DataError(
            f"x0 must be a finite array of shape ({model.n},); got {describe(np.asarray(x0))}"
        )
    x = np.broadcast_to(x, (uu.shape[0], model.n)).copy()
    out = np.empty((*uu.shape[:2], model.n))
    for t in range(uu.shape[1]):
        out[:, t] = x
        x = x @ model.a.T + uu[:, t] @ model.b.T
    return out


def identifiability_rank(
    model: AlphaModel, u: np.ndarray, x0: np.ndarray | None = None, *, rtol: float = 1e-8
) -> int:
    r"""Numerical rank of :math:`\partial\,[y(0), \dots, y(N-1)] / \partial\theta`.

    The Jacobian (:func:`output_jacobian`, exact forward-mode derivatives) is column-scaled
    and its singular values above ``rtol`` times the largest are counted. The structure is
    locally identifiable from this input when the rank equals ``n_params``.
    """
    jac = output_jacobian(model, u, x0)
    norms = np.sqrt(np.sum(jac * jac, axis=0))
    if not np.any(norms > 0):
        return 0
    norms[norms == 0.0] = 1.0
    s = np.linalg.svd(jac / norms, compute_uv=False)
    return int(np.sum(s > rtol * s[0]))
