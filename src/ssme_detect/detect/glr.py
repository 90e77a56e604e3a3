r"""Generalized likelihood ratio test for a jump of unknown magnitude (Willsky & Jones 1976).

Before the fault the residuals are :math:`r_j \sim N(0, S)`; after a fault of unknown
size :math:`\nu \in \mathbb{R}^q` at an unknown onset :math:`\theta` they are
:math:`r_j = G(j - \theta)\,\nu + \text{noise}`, with the *signature* :math:`G(i)`
(``p x q``): a step in the residual mean (:math:`G(i) = G`, constant) or a dynamic one
propagated through the identified model. For every candidate onset in the window
:math:`k - M < \theta \le k` (Basseville & Nikiforov, sec. 7.2):

.. math::
    d = \sum_{j=\theta}^{k} G(j-\theta)^\top S^{-1} r_j,\qquad
    C = \sum_{j=\theta}^{k} G(j-\theta)^\top S^{-1} G(j-\theta),\qquad
    \ell(k;\theta) = d^\top C^{-1} d = 2\ln\Lambda,

and the statistic is :math:`\max_\theta \ell(k;\theta)`, with an alarm when it reaches
:math:`\varepsilon`. The maximising onset estimates :math:`\theta`, and
:math:`\hat\nu = C^{-1} d` the magnitude with Cramér-Rao covariance :math:`C^{-1}`.
For a fixed onset :math:`\ell` is :math:`\chi^2_q` without a fault; the maximum over the
window is larger, so :math:`\varepsilon` is calibrated by simulation.

Estimates taken at the alarm itself are biased by selection (the alarm fires when the
noise happens to push the statistic up): :meth:`GLR.estimate` takes them a fixed number
of samples after it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import norm

from .._validate import check_positive
from ..errors import ConfigError, DataError, describe
from .base import SequentialDetector
from .gaussian import cholesky_factor, whiten

__all__ = ["GLR", "GLREstimate"]


@dataclass(frozen=True)
class GLREstimate:
    """Onset and magnitude of a detected jump, with the Cramér-Rao covariance."""

    onset: int
    magnitude: np.ndarray
    covariance: np.ndarray
    statistic: float

    def interval(self, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
        """Per-component interval :math:`\\hat\\nu \\pm z\\,\\sqrt{\\mathrm{diag}\\,C^{-1}}`."""
        z = norm.ppf(0.5 + level / 2.0)
        half = z * np.sqrt(np.diag(self.covariance))
        return self.magnitude - half, self.magnitude + half


class GLR(SequentialDetector):
    """Windowed GLR for a jump with known signature and unknown magnitude.

    Parameters
    ----------
    cov
        Fault-free residual covariance ``(p, p)``.
    threshold
        Alarm threshold :math:`\\varepsilon` on :math:`2\\ln\\Lambda`.
    window
        Number of candidate onsets :math:`M`.
    signature
        ``None`` for a step in the mean of every channel (:math:`G = I_p`); a ``(p, q)``
        matrix for a step in given directions; or ``(M, p, q)`` for a dynamic signature
        :math:`G(0), \\dots, G(M-1)` (e.g. propagated through the identified model).
    """

    name = "glr"

    def __init__(
        self,
        cov: np.ndarray,
        threshold: float,
        *,
        window: int = 50,
        signature: np.ndarray | None = None,
        restart: bool = True,
    ) -> None:
        chol = cholesky_factor(cov)
        p = chol.shape[0]
        super().__init__(dim=p, restart=restart)
        self.threshold = check_positive("threshold", threshold)
        if not isinstance(window, int) or window < 1:
            raise ConfigError(f"window must be an integer >= 1; got {window!r}")
        self.window = window
        g = np.eye(p) if signature is None else np.asarray(signature, dtype=np.float64)
        if g.ndim == 2:
            g = np.broadcast_to(g, (window, *g.shape)).copy()
        if g.ndim != 3 or g.shape[0] != window or g.shape[1] != p:
            raise ConfigError(
                f"signature must be (p={p}, q) or (window={window}, p={p}, q); got {describe(g)}"
            )
        self.q = g.shape[2]
        self._chol = chol
        # whitened signatures W_i = L^-1 G_i, and C_n = sum_{i<n} W_i' W_i for n = 1..M
        self._w = np.stack([whiten(g[i].T, chol).T for i in range(window)])
        c = np.cumsum(np.einsum("ipq,ipr->iqr", self._w, self._w), axis=0)
        try:
            self._c_inv = np.linalg.inv(c)  # small q x q, once, from well-posed C_n
        except np.linalg.LinAlgError:
            raise ConfigError("the signature makes C singular: it is not detectable") from None
        if np.any(np.linalg.eigvalsh(c[0]) <= 0):
            raise ConfigError("the signature's first sample must excite every component")

    # -- core ------------------------------------------------------------------------------
    def _scan(self, z: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For buffers ``z`` (R, M, p) of whitened residuals (oldest first) holding ``count``
        valid samples: best statistic, its window length and its d vector."""
        n_runs = z.shape[0]
        m = self.window
        best = np.full(n_runs, -np.inf)
        best_n = np.ones(n_runs, dtype=int)
        best_d = np.zeros((n_runs, self.q))
        for n in range(1, m + 1):
            seg = z[:, m - n :, :]  # the last n samples, aligned with W_0 .. W_{n-1}
            d = np.einsum("rip,ipq->rq", seg, self._w[:n])
            stat = np.einsum("rq,qs,rs->r", d, self._c_inv[n - 1], d)
            ok = (n <= count) & (stat > best)
            best = np.where(ok, stat, best)
            best_n = np.where(ok, n, best_n)
            best_d = np.where(ok[:, None], d, best_d)
        return np.maximum(best, 0.0), best_n, best_d

    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        return {
            "z": np.zeros((n_streams, self.window, self.dim)),
            "count": np.zeros(n_streams),
            "stat": np.zeros(n_streams),
            "n": np.ones(n_streams),
        }

    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        z = np.concatenate([state["z"][:, 1:], whiten(r, self._chol)[:, None, :]], axis=1)
        count = np.minimum(state["count"] + 1, self.window)
        stat, n, _ = self._scan(z, count)
        return (
            {"z": z, "count": count, "stat": stat, "n": n.astype(float)},
            stat,
            stat >= self.threshold,
        )

    def _alarm_info(self, state: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        return {"note": "use GLR.estimate for onset and magnitude (at-alarm values are biased)"}

    # -- estimation ------------------------------------------------------------------------
    def estimate(self, r: np.ndarray, end: int, *, guard: int = 0) -> GLREstimate:
        """Onset and magnitude from the window ending at sample ``end`` of record ``r``.

        Call it a fixed number of samples after the alarm (``end = alarm + delay``) to
        avoid the selection bias of at-alarm estimates. ``r`` is ``(n_samples, p)``.

        The Cramér-Rao covariance :math:`C^{-1}` assumes the onset is known. With the
        onset estimated, samples near it may predate the fault and bias the magnitude;
        ``guard`` leaves out the first ``guard`` samples after the estimated onset (the
        signature still aligned to it), so that the magnitude rests on samples that
        follow the fault with high probability and its interval keeps its coverage.
        """
        arr = np.asarray(r, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise DataError(f"r must have shape (n_samples, {self.dim}); got {describe(r)}")
        if not 0 <= end < arr.shape[0]:
            raise DataError(f"end must index a sample of r (0..{arr.shape[0] - 1}); got {end}")
        start = max(0, end - self.window + 1)
        seg = arr[start : end + 1]
        if not np.all(np.isfinite(seg)):
            seg = np.where(np.isfinite(seg), seg, 0.0)  # dropouts contribute nothing
        z = np.zeros((1, self.window, self.dim))
        z[0, self.window - seg.shape[0] :] = whiten(seg, self._chol)
        stat, n, d = self._scan(z, np.array([seg.shape[0]]))
        n_win = int(n[0])
        onset = end - n_win + 1
        if guard < 0:
            raise ConfigError(f"guard must be >= 0; got {guard}")
        if guard == 0:
            cov = self._c_inv[n_win - 1]
            return GLREstimate(onset, cov @ d[0], cov, float(stat[0]))
        if guard >= n_win:
            raise DataError(
                f"guard={guard} leaves no sample between the estimated onset ({onset}) and "
                f"end ({end}); estimate later or use a smaller guard"
            )
        zz = z[0, self.window - n_win + guard :]  # samples onset+guard .. end
        w = self._w[guard:n_win]
        dd = np.einsum("ip,ipq->q", zz, w)
        cc = np.einsum("ipq,ipr->qr", w, w)
        cov = np.linalg.inv(cc)
        return GLREstimate(onset, cov @ dd, cov, float(stat[0]))
