r"""Residual sources built on filterpy: Kalman innovations and an MMAE filter bank.

:class:`KalmanInnovations` runs ``filterpy.kalman.KalmanFilter`` on an identified
alpha-canonical model (:math:`F = A`, :math:`B`, :math:`H = C`, in deviations from the
model's operating point) with process and measurement noise covariances :math:`Q, R`.
Its innovations :math:`\gamma_k = y_k - H\hat x_{k|k-1}` have covariance
:math:`S_k = H P_{k|k-1} H^\top + R`; with the model right and no fault they are white,
so they feed the same detectors as the deadbeat residuals (with :math:`S` for the
covariance). :func:`mmae_bank` builds filterpy's ``MMAEFilterBank`` over several models
(hypotheses), a peer baseline for isolation: it reports the posterior probability of
each hypothesis after every sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.detect.gaussian import cholesky_factor
from ssme_detect.ident.alpha import AlphaModel

__all__ = ["InnovationsResult", "KalmanInnovations", "MMAEResult", "mmae_bank"]


@dataclass(frozen=True, eq=False)
class InnovationsResult:
    """Innovations ``(n_samples, p)`` and their covariances ``(n_samples, p, p)``."""

    innovations: np.ndarray
    covariance: np.ndarray

    @property
    def steady_covariance(self) -> np.ndarray:
        """The innovation covariance at the end of the record (the filter's steady state)."""
        return self.covariance[-1]


def _filter(model: AlphaModel, q: np.ndarray, r: np.ndarray):  # type: ignore[no-untyped-def]
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=model.n, dim_z=model.p, dim_u=model.m)
    kf.F = np.array(model.a)
    kf.B = np.array(model.b)
    kf.H = np.array(model.c)
    kf.Q = q
    kf.R = r
    kf.x = np.zeros((model.n, 1))
    kf.P = q.copy()
    return kf


def _noise(
    model: AlphaModel, q: np.ndarray | float, r: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    qq = np.asarray(q, dtype=np.float64)
    rr = np.asarray(r, dtype=np.float64)
    qq = qq * np.eye(model.n) if qq.ndim == 0 else qq
    rr = rr * np.eye(model.p) if rr.ndim == 0 else (np.diag(rr) if rr.ndim == 1 else rr)
    cholesky_factor(qq, "q")
    cholesky_factor(rr, "r")
    if qq.shape != (model.n, model.n) or rr.shape != (model.p, model.p):
        raise ConfigError(
            f"q must be ({model.n}, {model.n}) and r ({model.p}, {model.p}); got "
            f"{qq.shape} and {rr.shape}"
        )
    return qq, rr


def _records(model: AlphaModel, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    uu = np.asarray(u, dtype=np.float64)
    yy = np.asarray(y, dtype=np.float64)
    if uu.ndim != 2 or uu.shape[1] != model.m or yy.shape != (uu.shape[0], model.p):
        raise DataError(
            f"u must be (n_samples, {model.m}) and y (n_samples, {model.p}); got "
            f"{describe(u)} and {describe(y)}"
        )
    y0, u0 = model.operating_point
    return uu - u0, yy - y0


class KalmanInnovations:
    """Kalman-filter innovations of an identified model, via filterpy.

    Parameters
    ----------
    model
        The identified point model (its operating point is subtracted).
    q, r
        Process and measurement noise covariances (scalars mean multiples of I; a vector
        for ``r`` means its diagonal).
    """

    def __init__(self, model: AlphaModel, q: np.ndarray | float, r: np.ndarray | float) -> None:
        if not isinstance(model, AlphaModel):
            raise ConfigError(f"model must be an AlphaModel; got {type(model).__name__}")
        self.model = model
        self.q, self.r = _noise(model, q, r)

    def run(self, u: np.ndarray, y: np.ndarray) -> InnovationsResult:
        """Innovations of one record (``u`` are the valve commands, ``y`` the outputs)."""
        du, dy = _records(self.model, u, y)
        kf = _filter(self.model, self.q, self.r)
        n, p = dy.shape
        gam = np.empty((n, p))
        cov = np.empty((n, p, p))
        for k in range(n):
            kf.update(dy[k][:, None])
            gam[k] = np.asarray(kf.y).ravel()
            cov[k] = kf.S
            kf.predict(u=du[k][:, None])
        return InnovationsResult(gam, cov)


@dataclass(frozen=True, eq=False)
class MMAEResult:
    """Posterior probability of each hypothesis after each sample."""

    names: tuple[str, ...]
    probability: np.ndarray  # (n_samples, n_hypotheses)

    @property
    def decision(self) -> np.ndarray:
        """Index of the most probable hypothesis after each sample."""
        return np.argmax(self.probability, axis=1)


def mmae_bank(
    models: Mapping[str, AlphaModel],
    u: np.ndarray,
    y: np.ndarray,
    q: np.ndarray | float,
    r: np.ndarray | float,
) -> MMAEResult:
    """Run filterpy's MMAE bank with one Kalman filter per hypothesis on one record.

    The hypotheses must share one operating point (the bank hands every filter the same
    measurement); they differ in their dynamics, e.g. the nominal model and models of
    faulted engines identified at the same point.
    """
    from filterpy.kalman import MMAEFilterBank

    if len(models) < 2:
        raise ConfigError(f"an MMAE bank needs at least two hypotheses; got {len(models)}")
    names = tuple(models)
    first = models[names[0]]
    y0, u0 = first.operating_point
    filters = []
    for name in names:
        mdl = models[name]
        if (mdl.n, mdl.p, mdl.m) != (first.n, first.p, first.m):
            raise ConfigError(f"hypothesis {name!r} has other dimensions than {names[0]!r}")
        oy, ou = mdl.operating_point
        if not (np.allclose(oy, y0) and np.allclose(ou, u0)):
            raise ConfigError(f"hypothesis {name!r} has another operating point than {names[0]!r}")
        qq, rr = _noise(mdl, q, r)
        filters.append(_filter(mdl, qq, rr))
    du, dy = _records(first, u, y)
    bank = MMAEFilterBank(filters, np.full(len(names), 1.0 / len(names)), first.n)
    prob = np.empty((dy.shape[0], len(names)))
    for k in range(dy.shape[0]):
        bank.update(dy[k][:, None])
        prob[k] = bank.p
        for f in filters:
            f.predict(u=du[k][:, None])
    return MMAEResult(names, prob)
