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

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import norm

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_memory, check_positive, real_array
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.detect.gaussian import cholesky_factor, whiten
from ssme_detect.detect.glr_kernel import glr_block, glr_scan

__all__ = ["GLR", "SINGULAR_RTOL", "GLREstimate"]

SINGULAR_RTOL = 1e-12
"""A window's :math:`C_n` is singular when its smallest eigenvalue is below this fraction of
its largest: :math:`C_n^{-1}` would then carry errors of order one (condition :math:`\\times`
machine epsilon)."""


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
        if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 1:
            raise ConfigError(f"window must be an integer >= 1; got {describe(window)}")
        window = int(window)
        self.window = window
        g: np.ndarray = np.eye(p) if signature is None else real_array("signature", signature)
        q = g.shape[-1] if g.ndim >= 2 else p
        # whitened signatures, their running products and one window of state per stream
        check_memory(8.0 * window * (2 * p * q + 3 * q * q + 2 * p), f"GLR window={window:,}")
        if not np.all(np.isfinite(g)):
            raise ConfigError("signature must be finite (no NaN or inf)")
        if g.ndim == 2:
            g = np.broadcast_to(g, (window, *g.shape)).copy()
        if g.ndim != 3 or g.shape[0] != window or g.shape[1] != p:
            raise ConfigError(
                f"signature must be (p={p}, q) or (window={window}, p={p}, q); got {describe(g)}"
            )
        self.q = g.shape[2]
        self._chol = chol
        self._linv = np.linalg.inv(chol)  # whitening z = L^-1 r as one matrix product
        self._is_step = bool(np.all(g == g[0]))
        # whitened signatures W_i = L^-1 G_i, and C_n = sum_{i<n} W_i' W_i for n = 1..M
        self._w = np.stack([whiten(g[i].T, chol).T for i in range(window)])
        c = np.cumsum(np.einsum("ipq,ipr->iqr", self._w, self._w), axis=0)
        # windows whose C_n is singular (a signature that starts at zero, e.g. an input
        # fault seen one sample late) carry no estimate: their C_n^-1 is set to 0, so their
        # statistic is 0 and the scan passes them over. Singular is judged per window, on
        # C_n's own eigenvalue ratio (not against the largest C of the window, which grows
        # with n): an ill-conditioned covariance (condition 1e8, say) must not drop the
        # short windows, nor push a step off its fast projection path.
        eig = np.linalg.eigvalsh(c)
        ok = eig.min(axis=1) > SINGULAR_RTOL * np.maximum(eig.max(axis=1), 1e-300)
        if not ok[-1]:
            raise ConfigError(
                "the signature makes C singular over the whole window: some fault component "
                "leaves no trace on the residuals (it is not detectable)"
            )
        self._c_inv = np.zeros_like(c)
        self._c_inv[ok] = np.linalg.inv(c[ok])
        if self._is_step and not ok[0]:  # pragma: no cover - a constant G with C_1 singular
            warnings.warn(
                "GLR: the step signature's first window is numerically singular, so the scan "
                "takes its general path (slower by about the window length)",
                RuntimeWarning,
                stacklevel=2,
            )
        self._is_step = self._is_step and bool(ok[0])
        self._first = int(np.argmax(ok))  # the shortest informative window is first + 1
        w0 = self._w[0]
        self._proj = (
            w0 @ np.linalg.inv(w0.T @ w0) @ w0.T if self._is_step else np.zeros((p, p))
        )  # P = W (W'W)^-1 W' (step case)

    # -- core ------------------------------------------------------------------------------
    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        return {
            "z": np.zeros((n_streams, self.window, self.dim)),
            "count": np.zeros(n_streams),
            "stat": np.zeros(n_streams),
            "n": np.ones(n_streams),
        }

    def _run_block(
        self, state: dict[str, np.ndarray], arr: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        zw = np.ascontiguousarray(arr @ self._linv.T)  # a NaN channel leaves a NaN in z
        new = {key: val.copy() for key, val in state.items()}
        shape = arr.shape[:2]
        stat = np.empty(shape)
        alarm = np.empty(shape, dtype=np.bool_)
        skipped = np.empty(shape, dtype=np.bool_)
        glr_block(
            zw,
            self._w,
            self._c_inv,
            self._proj,
            self._is_step,
            self.threshold,
            self.restart,
            new["z"],
            new["count"],
            new["stat"],
            new["n"],
            stat,
            alarm,
            skipped,
        )
        return new, stat, alarm, skipped

    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        new, stat, alarm, _ = self._run_block(state, r[:, None, :])
        return new, stat[:, 0], alarm[:, 0]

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

        Dropouts (NaN samples) in the window are left out of both the estimate and its
        covariance: they carry no information, so the interval widens accordingly.
        """
        arr = np.asarray(r, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise DataError(f"r must have shape (n_samples, {self.dim}); got {describe(r)}")
        if not 0 <= end < arr.shape[0]:
            raise DataError(f"end must index a sample of r (0..{arr.shape[0] - 1}); got {end}")
        if guard < 0:
            raise ConfigError(f"guard must be >= 0; got {guard}")
        start = max(0, end - self.window + 1)
        seg = arr[start : end + 1]
        valid: np.ndarray = np.asarray(np.isfinite(seg).all(axis=1))
        if not valid.all():
            return self._estimate_masked(seg, valid, end, guard)
        z = np.zeros((self.window, self.dim))
        z[self.window - seg.shape[0] :] = seg @ self._linv.T
        best, n_win = glr_scan(z, seg.shape[0], self._w, self._c_inv, self._proj, self._is_step)
        stat = float(best)
        d = np.einsum("ip,ipq->q", z[self.window - n_win :], self._w[:n_win])
        onset = end - n_win + 1
        if guard == 0:
            cov = self._c_inv[n_win - 1]
            return GLREstimate(onset, cov @ d, cov, stat)
        if guard >= n_win:
            raise DataError(
                f"guard={guard} leaves no sample between the estimated onset ({onset}) and "
                f"end ({end}); estimate later or use a smaller guard"
            )
        zz = z[self.window - n_win + guard :]  # samples onset+guard .. end
        w = self._w[guard:n_win]
        dd = np.einsum("ip,ipq->q", zz, w)
        cc = np.einsum("ipq,ipr->qr", w, w)
        cov = np.linalg.inv(cc)
        return GLREstimate(onset, cov @ dd, cov, stat)

    def _estimate_masked(
        self, seg: np.ndarray, valid: np.ndarray, end: int, guard: int
    ) -> GLREstimate:
        r""":meth:`estimate` for a window holding dropouts (NaN samples).

        A dropout carries no information: it leaves both sums out,
        :math:`d_n = \sum_{t \text{ valid}} W_t^\top z_t` and
        :math:`C_n = \sum_{t \text{ valid}} W_t^\top W_t` (``t`` counted from the
        candidate onset), so the magnitude and its Cramér-Rao covariance rest on the
        samples present. Candidate onsets whose :math:`C_n` is singular are skipped.
        """
        z = np.where(valid[:, None], seg, 0.0) @ self._linv.T
        k = seg.shape[0]
        best, best_n = -1.0, 0
        for n in range(1, k + 1):
            zz, ww, ok = z[k - n :], self._w[:n], valid[k - n :]
            c = np.einsum("ipq,ipr->qr", ww[ok], ww[ok])
            if not ok.any() or np.linalg.cond(c) > 1e12:
                continue
            d = np.einsum("ip,ipq->q", zz, ww)
            stat = float(d @ np.linalg.solve(c, d))
            if stat > best:
                best, best_n = stat, n
        if best_n == 0:
            raise DataError(
                f"the window ending at {end} holds no usable sample (all dropouts, or a "
                "signature that sees none of them)"
            )
        onset = end - best_n + 1
        if guard >= best_n:
            raise DataError(
                f"guard={guard} leaves no sample between the estimated onset ({onset}) and "
                f"end ({end}); estimate later or use a smaller guard"
            )
        zz = z[k - best_n + guard :]
        ww = self._w[guard:best_n]
        ok = valid[k - best_n + guard :]
        cc = np.einsum("ipq,ipr->qr", ww[ok], ww[ok])
        if not ok.any() or np.linalg.cond(cc) > 1e12:
            raise DataError(
                f"the samples after guard={guard} past the estimated onset ({onset}) are all "
                "dropouts: no magnitude can be estimated; estimate later"
            )
        cov = np.linalg.inv(cc)
        return GLREstimate(onset, cov @ np.einsum("ip,ipq->q", zz, ww), cov, best)
