r"""Neyman-Pearson threshold tests on each residual sample.

The paper's detector: compare the residual with a threshold set from its fault-free
distribution so that the false-alarm probability per sample is :math:`\alpha`.

``mode="chi2"`` (multivariate): whiten with the Cholesky factor of the fault-free
covariance, :math:`z = L^{-1} r`, and alarm when :math:`T = z^\top z` exceeds
:math:`\chi^2_{p,\,1-\alpha}` (exact for Gaussian residuals).

``mode="channel"``: alarm when any channel exceeds its own two-sided threshold
:math:`|r_i| > c_i`; with :math:`p` channels each gets
:math:`\alpha_i = 1 - (1-\alpha)^{1/p}` (Šidák: exact for independent channels,
conservative for positively dependent ones), :math:`c_i = \sigma_i\,\Phi^{-1}(1 - \alpha_i/2)`.

Distribution-free variant (:meth:`NPThreshold.from_samples`): the threshold is an order
statistic of the fault-free statistic chosen so that, with probability ``confidence``,
the true exceedance probability is at most :math:`\alpha`: the smallest :math:`j` with
:math:`P(\mathrm{Bin}(n, 1-\alpha) \le j - 1) \ge` ``confidence`` gives
:math:`c = T_{(j)}`.

A per-sample :math:`\alpha` is not a false-alarm rate per hour when successive samples
are correlated (deadbeat residuals are moving-average correlated over :math:`\mu`
samples); calibrate that by simulation on fault-free records.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import binom, chi2, norm

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_finite, real_array
from ssme_detect.detect.base import Alarm, SequentialDetector, check_sample
from ssme_detect.detect.gaussian import cholesky_factor

__all__ = ["NPThreshold"]


def _alpha(alpha: float) -> float:
    a = check_finite("alpha", alpha)
    if not 0.0 < a < 1.0:
        raise ConfigError(f"alpha must be strictly inside (0, 1); got {describe(alpha)}")
    return a


class NPThreshold(SequentialDetector):
    """Per-sample threshold test (memoryless: every sample is tested on its own).

    Parameters
    ----------
    cov
        Fault-free residual covariance ``(dim, dim)``.
    alpha
        Target false-alarm probability per sample.
    mode
        ``"chi2"`` or ``"channel"`` (see the module notes).
    threshold
        Override the Gaussian threshold (used by :meth:`from_samples`).
    """

    name = "np"
    memoryless = True

    def __init__(
        self,
        cov: np.ndarray,
        alpha: float,
        *,
        mode: str = "chi2",
        threshold: float | np.ndarray | None = None,
    ) -> None:
        chol = cholesky_factor(cov)
        super().__init__(dim=chol.shape[0], restart=True)
        if mode not in ("chi2", "channel"):
            raise ConfigError(f"mode must be 'chi2' or 'channel'; got {describe(mode)}")
        self.mode = mode
        self.alpha = _alpha(alpha)
        self._chol = chol
        self._linv = np.linalg.inv(chol)  # whitening z = L^-1 r as one matrix product
        self._sigma = np.sqrt(np.diag(chol @ chol.T))
        if threshold is not None:
            th = real_array("threshold", threshold)
            if th.shape not in ((), (1,)) or not bool(np.all(np.isfinite(th) & (th > 0))):
                raise ConfigError(
                    f"threshold must be one finite number > 0; got {describe(threshold)}"
                )
            self.threshold = th.reshape(())
        elif mode == "chi2":
            self.threshold = np.asarray(chi2.ppf(1.0 - self.alpha, self.dim))
        else:
            a_i = 1.0 - (1.0 - self.alpha) ** (1.0 / self.dim)
            self.threshold = np.asarray(norm.ppf(1.0 - a_i / 2.0))

    def statistic(self, r: np.ndarray) -> np.ndarray:
        """The test statistic of each sample: :math:`T = |L^{-1}r|^2` or
        :math:`\\max_i |r_i|/\\sigma_i`."""
        r = np.asarray(r, dtype=np.float64)
        if self.mode == "chi2":
            z = r @ self._linv.T
            return np.sum(z * z, axis=-1)
        return np.max(np.abs(r) / self._sigma, axis=-1)

    @classmethod
    def from_samples(
        cls, fault_free: np.ndarray, alpha: float, *, mode: str = "chi2", confidence: float = 0.95
    ) -> NPThreshold:
        """Distribution-free threshold from fault-free residual samples ``(..., dim)``."""
        arr = real_array("fault_free", fault_free, error=DataError)
        if arr.ndim < 2:
            raise DataError(f"fault_free must be (n_samples, dim) or more; got {describe(arr)}")
        flat = arr.reshape(-1, arr.shape[-1])
        flat = flat[np.all(np.isfinite(flat), axis=1)]
        a = _alpha(alpha)
        if not 0.0 < confidence < 1.0:
            raise ConfigError(f"confidence must be in (0, 1); got {describe(confidence)}")
        n = flat.shape[0]
        j = int(binom.ppf(confidence, n, 1.0 - a)) + 1  # smallest j: cdf(j-1) >= confidence
        if j > n:
            raise DataError(
                f"{n} fault-free samples are too few for alpha={a:g} at confidence "
                f"{confidence:g}: need about {math.ceil(-math.log(1 - confidence) / a)}"
            )
        det = cls(np.cov(flat.T).reshape(flat.shape[1], flat.shape[1]), a, mode=mode)
        stats = np.sort(det.statistic(flat))
        det.threshold = np.asarray(stats[j - 1])
        return det

    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        return {"stat": np.zeros(n_streams)}

    def update(self, r: np.ndarray | float) -> Alarm | None:
        """One sample: the same statistic and policy as :meth:`run`, without batch set-up."""
        arr = check_sample(r, self.dim)
        stat = float(self.statistic(arr))
        if not math.isfinite(stat) and np.isinf(arr).any():
            raise DataError("residuals must not be infinite (NaN marks a missing sample)")
        k = self._k
        self._k += 1
        if stat > self.threshold:  # a NaN sample (missing) compares False: skipped
            return Alarm(k, stat, self.name, {})
        return None

    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        stat = self.statistic(r)
        return {"stat": stat}, stat, stat > self.threshold
