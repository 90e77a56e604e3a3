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
input does not excite the system and raises :class:`~ssme_detect.core.errors.DataError`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.ident.alpha import AlphaModel, AlphaStructure

__all__ = [
    "STABILITY_CHOICES",
    "AlphaFit",
    "UnstableModelWarning",
    "fit_alpha",
    "identifiability_rank",
    "output_jacobian",
    "regression_widths",
    "spectral_radius",
]

RANK_RTOL = 1e-10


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
    spectral_radius
        :math:`\\rho(A)` of the fitted model (:func:`spectral_radius`).
    ridge
        The relative Tikhonov ridge of the fit: the one given, or the one that
        ``stability="constrain"`` chose.
    """

    model: AlphaModel
    rank: tuple[int, ...]
    n_regressors: tuple[int, ...]
    residual_std: np.ndarray
    n_samples_used: int
    condition: tuple[float, ...]
    spectral_radius: float = math.nan
    ridge: float = 0.0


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


@dataclass(frozen=True)
class _Regression:
    """One output's regression, factorised once: any ridge is then a cheap solve."""

    x: np.ndarray
    target: np.ndarray
    meaning: list[tuple[str, int, int]]
    norms: np.ndarray
    uu: np.ndarray
    s: np.ndarray
    vt: np.ndarray
    rank: int
    cond: float

    @classmethod
    def factorise(
        cls, x: np.ndarray, target: np.ndarray, meaning: list[tuple[str, int, int]]
    ) -> _Regression:
        norms = np.sqrt(np.sum(x * x, axis=0))
        norms[norms == 0.0] = 1.0
        uu, s, vt = np.linalg.svd(x / norms, full_matrices=False)
        rank = int(np.sum(s > RANK_RTOL * s[0])) if s[0] > 0 else 0
        cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
        return cls(x, target, meaning, norms, uu, s, vt, rank, cond)

    def solve(self, ridge: float) -> tuple[np.ndarray, float]:
        r"""Coefficients and RSS for Tikhonov ``ridge``: :math:`\lambda = \mathrm{ridge}\,s_1^2`,
        filter factors :math:`s_i/(s_i^2 + \lambda)` in place of :math:`1/s_i`."""
        s = self.s
        lam = ridge * s[0] ** 2
        coef = (self.vt.T @ ((self.uu.T @ self.target) * s / (s * s + lam))) / self.norms
        resid = self.target - self.x @ coef
        return coef, float(resid @ resid)


def _solve(
    x: np.ndarray, target: np.ndarray, ridge: float = 0.0
) -> tuple[np.ndarray, int, float, float]:
    r"""Least squares with column scaling and SVD: coefficients, rank, condition, RSS.

    With ``ridge`` > 0 the scaled problem is Tikhonov-regularised with
    :math:`\lambda = \mathrm{ridge}\cdot s_1^2` (relative to the largest singular value),
    i.e. the filter factors :math:`s_i/(s_i^2 + \lambda)` replace :math:`1/s_i`.
    """
    reg = _Regression.factorise(x, target, [])
    if reg.rank < x.shape[1]:
        return np.empty(0), reg.rank, reg.cond, math.nan
    coef, rss = reg.solve(ridge)
    return coef, reg.rank, reg.cond, rss


def regression_widths(structure: AlphaStructure) -> tuple[int, ...]:
    """Columns of each output's regression (module docstring) for ``structure``."""
    st = structure
    return tuple(
        int(st.h_mask[i].sum() + sum(min(mu_i, mj) for mj in st.indices)) + mu_i * st.m
        for i, mu_i in enumerate(st.indices)
    )


def spectral_radius(model: AlphaModel) -> float:
    r"""Spectral radius :math:`\rho(A) = \max_k |\lambda_k(A)|` of :math:`A = A_0 + KHC`.

    The model is asymptotically stable when :math:`\rho(A) < 1`; the state-space model of
    eqs. (9)-(10) runs :math:`A` free, so an unstable model's residual grows without bound.
    """
    return float(np.max(np.abs(np.linalg.eigvals(model.a)))) if model.n else 0.0


class UnstableModelWarning(UserWarning):
    """A fitted model whose spectral radius is 1 or more (:func:`fit_alpha`)."""


STABILITY_CHOICES = ("warn", "raise", "constrain", "ignore")
_MAX_CONSTRAIN_RIDGE = 1e3  # relative ridge at which A is within 1e-3 of the nilpotent A0


def fit_alpha(
    u: np.ndarray,
    y: np.ndarray,
    indices: Sequence[int],
    *,
    dt: float = 1.0,
    y0: np.ndarray | None = None,
    u0: np.ndarray | None = None,
    ridge: float = 0.0,
    stability: str = "warn",
    max_radius: float = 1.0,
) -> AlphaFit:
    r"""Identify :math:`H`, :math:`K` and :math:`B` of an alpha-canonical model.

    Each output's regression (module docstring) is solved separately by linear least
    squares on all samples :math:`n \ge \mu` of every record; then

    .. math:: K = L H^{-1} \quad (\text{triangular solve } K H = L).

    Least squares does not know that the plant is stable: on short, noisy or poorly excited
    records it can return a model whose state matrix :math:`A = A_0 + KHC` has a spectral
    radius :math:`\rho(A) \ge 1`, which the state-space model of eqs. (9)-(10) then runs
    into overflow. The fit therefore checks :math:`\rho(A)` against ``max_radius``
    (``stability``): ``"warn"`` issues an :class:`UnstableModelWarning` naming it,
    ``"raise"`` raises :class:`~ssme_detect.core.errors.DataError`, ``"constrain"`` raises
    the Tikhonov ridge to the smallest value (bisection in :math:`\log` ridge, to 1 %) for
    which :math:`\rho(A) < ` ``max_radius``: as the ridge grows the coefficients shrink to
    zero and :math:`A \to A_0`, which is nilpotent (:math:`\rho = 0`), so a stable model
    always exists. ``"ignore"`` skips the check.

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
    ridge
        Relative Tikhonov ridge (:func:`_solve`); 0 is plain least squares.
    stability
        ``"warn"`` (default), ``"raise"``, ``"constrain"`` or ``"ignore"`` (above).
    max_radius
        The largest spectral radius accepted, in (0, 1]; below 1 asks for a margin.

    Returns
    -------
    AlphaFit
        With ``spectral_radius`` and the ``ridge`` actually used.

    Raises
    ------
    DataError
        NaN or inf, mismatched or wrong shapes, fewer rows than regressors
        (:math:`R(N - \mu) \le` the largest regression's column count), rank-deficient
        regressors (the input does not excite the system), or an unstable model with
        ``stability="raise"``.
    ConfigError
        Bad indices (e.g. a zero), ``len(indices)`` different from ``p``, a negative ridge,
        an unknown ``stability`` or ``max_radius`` outside (0, 1].
    """
    if stability not in STABILITY_CHOICES:
        raise ConfigError(
            f"stability must be one of {', '.join(STABILITY_CHOICES)}; got {describe(stability)}"
        )
    if (
        isinstance(ridge, bool)
        or not isinstance(ridge, (int, float))
        or not (0.0 <= ridge < math.inf)
    ):
        raise ConfigError(f"ridge must be a finite number >= 0; got {describe(ridge)}")
    if (
        isinstance(max_radius, bool)
        or not isinstance(max_radius, (int, float))
        or not (0.0 < max_radius <= 1.0)
    ):
        raise ConfigError(f"max_radius must be a number in (0, 1]; got {describe(max_radius)}")
    du, dy, y0a, u0a = _prepare(u, y, y0, u0)
    st = _structure(indices, du.shape[2])
    if st.p != dy.shape[2]:
        raise ConfigError(
            f"indices must have one entry per output: y has {dy.shape[2]} outputs; got "
            f"{len(st.indices)} indices {st.indices}"
        )
    n_rec, n_samples = du.shape[:2]
    rows = n_rec * (n_samples - st.mu)
    widths = regression_widths(st)
    if rows <= max(widths):
        need = st.mu + max(widths) // n_rec + 1
        raise DataError(
            f"u and y have {n_samples} samples per record ({n_rec} record(s)); indices "
            f"{st.indices} need at least {need} (mu = {st.mu} start-up samples, then more "
            f"rows than the {max(widths)} regressors of the largest output regression)"
        )
    regs = []
    for i in range(st.p):
        target, x, meaning = _regressors(st, i, du, dy)
        reg = _Regression.factorise(x, target, meaning)
        if reg.rank < x.shape[1]:
            raise DataError(
                f"u: the regressors of output {i} are rank-deficient (rank {reg.rank} of "
                f"{x.shape[1]}): the input does not excite the system enough for indices "
                f"{st.indices}; use a richer input (PRBS, multisine) or smaller indices"
            )
        regs.append(reg)

    def assemble(lam: float) -> tuple[AlphaModel, list[float]]:
        h = np.eye(st.p)
        l_mat = np.zeros((st.n, st.p))
        b = np.zeros((st.n, st.m))
        rss = []
        for i, reg in enumerate(regs):
            coef, r = reg.solve(lam)
            rss.append(r)
            for c, (kind, r_, col) in zip(coef, reg.meaning, strict=True):
                if kind == "h":
                    h[i, col] = -c
                elif kind == "l":
                    l_mat[r_, col] = c
                else:
                    b[r_, col] = c
        k = scipy.linalg.solve_triangular(h.T, l_mat.T, lower=False, unit_diagonal=True).T
        scale = max(1.0, float(np.max(np.abs(k))))
        if np.any(np.abs(k[~st.k_mask]) > 1e-12 * scale):  # pragma: no cover - algebraic identity
            raise RuntimeError("K = L H^-1 broke the zero pattern of eq. (3); this is a bug")
        k[~st.k_mask] = 0.0
        return AlphaModel(st, k, h, b, dt=dt, y0=y0a, u0=u0a), rss

    used = float(ridge)
    model, rss = assemble(used)
    radius = spectral_radius(model)
    if radius >= max_radius and stability != "ignore":
        what = (
            f"the fitted model is unstable for indices {st.indices}: spectral radius "
            f"{radius:.4g} of A = A0 + KHC (at most {max_radius:g} accepted), so its "
            "free-running prediction (StateSpaceModel) grows without bound"
        )
        if stability == "raise":
            raise DataError(
                f"u, y: {what}; use stability='constrain', more data or smaller indices"
            )
        if stability == "warn":
            warnings.warn(
                f"{what}; fit_alpha(..., stability='constrain') finds the smallest ridge that "
                "makes it stable",
                UnstableModelWarning,
                stacklevel=2,
            )
        else:
            used, model, rss, radius = _constrain(assemble, used, max_radius)
    stds = [math.sqrt(r / (rows - w)) for r, w in zip(rss, widths, strict=True)]
    return AlphaFit(
        model=model,
        rank=tuple(reg.rank for reg in regs),
        n_regressors=widths,
        residual_std=np.array(stds),
        n_samples_used=rows,
        condition=tuple(reg.cond for reg in regs),
        spectral_radius=radius,
        ridge=used,
    )


def _constrain(
    assemble: Callable[[float], tuple[AlphaModel, list[float]]], ridge: float, max_radius: float
) -> tuple[float, AlphaModel, list[float], float]:
    """The smallest ridge above ``ridge`` (to 1 % in log) whose model has rho < max_radius."""
    lo = max(ridge, 1e-12)
    hi = lo
    while True:
        hi *= 10.0
        model, rss = assemble(hi)
        radius = spectral_radius(model)
        if radius < max_radius:
            break
        if hi > _MAX_CONSTRAIN_RIDGE:  # pragma: no cover - A -> A0 (nilpotent) as ridge grows
            raise DataError(
                f"u, y: no ridge up to {_MAX_CONSTRAIN_RIDGE:g} makes the model stable "
                f"(spectral radius {radius:.4g}); use smaller indices"
            )
        lo = hi
    best = (hi, model, rss, radius)
    while hi / lo > 1.01:
        mid = math.sqrt(lo * hi)
        model, rss = assemble(mid)
        radius = spectral_radius(model)
        if radius < max_radius:
            hi, best = mid, (mid, model, rss, radius)
        else:
            lo = mid
    return best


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


def __getattr__(name: str) -> object:
    # select_indices and IndexSelection lived here until 0.3 (now ssme_detect.ident.selection)
    if name in ("select_indices", "IndexSelection"):
        from ssme_detect.ident import selection

        return getattr(selection, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
