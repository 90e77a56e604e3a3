r"""The "unknown" answer: a Mahalanobis gate on the diagnosis features.

A classifier trained on :math:`K` fault modes answers one of them for any input. To
answer "unknown" for a fault it was not trained on, the diagnosis level measures how far
a window's standardised features :math:`z` lie from every trained mode, with the class
means :math:`\mu_k` and one shared covariance :math:`\Sigma` (the linear-discriminant
model; Lee et al. 2018 use it on network features for the same purpose),

.. math::  D(z) = \min_k\, (z - \mu_k)^\top \Sigma^{-1} (z - \mu_k),

estimated with Ledoit-Wolf shrinkage (:class:`sklearn.covariance.LedoitWolf`), which
keeps :math:`\Sigma^{-1}` stable with a few dozen windows per mode. The threshold is the
split-conformal quantile of :math:`D` on calibration windows of the known modes, so a
window of a known mode is called "unknown" with probability at most :math:`\alpha`
(:mod:`~ssme_detect.classify.conformal`). A window of an unseen mode is caught when its
features fall outside every known cloud: a Pc sensor bias leaves a Pc residual that no
valve deficit explains, which none of the engine faults do.
"""

from __future__ import annotations

import numpy as np
from sklearn.covariance import LedoitWolf

from ssme_detect.classify.conformal import conformal_quantile
from ssme_detect.core.errors import DataError, describe

__all__ = ["MahalanobisGate"]


class MahalanobisGate:
    """Class-conditional Gaussian gate with a conformal threshold (module docstring).

    Attributes (after :meth:`fit`)
    ------------------------------
    means_
        :math:`\\mu_k` ``(K, F)``.
    precision_
        :math:`\\Sigma^{-1}` ``(F, F)``.
    threshold_
        The conformal threshold on :math:`D`.
    """

    def __init__(self, alpha: float = 0.02) -> None:
        self.alpha = alpha

    def fit(
        self, z: np.ndarray, y: np.ndarray, z_cal: np.ndarray, y_cal: np.ndarray
    ) -> MahalanobisGate:
        """Means and covariance from ``(z, y)``; threshold from calibration ``z_cal``.

        ``y`` and ``y_cal`` are class indices ``0..K-1``; every class in ``y_cal`` must
        appear in ``y``.
        """
        zz = np.asarray(z, dtype=np.float64)
        yy = np.asarray(y)
        classes = np.unique(yy)
        if zz.ndim != 2 or yy.shape != (zz.shape[0],):
            raise DataError(f"z must be (n, F) with one label each; got {describe(z)}")
        zc = np.asarray(z_cal, dtype=np.float64)
        if zc.ndim != 2 or zc.shape[1] != zz.shape[1] or np.shape(y_cal) != (zc.shape[0],):
            raise DataError(
                f"z_cal must be (n, {zz.shape[1]}) with one label each; got {describe(z_cal)}"
            )
        if not set(np.unique(y_cal)) <= set(classes):
            raise DataError("y_cal holds classes that y does not: the gate has no mean for them")
        self.classes_ = classes
        self.means_ = np.stack([zz[yy == k].mean(axis=0) for k in classes])
        centred = zz - self.means_[np.searchsorted(classes, yy)]
        self.precision_ = LedoitWolf(assume_centered=True).fit(centred).precision_
        self.threshold_ = conformal_quantile(self.distance(zc), self.alpha)
        return self

    def distances(self, z: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distances ``(n, K)`` to each class mean."""
        diff = np.asarray(z, dtype=np.float64)[:, None, :] - self.means_[None]
        out: np.ndarray = np.einsum("nkf,fg,nkg->nk", diff, self.precision_, diff)
        return out

    def distance(self, z: np.ndarray) -> np.ndarray:
        """:math:`D(z)`, the distance to the nearest class, per row."""
        out: np.ndarray = self.distances(z).min(axis=1)
        return out

    def known(self, z: np.ndarray) -> np.ndarray:
        """Whether each row lies within the threshold of some trained class."""
        out: np.ndarray = self.distance(z) <= self.threshold_
        return out
