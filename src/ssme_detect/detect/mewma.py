r"""MEWMA: a multivariate detector for a mean shift of unknown direction (Lowry et al. 1992).

A CUSUM or SPRT needs the direction of the shift it looks for; a bank of per-channel
CUSUMs covers only the axes. The multivariate EWMA smooths the whitened residual
:math:`z_t = \Sigma^{-1/2} r_t` and tests the length of the smoothed vector:

.. math::

    W_t = \lambda z_t + (1 - \lambda) W_{t-1}, \quad W_0 = 0, \qquad
    T^2_t = \frac{2 - \lambda}{\lambda}\, \lVert W_t \rVert^2 ,

with an alarm when :math:`T^2_t > h` (Lowry, Woodall, Champ & Rigdon 1992,
*Technometrics* 34, 46-53; the asymptotic covariance :math:`\lambda/(2-\lambda)\,\Sigma` of
:math:`W`, as in their tables). :math:`\lambda = 1` is the chi-square test of
:class:`~ssme_detect.detect.threshold.NPThreshold`; small :math:`\lambda` accumulates
evidence of small shifts. Its run lengths depend on the shift only through
:math:`\delta = \lVert \Sigma^{-1/2} \mu \rVert`, whatever the direction.

In-control ARL (:func:`mewma_arl0`): without a shift the distribution of :math:`W_t` is
spherically symmetric, so :math:`\lVert W_t \rVert` is a Markov chain on its own. Given
:math:`\lVert W_{t-1} \rVert = w`, :math:`\lVert W_t \rVert^2 / \lambda^2` is non-central
chi-square with :math:`p` degrees of freedom and non-centrality
:math:`((1 - \lambda) w / \lambda)^2` (Rigdon 1995a). Dividing
:math:`[0, R]`, :math:`R^2 = h\lambda/(2-\lambda)`, into :math:`m` cells of width
:math:`g = 2R/(2m - 1)` (the first of half width, centred at 0) gives the transition matrix
:math:`P` of Runger & Prabhu (1996, *JASA* 91, 1701-1706) and
:math:`\mathrm{ARL}_0 = [(I - P)^{-1}\mathbf 1]_0`; two chains of :math:`m` and
:math:`2m` cells are combined by Richardson extrapolation (error :math:`O(m^{-2})`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq
from scipy.signal import lfilter
from scipy.stats import chi2, ncx2

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_finite, check_positive
from ssme_detect.detect.base import Alarm, SequentialDetector, check_sample
from ssme_detect.detect.gaussian import cholesky_factor

__all__ = ["MEWMA", "mewma_arl0", "mewma_threshold_for_arl0"]


def _smoothing(lam: Any) -> float:
    lam = check_finite("lam", lam)
    if not 0.0 < lam <= 1.0:
        raise ConfigError(f"lam must be in (0, 1]; got {describe(lam)}")
    return lam


def _chain_arl0(h: float, lam: float, p: int, m: int) -> float:
    r2 = h * lam / (2.0 - lam)
    g = 2.0 * math.sqrt(r2) / (2 * m - 1)
    centres = np.arange(m) * g
    edges = (np.arange(m) + 0.5) * g  # upper edge of each cell
    nc = ((1.0 - lam) * centres / lam) ** 2
    cdf = ncx2.cdf((edges[None, :] / lam) ** 2, p, np.maximum(nc[:, None], 1e-300))
    trans = np.diff(np.concatenate([np.zeros((m, 1)), cdf], axis=1), axis=1)
    return float(np.linalg.solve(np.eye(m) - trans, np.ones(m))[0])


def mewma_arl0(h: float, lam: float, p: int, *, cells: int = 80) -> float:
    """In-control (zero-state) average run length of the MEWMA, in samples (module notes)."""
    h = check_positive("h", h)
    lam = _smoothing(lam)
    if isinstance(p, bool) or not isinstance(p, int) or p < 1:
        raise ConfigError(f"p must be an integer >= 1; got {describe(p)}")
    if isinstance(cells, bool) or not isinstance(cells, int) or cells < 4:
        raise ConfigError(f"cells must be an integer >= 4; got {describe(cells)}")
    if lam == 1.0:  # no memory: the chi-square test, geometric run length
        return 1.0 / float(chi2.sf(h, p))
    coarse = _chain_arl0(h, lam, p, cells)
    fine = _chain_arl0(h, lam, p, 2 * cells)
    return (4.0 * fine - coarse) / 3.0


def mewma_threshold_for_arl0(arl0: float, lam: float, p: int) -> float:
    """The threshold :math:`h` on :math:`T^2` whose in-control ARL is ``arl0`` samples."""
    target = check_positive("arl0", arl0)
    if target <= 1.0:
        raise ConfigError(f"arl0 must exceed 1 sample; got {describe(arl0)}")
    lam = _smoothing(lam)

    def f(h: float) -> float:
        return math.log(mewma_arl0(h, lam, p)) - math.log(target)

    lo, hi = 1e-3, float(p) + 1.0
    while f(hi) < 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > 1e6:  # pragma: no cover - the ARL grows without bound in h
            raise ConfigError(f"arl0: no threshold reaches {describe(arl0)} samples")
    return float(brentq(f, lo, hi, xtol=1e-8))


class MEWMA(SequentialDetector):
    """Multivariate EWMA of the whitened residual (module notes).

    Parameters
    ----------
    cov
        Fault-free residual covariance ``(dim, dim)``.
    lam
        Smoothing constant :math:`\\lambda` in (0, 1]; 0.1-0.2 for shifts of about one
        standard deviation.
    h
        Threshold on :math:`T^2`.
    restart
        Restart (:math:`W = 0`) after an alarm.
    """

    name = "mewma"

    def __init__(self, cov: np.ndarray, lam: float, h: float, *, restart: bool = True) -> None:
        chol = cholesky_factor(cov)
        super().__init__(dim=chol.shape[0], restart=restart)
        self.lam = _smoothing(lam)
        self.h = check_positive("h", h)
        self.cov = np.array(chol @ chol.T)
        self._linv = np.linalg.inv(chol)
        self._scale = (2.0 - self.lam) / self.lam

    @classmethod
    def from_arl0(cls, cov: np.ndarray, lam: float, arl0: float, *, restart: bool = True) -> MEWMA:
        """MEWMA whose mean time to false alarm is ``arl0`` samples (i.i.d. Gaussian residuals)."""
        dim = cholesky_factor(cov).shape[0]
        return cls(cov, lam, mewma_threshold_for_arl0(arl0, lam, dim), restart=restart)

    # -- the recursion ---------------------------------------------------------------
    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        return {"w": np.zeros((n_streams, self.dim)), "stat": np.zeros(n_streams)}

    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        w = self.lam * (r @ self._linv.T) + (1.0 - self.lam) * state["w"]
        stat = self._scale * np.sum(w * w, axis=1)
        return {"w": w, "stat": stat}, stat, stat > self.h

    def _alarm_info(self, state: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        return {"lam": self.lam}

    def _free_block(
        self, state: dict[str, np.ndarray], arr: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """The recursion over a block without restarts: the EWMA is a first-order filter,
        so :func:`scipy.signal.lfilter` runs it on every channel of every stream at once."""
        a = 1.0 - self.lam
        z = arr @ self._linv.T
        w, _ = lfilter([self.lam], [1.0, -a], z, axis=1, zi=(a * state["w"])[:, None, :])
        stat = self._scale * np.sum(w * w, axis=2)
        alarm = stat > self.h
        skipped = np.zeros(stat.shape, dtype=bool)
        return {"w": w[:, -1].copy(), "stat": stat[:, -1].copy()}, stat, alarm, skipped

    def _run_block(
        self, state: dict[str, np.ndarray], arr: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """Blocks through :meth:`_free_block`, restarted after alarms
        (:meth:`~ssme_detect.detect.base.SequentialDetector._restarting_run`); a block with
        a missing sample takes the per-sample path (the statistic holds over a gap)."""
        if arr.shape[1] == 0:
            return (
                state,
                np.empty(arr.shape[:2]),
                np.zeros(arr.shape[:2], bool),
                np.zeros(arr.shape[:2], bool),
            )
        if np.isnan(arr).any():
            return super()._run_block(state, arr)
        if not self.restart:
            return self._free_block(state, arr)
        return self._restarting_run(state, arr, self._free_block)

    def update(self, r: np.ndarray | float) -> Alarm | None:
        """One sample: the recursion without batch set-up (the same step as :meth:`run`)."""
        arr = check_sample(r, self.dim).reshape(1, -1)
        if np.any(np.isinf(arr)):
            raise DataError("residuals must not be infinite (NaN marks a missing sample)")
        if self._state is None:
            self._state = self._initial_state(1)
        self._state, stat, alarm, _ = self._advance(self._state, arr)
        k = self._k
        self._k += 1
        if alarm[0]:
            return Alarm(k, float(stat[0]), self.name, {"lam": self.lam})
        return None
