r"""Severity with an interval: an ensemble of regression networks, conformally calibrated.

Each fault mode with a magnitude has a base estimate :math:`b(x)` read off the model
(the stuck angle from the valve positions, a drift rate from the deficit's slope, a
sensor bias from the unexplained residual; 0 where the model offers none). An ensemble
of :math:`K` networks (``n_features -> hidden -> 1``, linear output) learns the
correction :math:`y - b(x)`, member :math:`k` on its own bootstrap resample of the
training windows and from its own seed, so that

.. math::
    \hat y = b(x) + \frac1K \sum_k f_k(x), \qquad
    \hat\sigma = \Big(\frac{1}{K-1} \sum_k (f_k(x) - \bar f(x))^2\Big)^{1/2}.

The spread alone is no interval (it ignores the noise and the model's error), so it is
calibrated by split conformal prediction (:mod:`~ssme_detect.classify.conformal`) on
windows the members never saw: with scores :math:`|y - \hat y| / (\hat\sigma +
\sigma_0)` (:math:`\sigma_0` the median spread over the training windows, which keeps
a confident ensemble's interval from collapsing) and their quantile :math:`\hat q`, the interval
:math:`\hat y \pm \hat q (\hat\sigma + \sigma_0)` covers the truth with probability at
least :math:`1 - \alpha` for windows drawn like the calibration windows (of the true
mode: applied to a misdiagnosed window the interval carries no guarantee).
"""

from __future__ import annotations

import numpy as np

from ssme_detect.classify.conformal import conformal_quantile
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.training import train_network
from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = ["SeverityEnsemble"]


class SeverityEnsemble:
    """``n_members`` regression networks on bootstrap resamples (module docstring)."""

    def __init__(
        self,
        *,
        n_members: int = 5,
        hidden: int = 8,
        epochs: int = 600,
        weight_decay: float = 1e-3,
        alpha: float = 0.1,
        seed: int = 0,
    ) -> None:
        if not isinstance(n_members, int) or n_members < 2:
            raise ConfigError(
                f"n_members must be an integer >= 2 (the spread needs two); got "
                f"{describe(n_members)}"
            )
        if not 0.0 < float(alpha) < 1.0:
            raise ConfigError(f"alpha must be in (0, 1); got {describe(alpha)}")
        self.n_members = n_members
        self.hidden = hidden
        self.epochs = epochs
        self.weight_decay = weight_decay
        self.alpha = alpha
        self.seed = seed

    def fit(
        self,
        x: np.ndarray,
        y: np.ndarray,
        base: np.ndarray,
        x_cal: np.ndarray,
        y_cal: np.ndarray,
        base_cal: np.ndarray,
    ) -> SeverityEnsemble:
        """Train on ``(x, y - base)``; calibrate the interval on the ``_cal`` windows."""
        xs, ys, bs = _rows(x, y, base)
        resid = ys - bs
        self.offset_ = float(resid.mean())
        self.scale_ = float(resid.std()) or 1.0
        t = ((resid - self.offset_) / self.scale_)[:, None]
        rng = np.random.default_rng(self.seed)
        self.members_: list[FeedForward] = []
        for k in range(self.n_members):
            idx = rng.integers(0, xs.shape[0], size=xs.shape[0])
            net, _ = train_network(
                xs[idx],
                t[idx],
                hidden=self.hidden,
                seed=self.seed * 1000 + k,
                epochs=self.epochs,
                weight_decay=self.weight_decay,
                tol=0.0,
                output="linear",
            )
            self.members_.append(net)
        xc, yc, bc = _rows(x_cal, y_cal, base_cal)
        if xc.shape[1] != xs.shape[1]:
            raise DataError(
                f"x_cal must have the {xs.shape[1]} columns of x; got {describe(x_cal)}"
            )
        # sigma_0 from the training windows only, so the calibration scores stay
        # exchangeable with a new window's
        self.spread_floor_ = float(np.median(self.predict(xs, bs)[1])) or 1e-12
        mean, sd = self.predict(xc, bc)
        score = np.abs(yc - mean) / (sd + self.spread_floor_)
        self.quantile_ = conformal_quantile(score, self.alpha)
        return self

    def predict(self, x: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Estimate :math:`\\hat y` and ensemble spread :math:`\\hat\\sigma` per row."""
        xs = np.asarray(x, dtype=np.float64)
        out = np.stack([net.evaluate(xs)[:, 0] for net in self.members_]) * self.scale_
        out += self.offset_
        mean: np.ndarray = np.asarray(base, dtype=np.float64) + out.mean(axis=0)
        sd: np.ndarray = out.std(axis=0, ddof=1)
        return mean, sd

    def interval(
        self, x: np.ndarray, base: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Estimate and its :math:`(1-\\alpha)` conformal interval ``(mean, lo, hi)``."""
        mean, sd = self.predict(x, base)
        half = self.quantile_ * (sd + self.spread_floor_)
        return mean, mean - half, mean + half


def _rows(x: np.ndarray, y: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, ...]:
    xs = np.asarray(x, dtype=np.float64)
    ys = np.asarray(y, dtype=np.float64)
    bs = np.asarray(base, dtype=np.float64)
    if xs.ndim != 2 or ys.shape != (xs.shape[0],) or bs.shape != ys.shape:
        raise DataError(
            f"x must be (n, F) with one target and one base each; got {describe(x)}, "
            f"{describe(y)} and {describe(base)}"
        )
    if not (np.isfinite(xs).all() and np.isfinite(ys).all() and np.isfinite(bs).all()):
        raise DataError("x, y and base must be finite")
    return xs, ys, bs
