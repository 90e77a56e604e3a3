r"""Residuals without a model: principal component analysis of normal data (process monitoring).

Where no input-output model exists, the standard monitor of a process with many correlated
measurements projects each sample onto the principal directions of normal operation
(MacGregor & Kourti 1995; Qin 2003, *J. Chemometrics* 17, 480-502). With the sample
:math:`x` standardised, :math:`z = (x - \bar x) / s`, and the eigen-decomposition of the
correlation matrix of normal data, :math:`R = P \Lambda P^\top`, split into the first
:math:`k` components :math:`P_k` and the rest :math:`\tilde P`:

.. math::

    t = \Lambda_k^{-1/2} P_k^\top z \quad(\text{scores}), \qquad
    \tilde t = \tilde\Lambda^{-1/2} \tilde P^\top z \quad(\text{residual subspace}),

both white with unit covariance under normal operation. Hotelling's
:math:`T^2 = \lVert t \rVert^2` watches the scores and the squared prediction error
:math:`Q = \lVert \tilde P^\top z \rVert^2` the residual subspace. :class:`PCAResidual`
hands these coordinates to the library's detectors, so that a chi-square test on ``t`` is
Hotelling's :math:`T^2` test, a CUSUM, MEWMA or GLR on :math:`\tilde t` watches the residual
subspace with memory, and :func:`~ssme_detect.detect.calibrate.calibrate_rate` sets their
thresholds on normal records as for model residuals. :math:`k` is the smallest number of
components that explain ``explained_variance`` of the total, unless ``n_components`` is given.
Components whose variance is below :math:`10^{-12}` of the largest carry no noise to whiten
and are left out of :math:`\tilde t` (their count is ``n_degenerate_``).
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from ssme_detect.core.errors import ConfigError, describe

__all__ = ["PCAResidual"]

OUTPUTS = ("residual", "scores", "both")
_DEGENERATE_RTOL = 1e-12


class PCAResidual(TransformerMixin, BaseEstimator):
    """Whitened PCA scores and residual-subspace coordinates of normal data (module notes).

    Parameters
    ----------
    n_components
        :math:`k`; ``None`` chooses it by ``explained_variance``.
    explained_variance
        Share of the total variance the first :math:`k` components must explain, in (0, 1).
    output
        What :meth:`transform` returns: ``"residual"`` (:math:`\\tilde t`), ``"scores"``
        (:math:`t`) or ``"both"`` (``[t, \\tilde t]``).

    Attributes
    ----------
    mean_, scale_ : ndarray (n_features,)
        Standardisation of the normal data (a constant channel keeps scale 1).
    components_ : ndarray (n_features, n_features)
        Eigenvectors of the correlation matrix, by decreasing variance.
    explained_variance_ : ndarray (n_features,)
        Their variances.
    n_components_ : int
        :math:`k`.
    n_degenerate_ : int
        Residual directions without variance, left out of :math:`\\tilde t`.
    """

    def __init__(
        self,
        *,
        n_components: int | None = None,
        explained_variance: float = 0.9,
        output: str = "residual",
    ) -> None:
        self.n_components = n_components
        self.explained_variance = explained_variance
        self.output = output

    def fit(self, X: Any, y: Any = None) -> Self:
        """Learn the standardisation and the principal directions from normal samples."""
        if self.output not in OUTPUTS:
            raise ConfigError(
                f"output must be one of {', '.join(OUTPUTS)}; got {describe(self.output)}"
            )
        ev = self.explained_variance
        if isinstance(ev, bool) or not isinstance(ev, int | float) or not 0.0 < ev < 1.0:
            raise ConfigError(f"explained_variance must be a number in (0, 1); got {describe(ev)}")
        x = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        p = x.shape[1]
        k = self.n_components
        if k is not None and (
            isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k <= p
        ):
            raise ConfigError(f"n_components must be an integer in [0, {p}]; got {describe(k)}")
        self.mean_ = x.mean(axis=0)
        sd = x.std(axis=0, ddof=1)
        self.scale_ = np.where(sd > 0, sd, 1.0)
        z = (x - self.mean_) / self.scale_
        # the full V (p x p) is needed; the full U (n x n, 3.2 GB at n = 20,000) only when n < p
        _, s, vt = np.linalg.svd(z, full_matrices=x.shape[0] < p)
        var = np.zeros(p)
        var[: s.size] = s**2 / (x.shape[0] - 1)
        self.components_ = vt.T
        self.explained_variance_ = var
        if k is None:
            share = np.cumsum(var) / max(float(var.sum()), 1e-300)
            k = int(np.searchsorted(share, ev - 1e-12) + 1) if var.sum() > 0 else 0
            k = min(k, p)
        self.n_components_ = int(k)
        floor = _DEGENERATE_RTOL * max(float(var[0]) if p else 0.0, 1e-300)
        self._keep = np.flatnonzero(var > floor)
        self.n_degenerate_ = int(p - np.sum(var > floor))
        return self

    def _parts(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        check_is_fitted(self)
        x = validate_data(self, X, dtype=np.float64, reset=False)
        z = (x - self.mean_) / self.scale_
        proj = z @ self.components_
        k = self.n_components_
        keep_s = self._keep[self._keep < k]
        keep_r = self._keep[self._keep >= k]
        scores = proj[:, keep_s] / np.sqrt(self.explained_variance_[keep_s])
        resid = proj[:, keep_r] / np.sqrt(self.explained_variance_[keep_r])
        return scores, resid

    def transform(self, X: Any) -> np.ndarray:
        """The whitened coordinates chosen by ``output``, ``(n_samples, ...)``."""
        scores, resid = self._parts(X)
        if self.output == "scores":
            return scores
        if self.output == "residual":
            return resid
        return np.concatenate([scores, resid], axis=1)

    def t2(self, X: Any) -> np.ndarray:
        """Hotelling's :math:`T^2 = \\lVert t \\rVert^2` of each sample."""
        scores, _ = self._parts(X)
        return np.sum(scores * scores, axis=1)

    def spe(self, X: Any) -> np.ndarray:
        """The squared prediction error :math:`Q = \\lVert \\tilde P^\\top z \\rVert^2`."""
        check_is_fitted(self)
        x = validate_data(self, X, dtype=np.float64, reset=False)
        z = (x - self.mean_) / self.scale_
        proj = z @ self.components_[:, self.n_components_ :]
        return np.sum(proj * proj, axis=1)
