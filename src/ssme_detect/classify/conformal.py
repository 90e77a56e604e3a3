r"""Split-conformal quantiles: intervals and thresholds with finite-sample guarantees.

Given calibration scores :math:`s_1, \dots, s_n` exchangeable with a new score
:math:`s_{n+1}`, the :math:`\lceil (n+1)(1-\alpha) \rceil`-th smallest calibration score
:math:`\hat q` satisfies

.. math::  1 - \alpha \le P(s_{n+1} \le \hat q) < 1 - \alpha + \frac{1}{n+1}

(Vovk et al. 2005; Lei et al. 2018), whatever the scores' distribution. With the
*normalised* score :math:`s = |y - \hat y| / \hat\sigma` of a prediction :math:`\hat y`
and a spread :math:`\hat\sigma` (here an ensemble's), the interval
:math:`\hat y \pm \hat q \hat\sigma` covers :math:`y` with that probability and is
narrow where the ensemble agrees and wide where it does not.
"""

from __future__ import annotations

import math

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = ["conformal_quantile"]


def conformal_quantile(scores: np.ndarray, alpha: float) -> float:
    r"""The split-conformal quantile :math:`\hat q` of ``scores`` at miscoverage ``alpha``.

    Raises
    ------
    DataError
        With fewer than :math:`1/\alpha - 1` finite scores, where :math:`\hat q` would
        have to be infinite.
    """
    a = float(alpha)
    if not 0.0 < a < 1.0:
        raise ConfigError(f"alpha must be in (0, 1); got {describe(alpha)}")
    s = np.sort(np.asarray(scores, dtype=np.float64).ravel())
    s = s[np.isfinite(s)]
    n = s.size
    k = math.ceil((n + 1) * (1.0 - a))
    if k > n:
        raise DataError(
            f"scores must hold at least {math.ceil((1 - a) / a)} finite values for a "
            f"(1 - {a:g}) conformal quantile; got {n}"
        )
    return float(s[k - 1])
