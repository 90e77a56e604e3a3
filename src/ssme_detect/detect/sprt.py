r"""Wald's sequential probability ratio test, and its repeated form for monitoring.

With :math:`S_n = \sum_{k \le n} s_k` the cumulative log-likelihood ratio, decide

.. math::  H_1 \text{ when } S_n \ge A = \ln\frac{1-\beta}{\alpha},\qquad
           H_0 \text{ when } S_n \le B = \ln\frac{\beta}{1-\alpha}.

The realised error rates are at most :math:`\alpha/(1-\beta)` and
:math:`\beta/(1-\alpha)`. Wald's average sample numbers, ignoring the overshoot,

.. math::  E_1 N \approx \frac{(1-\beta)A + \beta B}{K},\qquad
           E_0 N \approx \frac{(1-\alpha)|B| - \alpha A}{K},

and the overshoot-corrected ones with both boundaries moved out by :math:`0.583\,b`
(a shift of :math:`b` standard deviations; Siegmund 1985). For monitoring, the test
restarts at :math:`S = 0` after each :math:`H_0` decision (and after an alarm); the
two-sided form runs the tests of :math:`+\nu` and :math:`-\nu` side by side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_in_range, check_positive
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.detect.gaussian import GaussianShift
from ssme_detect.detect.kernels import SPRT_KIND, LLRRecursion

__all__ = ["SPRT", "SPRTDecisions", "wald_asn"]


def _boundaries(alpha: float, beta: float) -> tuple[float, float]:
    a = check_in_range("alpha", alpha, 0.0, 1.0)
    b = check_in_range("beta", beta, 0.0, 1.0)
    if not (0.0 < a < 1.0 and 0.0 < b < 1.0):
        raise ConfigError(
            f"alpha and beta must be strictly inside (0, 1); got {describe(a)} and {describe(b)}"
        )
    return math.log((1.0 - b) / a), math.log(b / (1.0 - a))


def wald_asn(
    alpha: float, beta: float, b: float, *, fault: bool = True, corrected: bool = False
) -> float:
    """Wald's average sample number for a Gaussian shift of ``b`` sigma (see module)."""
    upper, lower = _boundaries(alpha, beta)
    if corrected:
        upper += 0.583 * abs(b)
        lower -= 0.583 * abs(b)
    kl = 0.5 * b * b
    if fault:
        return ((1.0 - beta) * upper + beta * lower) / kl
    return ((1.0 - alpha) * abs(lower) - alpha * upper) / kl


@dataclass(frozen=True)
class SPRTDecisions:
    """Outcome of single (non-restarted) tests: decision (1 = H1, 0 = H0, -1 = none)
    and the number of samples used, per run."""

    decision: np.ndarray
    n_samples: np.ndarray


class SPRT(LLRRecursion, SequentialDetector):
    """Wald's SPRT for a Gaussian mean shift, repeated for monitoring.

    Parameters
    ----------
    shift
        The shift under H1 and the residual covariance.
    alpha, beta
        Target false-alarm and missed-detection probabilities of one test, in (0, 1).
    two_sided
        Also test the opposite shift.
    upper
        Override Wald's upper boundary :math:`A` (e.g. one calibrated for a false-alarm
        rate per hour); the lower boundary stays :math:`B` of ``alpha`` and ``beta``.
    """

    name = "sprt"

    def __init__(
        self,
        shift: GaussianShift,
        alpha: float,
        beta: float,
        *,
        two_sided: bool = False,
        restart: bool = True,
        upper: float | None = None,
    ) -> None:
        if not isinstance(shift, GaussianShift):
            raise ConfigError(f"shift must be a GaussianShift; got {type(shift).__name__}")
        super().__init__(dim=shift.dim, restart=restart)
        self.shift = shift
        self.upper, self.lower = _boundaries(alpha, beta)  # checks alpha and beta first
        self.alpha, self.beta = float(alpha), float(beta)
        if upper is not None:
            self.upper = check_positive("upper", upper)
        self.two_sided = bool(two_sided)
        self._w = shift.weights
        self._kl = shift.kl
        self._kind = SPRT_KIND
        self._upper = self.upper
        self._lower = self.lower

    def decide(self, r: np.ndarray) -> SPRTDecisions:
        """Run one (one-sided, non-restarted) test per record until a boundary is crossed.

        ``r`` is ``(n_runs, n_samples, dim)``; runs that cross neither boundary within
        the record get decision -1.
        """
        arr = np.asarray(r, dtype=np.float64)
        if arr.ndim != 3 or arr.shape[2] != self.dim:
            raise DataError(f"r must have shape (n_runs, n_samples, {self.dim}); got {describe(r)}")
        s = np.cumsum(arr @ self._w - self._kl, axis=1)
        up = s >= self.upper
        down = s <= self.lower
        hit = up | down
        first = np.where(hit.any(axis=1), np.argmax(hit, axis=1), -1)
        rows = np.arange(arr.shape[0])
        decision = np.where(first < 0, -1, np.where(up[rows, np.maximum(first, 0)], 1, 0))
        return SPRTDecisions(decision, np.where(first < 0, arr.shape[1], first + 1))
