r"""Is a leftover residual white? Its segment means, at every scale from a run down.

An exact form (an offset, a span factor, a dead time) that truly caused the gap leaves
the sensor's white noise. One that only stands in for another effect leaves the
difference of two smooth responses, which is slow: a span factor standing in for an
offset leaves :math:`b - \hat g\,y`, which moves with the channel's level over seconds.
Spread over every sample, such a leftover barely raises the mean square (the energy
test's :math:`z`), but it moves the means of long segments far more than white noise
can. With the residual :math:`e` of one channel cut into segments of :math:`m` samples
(each run on its own), :math:`n_s` valid samples and mean :math:`\bar e_s` in segment
:math:`s`, and the sensor's noise variance :math:`\sigma^2`,

.. math::
    Q_m = \sum_s \frac{n_s\,\bar e_s^2}{\sigma^2} \sim \chi^2_{S_m}
    \quad\text{under white noise},

for segments of a whole run, halves, quarters, ... down to ``MIN_SEGMENT`` samples.
:func:`structure_z` returns the smallest of these p-values, times the number of scales
(Bonferroni), as a standard-normal quantile: at most 3 is as white as the leftover
``z`` test's 3 standard deviations.

The test assumes white sensor noise at the sample rate, as the Ljung-Box test of the
``noise`` candidate does; noise correlated over several samples inflates :math:`Q_m`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import log_ndtr, ndtri_exp
from scipy.stats import chi2

__all__ = ["MIN_SEGMENT", "structure_z"]

#: The shortest segment [samples]: shorter ones add little to the energy test.
MIN_SEGMENT = 8


def _scales(n: int) -> list[int]:
    out, m = [], n
    while m >= MIN_SEGMENT:
        out.append(m)
        m //= 2
    return out or [n]


def _log_sf(q: float, dof: int) -> float:
    r""":math:`\ln P(\chi^2_k > q)`; far in the tail, where it underflows, by the
    Wilson-Hilferty normal approximation (in log form, which does not)."""
    exact = float(chi2.logsf(q, dof))
    if math.isfinite(exact):
        return exact
    a = 2.0 / (9.0 * dof)
    return float(log_ndtr(-((q / dof) ** (1.0 / 3.0) - (1.0 - a)) / math.sqrt(a)))


def structure_z(e: np.ndarray, var: float) -> float:
    """The leftover ``e`` ``(R, N)`` of one channel with noise variance ``var``: the
    strongest structure in its segment means as a standard-normal quantile (see the
    module notes), 0 where nothing stands out; NaN where ``var`` is not positive or
    ``e`` has no valid sample."""
    if not var > 0 or not np.isfinite(e).any():
        return float("nan")
    scales = _scales(e.shape[1])
    logp = math.inf
    for m in scales:
        q, dof = 0.0, 0
        for run in e:
            for seg in np.array_split(run, max(1, run.shape[0] // m)):
                ok = np.isfinite(seg)
                n = int(ok.sum())
                if n:
                    q += n * float(np.mean(seg[ok])) ** 2 / var
                    dof += 1
        logp = min(logp, _log_sf(q, dof))
    # Bonferroni over the scales, then the one-sided normal quantile of that p (0 where
    # the adjusted p reaches one half: nothing stands out)
    return max(0.0, float(-ndtri_exp(min(logp + math.log(len(scales)), math.log(0.5)))))
