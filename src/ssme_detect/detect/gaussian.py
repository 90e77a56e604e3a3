r"""Gaussian residual models: covariance checks, whitening, and the log-likelihood ratio
of a mean shift.

For residuals :math:`r \sim N(0, S)` under no fault and :math:`N(\nu, S)` under a fault,
the log-likelihood ratio of one sample is

.. math::  s(r) = \nu^\top S^{-1}\left(r - \tfrac12\nu\right) = w^\top r - K,
           \qquad w = S^{-1}\nu,\quad K = \tfrac12 \nu^\top S^{-1}\nu ,

with :math:`s \sim N(-K, 2K)` under no fault and :math:`N(K, 2K)` under the fault;
:math:`K` is the Kullback-Leibler information per sample (a shift of :math:`b` standard
deviations gives :math:`K = b^2/2`). Whitening uses the Cholesky factor
:math:`S = L L^\top`: :math:`z = L^{-1} r` by a triangular solve, never an inverse.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.validate import real_array

__all__ = ["GaussianShift", "cholesky_factor", "whiten"]


def cholesky_factor(cov: np.ndarray | float, name: str = "cov") -> np.ndarray:
    """Lower Cholesky factor of a covariance, or a clear error if it is not positive definite."""
    s = np.atleast_2d(real_array(name, cov))
    if s.ndim != 2 or s.shape[0] != s.shape[1] or s.size == 0:
        raise ConfigError(f"{name} must be a square matrix; got {describe(cov)}")
    if not np.all(np.isfinite(s)):
        raise ConfigError(f"{name} must be finite")
    if not np.allclose(s, s.T, rtol=1e-10, atol=1e-14 * np.max(np.abs(s))):
        raise ConfigError(f"{name} must be symmetric")
    try:
        return np.linalg.cholesky(s)
    except np.linalg.LinAlgError:
        eig = np.linalg.eigvalsh(s)
        raise ConfigError(
            f"{name} must be positive definite; its smallest eigenvalue is {eig.min():.3g}"
        ) from None


def whiten(r: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """:math:`z = L^{-1} r` for samples in the last axis of ``r``."""
    flat = np.asarray(r, dtype=np.float64).reshape(-1, chol.shape[0])
    z = solve_triangular(chol, flat.T, lower=True).T
    return z.reshape(np.shape(r))


@dataclass(frozen=True, eq=False)
class GaussianShift:
    """A mean shift ``nu`` of Gaussian residuals with covariance ``cov``.

    Attributes
    ----------
    nu
        ``(dim,)`` shift under the fault.
    cov
        ``(dim, dim)`` residual covariance (a scalar variance for one channel).
    """

    nu: np.ndarray
    cov: np.ndarray

    def __post_init__(self) -> None:
        nu = np.atleast_1d(real_array("nu", self.nu))
        chol = cholesky_factor(self.cov)
        if nu.shape != (chol.shape[0],) or not np.all(np.isfinite(nu)):
            raise ConfigError(
                f"nu must be a finite vector of {chol.shape[0]} values to match cov; got "
                f"{describe(self.nu)}"
            )
        if not np.any(nu != 0):
            raise ConfigError("nu must not be zero: a zero shift cannot be detected")
        object.__setattr__(self, "nu", nu)
        object.__setattr__(self, "cov", chol @ chol.T)
        object.__setattr__(self, "_chol", chol)

    @classmethod
    def scalar(cls, b: float, sigma: float = 1.0) -> GaussianShift:
        """A shift of ``b`` standard deviations of a scalar residual with std ``sigma``."""
        return cls(np.array([b * sigma]), np.array([[sigma * sigma]]))

    @property
    def dim(self) -> int:
        """Number of residual channels."""
        return int(self.nu.shape[0])

    @property
    def weights(self) -> np.ndarray:
        """:math:`w = S^{-1}\\nu` (by two triangular solves)."""
        c = self._chol  # type: ignore[attr-defined]
        return solve_triangular(c.T, solve_triangular(c, self.nu, lower=True), lower=False)

    @property
    def kl(self) -> float:
        """:math:`K = \\tfrac12 \\nu^\\top S^{-1}\\nu`."""
        return 0.5 * float(self.nu @ self.weights)

    def llr(self, r: np.ndarray) -> np.ndarray:
        """Log-likelihood ratio of each sample (last axis = channels)."""
        return np.asarray(r, dtype=np.float64) @ self.weights - self.kl

    def negated(self) -> GaussianShift:
        """The opposite shift (for two-sided tests)."""
        return GaussianShift(-self.nu, self.cov)
