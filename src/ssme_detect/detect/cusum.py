r"""Page's CUSUM on the log-likelihood ratio of a Gaussian mean shift.

.. math::  g_k = \max(0,\ g_{k-1} + s_k), \qquad \text{alarm when } g_k \ge h,

with :math:`s_k` the log-likelihood ratio of sample :math:`k`
(:class:`~ssme_detect.detect.gaussian.GaussianShift`), so :math:`h` is in
log-likelihood units. The two-sided version runs the CUSUMs of :math:`+\nu` and
:math:`-\nu` side by side and alarms on either. Thresholds for a target mean time to
false alarm come from :func:`~ssme_detect.detect.arl.threshold_for_arl0` (exact
integral equation, or Siegmund's approximation). CUSUM is optimal in Lorden's sense
(Moustakides 1986): no detector with the same ARL0 has a smaller worst-case delay.
"""

from __future__ import annotations

import numpy as np

from ssme_detect.core.errors import ConfigError
from ssme_detect.core.validate import check_positive
from ssme_detect.detect.arl import threshold_for_arl0
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.detect.gaussian import GaussianShift
from ssme_detect.detect.kernels import CUSUM_KIND, LLRRecursion

__all__ = ["CUSUM"]


class CUSUM(LLRRecursion, SequentialDetector):
    """CUSUM for a Gaussian mean shift.

    Parameters
    ----------
    shift
        The shift to detect (direction and size) and the residual covariance.
    h
        Threshold in log-likelihood units.
    two_sided
        Also watch for the opposite shift.
    restart
        Restart the statistic after an alarm (monitoring).
    """

    name = "cusum"

    def __init__(
        self, shift: GaussianShift, h: float, *, two_sided: bool = False, restart: bool = True
    ) -> None:
        if not isinstance(shift, GaussianShift):
            raise ConfigError(f"shift must be a GaussianShift; got {type(shift).__name__}")
        super().__init__(dim=shift.dim, restart=restart)
        self.shift = shift
        self.h = check_positive("h", h)
        self.two_sided = bool(two_sided)
        self._w = shift.weights
        self._kl = shift.kl
        self._kind = CUSUM_KIND
        self._upper = self.h
        self._lower = -np.inf

    @classmethod
    def from_arl0(
        cls,
        shift: GaussianShift,
        arl0: float,
        *,
        two_sided: bool = False,
        method: str = "markov",
        restart: bool = True,
    ) -> CUSUM:
        """CUSUM whose mean time to false alarm is ``arl0`` samples (i.i.d. residuals)."""
        b = float(np.sqrt(2.0 * shift.kl))
        h = threshold_for_arl0(arl0, b, two_sided=two_sided, method=method)
        return cls(shift, h, two_sided=two_sided, restart=restart)
