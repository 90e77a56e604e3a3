r"""Residuals of a static input-output regression: partial least squares (process monitoring).

Where the outputs of a plant follow its inputs but no dynamic model is wanted, the standard
monitor regresses the outputs on the inputs by partial least squares (Wold; MacGregor &
Kourti 1995) and watches the prediction error. With the inputs standardised, ``lags``
past samples of every input appended (a finite-impulse-response regression when
``lags > 0``), and :math:`\hat y = \mathrm{PLS}_k(u)` on :math:`k` latent components
(:class:`sklearn.cross_decomposition.PLSRegression`), :class:`PLSResidual` gives

.. math:: r = S^{-1/2} (y - \hat y),

:math:`S` the covariance of the training prediction errors, so that :math:`r` has unit
covariance under normal operation and any detector of :mod:`ssme_detect.detect` runs on it
(a chi-square test on :math:`r` is the squared prediction error test, whitened).
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = ["PLSResidual"]


def _lagged(u: np.ndarray, lags: int) -> np.ndarray:
    """``[u(n), u(n-1), ..., u(n-lags)]`` per row; the first rows repeat the first sample."""
    if lags == 0:
        return u
    pad = np.concatenate([np.repeat(u[:1], lags, axis=0), u])
    return np.concatenate([pad[lags - k : pad.shape[0] - k] for k in range(lags + 1)], axis=1)


class PLSResidual(RegressorMixin, BaseEstimator):
    """Whitened prediction errors of a partial-least-squares regression of outputs on inputs.

    Parameters
    ----------
    n_components
        Latent components :math:`k` (at most the number of regressors).
    lags
        Past input samples appended to each row (0: a static regression).

    Attributes
    ----------
    pls_ : sklearn.cross_decomposition.PLSRegression
        The fitted regression.
    whitening_ : ndarray (n_outputs, n_outputs)
        :math:`S^{-1/2}` of the training prediction errors.
    n_outputs_ : int
        Outputs (1 for a one-dimensional ``y``).
    """

    def __init__(self, *, n_components: int = 2, lags: int = 0) -> None:
        self.n_components = n_components
        self.lags = lags

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True  # one regression for every output
        return tags

    def _check_lags(self) -> int:
        lags = self.lags
        if isinstance(lags, bool) or not isinstance(lags, int | np.integer) or lags < 0:
            raise ConfigError(f"lags must be an integer >= 0; got {describe(lags)}")
        return int(lags)

    def _check_params(self, n_regressors: int) -> int:
        k = self.n_components
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ConfigError(f"n_components must be an integer >= 1; got {describe(k)}")
        return min(int(k), n_regressors)

    def fit(self, X: Any, y: Any) -> Self:
        """Fit on normal records: inputs ``X`` ``(n, m)``, outputs ``y`` ``(n, p)`` or ``(n,)``."""
        from sklearn.cross_decomposition import PLSRegression

        x, yy = validate_data(
            self, X, y, dtype=np.float64, multi_output=True, y_numeric=True, ensure_min_samples=3
        )
        y2 = yy.reshape(yy.shape[0], -1)
        xl = _lagged(x, self._check_lags())
        k = self._check_params(xl.shape[1])
        self.pls_ = PLSRegression(n_components=k, scale=True).fit(xl, y2)
        err = y2 - self.pls_.predict(xl).reshape(y2.shape)
        cov = np.atleast_2d(np.cov(err.T))
        vals, vecs = np.linalg.eigh(cov)
        floor = max(float(vals.max()), 1e-300) * 1e-12
        self.whitening_ = (vecs / np.sqrt(np.maximum(vals, floor))) @ vecs.T
        self.n_outputs_ = y2.shape[1]
        self._y_1d = yy.ndim == 1
        return self

    def predict(self, X: Any) -> np.ndarray:
        """The regression's outputs :math:`\\hat y` for inputs ``X``."""
        check_is_fitted(self)
        x = validate_data(self, X, dtype=np.float64, reset=False)
        out = self.pls_.predict(_lagged(x, int(self.lags))).reshape(x.shape[0], self.n_outputs_)
        return out[:, 0] if self._y_1d else out

    def residual(self, X: Any, y: Any) -> np.ndarray:
        """Whitened prediction errors :math:`r = S^{-1/2}(y - \\hat y)`, ``(n, n_outputs)``."""
        pred = np.asarray(self.predict(X), dtype=np.float64).reshape(-1, self.n_outputs_)
        yy = np.asarray(y, dtype=np.float64).reshape(pred.shape[0], -1)
        if yy.shape != pred.shape:
            raise DataError(f"y must have shape {pred.shape}; got {describe(y)}")
        result: np.ndarray = (yy - pred) @ self.whitening_.T
        return result
