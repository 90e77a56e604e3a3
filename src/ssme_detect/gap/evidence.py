"""The statistics of a fit: residual sums of squares, BIC, the gap's excess over the noise,
whiteness (Ljung-Box and the segment-mean test) and Vuong's test of non-nested fits.

The formulas are in :mod:`~ssme_detect.gap.attribution`'s notes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.gap.candidate import Candidate
from ssme_detect.gap.structure import structure_z

__all__ = [
    "Excess",
    "bic",
    "channel_rss",
    "difference_variance",
    "leftover_structure",
    "ljung_box_p",
    "ratio",
    "sample_scores",
    "vuong_z",
]


def ratio(a: float, b: float) -> float:
    return float(a / b) if b > 0 else float("nan")


def ljung_box_p(e: np.ndarray, lags: int = 25) -> float:
    """Ljung-Box p-value at ``lags`` of the residuals ``e`` ``(R, N)``, each run's
    valid samples about its mean, the runs joined (statsmodels)."""
    from statsmodels.stats.diagnostic import acorr_ljungbox

    series = np.concatenate([x[np.isfinite(x)] - np.nanmean(x) for x in e])
    return float(acorr_ljungbox(series, lags=[lags], return_df=True)["lb_pvalue"].iloc[0])


def channel_rss(real: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = real - pred
    ok = np.isfinite(e)
    return np.where(ok, e * e, 0.0).sum(axis=(0, 1)), ok.sum(axis=(0, 1))


@dataclass(frozen=True)
class Excess:
    """The gap's excess over the sensor noise, summed over the outputs: channel
    :math:`j`'s mean square residual in units of its noise variance, less 1 (a channel
    without one counts for nothing: weight and floor 0)."""

    weights: np.ndarray
    floor: np.ndarray

    def __call__(self, real: np.ndarray, pred: np.ndarray) -> tuple[float, float]:
        """The excess, and its standard deviation were the residual sensor noise alone."""
        rss, n = channel_rss(real, pred)
        use = n > 0
        mse = np.where(use, rss / np.maximum(n, 1), 0.0)
        excess = float(np.sum((self.weights * mse - self.floor)[use]))
        sd = float(np.sqrt(np.sum((2.0 * self.floor / np.maximum(n, 1))[use])))
        return excess, sd

    def leftover(
        self, real: np.ndarray, pred: np.ndarray, channel: int | None = None
    ) -> tuple[float, float]:
        """The excess, and it in standard deviations of its noise-only value (a channel
        without a noise level counts for nothing in either); the latter NaN when no
        channel has one, or ``channel`` (the output a sensor effect acts on) has none."""
        ex, sd = self(real, pred)
        if sd <= 0 or (channel is not None and self.floor[channel] == 0):
            return ex, float("nan")
        return ex, ex / sd


def difference_variance(e: np.ndarray) -> np.ndarray:
    """Each channel's noise variance estimated as half the mean square first difference
    of ``e`` ``(R, N, p)`` (NaN-aware; 0 where there is none)."""
    d = np.diff(e, axis=1)
    ok = np.isfinite(d)
    n = ok.sum(axis=(0, 1))
    ss = np.where(ok, d, 0.0) ** 2
    return np.where(n > 0, ss.sum(axis=(0, 1)) / (2.0 * np.maximum(n, 1)), 0.0)


def leftover_structure(
    cs: Sequence[Candidate],
    cal: tuple[np.ndarray, np.ndarray],
    held: tuple[np.ndarray, np.ndarray],
    var: np.ndarray,
) -> float:
    """The strongest structure left on the output channels the sensor effects among
    ``cs`` act on, calibration and held-out runs together (``(real, prediction)`` each);
    NaN where none of ``cs`` is a sensor effect."""
    zs = [
        structure_z(np.concatenate([cal[0] - cal[1], held[0] - held[1]])[..., c.index],
                    float(var[c.index]))
        for c in cs
        if c.effect.acts_on == "output"
    ]  # fmt: skip
    finite = [z for z in zs if np.isfinite(z)]
    return max(finite) if finite else float("nan")


def bic(rss: np.ndarray, n: np.ndarray, k: int) -> float:
    use = n > 0
    return float(
        np.sum(n[use] * np.log(np.maximum(rss[use], 1e-300) / n[use])) + k * np.log(n.sum())
    )


def sample_scores(real: np.ndarray, pred: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Each calibration sample's weighted squared residual summed over the outputs, the
    runs joined (NaN where a channel is missing)."""
    e2 = (real - pred) ** 2 * weights
    return np.asarray(e2.sum(axis=2).reshape(-1))


def vuong_z(a: np.ndarray, b: np.ndarray, lags: int = 25) -> float:
    r"""Vuong's (1989) statistic for two non-nested fits with one parameter each:
    :math:`z = \sqrt n\,\bar d / \hat\omega` with :math:`d_k` the difference of the
    samples' weighted squared residuals and :math:`\hat\omega^2` its Newey-West
    long-run variance (Bartlett weights, ``lags`` lags: the residuals are
    autocorrelated where a fit is wrong); positive when ``a`` fits worse."""
    d = a - b
    d = d[np.isfinite(d)]
    n = d.size
    if n < 2:
        return float("nan")
    dc = d - d.mean()
    lrv = float(dc @ dc) / n
    for k in range(1, min(lags, n - 1) + 1):
        lrv += 2.0 * (1.0 - k / (lags + 1.0)) * float(dc[k:] @ dc[:-k]) / n
    if lrv <= 0:
        return float(np.copysign(np.inf, d.mean())) if d.mean() != 0 else 0.0
    return float(np.sqrt(n) * d.mean() / np.sqrt(lrv))
