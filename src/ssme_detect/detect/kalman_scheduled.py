r"""Kalman innovations of a scheduled (linked) model, gains from filterpy, batched over runs.

The filter is the state-space model of eq. (12) with a measurement correction. With the
model's matrices of the step from :math:`n` to :math:`n+1` taken at the schedule
:math:`r_n` (as in :mod:`ssme_detect.residuals.generators`), the prediction of sample :math:`n`
uses those of :math:`r_{n-1}`:

.. math::
    \gamma(n) &= y(n) - y_0(r_{n-1}) - C_{n-1}\,\hat x^-(n), \qquad
    \hat x^+(n) = \hat x^-(n) + K_n\,\gamma(n), \\
    \hat x^-(n+1) &= F_n\,\hat x^+(n) + B_n\,[u(n) - u_0(r_n)]
                  + L_n\,[y_0(r_{n-1}) - y_0(r_n)], \qquad F_n = A_0 + L_n C_{n-1},

with :math:`K_n = P^-_n C_{n-1}^\top S_n^{-1}`, :math:`S_n = C_{n-1} P^-_n C_{n-1}^\top + R`,
:math:`P^-_{n+1} = F_n P^+_n F_n^\top + Q`. With :math:`K = 0` the innovations are
exactly :math:`\delta y_2`. The covariances and gains do not depend on the data, only
on the schedule, so ``filterpy.kalman.KalmanFilter`` computes them once per distinct
schedule (setting :math:`F, H` at every step) and the data of every run sharing that
schedule pass through the same gains at once. The result equals running filterpy on
each run (``tests/detect/test_kalman_scheduled.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.detect.gaussian import cholesky_factor
from ssme_detect.residuals.generators import ScheduledModel

__all__ = ["KalmanGains", "ScheduledInnovations", "ScheduledKalman"]


@dataclass(frozen=True, eq=False)
class KalmanGains:
    """Gains ``(N, n, p)`` and innovation covariances ``(N, p, p)`` along one schedule."""

    gain: np.ndarray
    covariance: np.ndarray


class ScheduledKalman:
    """Kalman-filter innovations of a scheduled model (see the module notes).

    Parameters
    ----------
    model
        A :class:`~ssme_detect.ident.linked.LinkedModel` or an
        :class:`~ssme_detect.ident.alpha.AlphaModel`.
    q, r
        Process and measurement noise covariances: scalars mean multiples of
        :math:`I`, a vector for ``r`` its diagonal.
    """

    def __init__(self, model: ScheduledModel, q: np.ndarray | float, r: np.ndarray | float) -> None:
        if not isinstance(model, ScheduledModel):
            raise ConfigError(
                f"model must be a LinkedModel or AlphaModel; got {type(model).__name__}"
            )
        self.model = model
        n, p = model.n_states, model.n_outputs
        qq = np.asarray(q, dtype=np.float64)
        rr = np.asarray(r, dtype=np.float64)
        self.q = qq * np.eye(n) if qq.ndim == 0 else qq
        self.r = rr * np.eye(p) if rr.ndim == 0 else (np.diag(rr) if rr.ndim == 1 else rr)
        if self.q.shape != (n, n) or self.r.shape != (p, p):
            raise ConfigError(
                f"q must be ({n}, {n}) and r ({p}, {p}); got {describe(q)} and {describe(r)}"
            )
        cholesky_factor(self.q, "q")
        cholesky_factor(self.r, "r")

    # -- matrices along a schedule ----------------------------------------------------
    def _matrices(self, sched: np.ndarray | None, n_samples: int) -> tuple[np.ndarray, ...]:
        mats = self.model.scheduled(sched if self.model.needs_schedule else None)
        n, p, m = self.model.n_states, self.model.n_outputs, self.model.n_inputs
        lead = (n_samples,)
        gain = np.broadcast_to(mats.gain, (*lead, n, p))
        b = np.broadcast_to(mats.b, (*lead, n, m))
        c = np.broadcast_to(mats.c, (*lead, p, n))
        y0 = np.broadcast_to(mats.y0, (*lead, p))
        u0 = np.broadcast_to(mats.u0, (*lead, m))
        c_prev = np.concatenate([c[:1], c[:-1]])  # C_{n-1}, with C_{-1} = C_0
        y0_prev = np.concatenate([y0[:1], y0[:-1]])
        f = mats.a0 + gain @ c_prev  # F_n = A_0 + L_n C_{n-1}
        return f, b, gain, c_prev, y0, y0_prev, u0

    def gains(self, sched: np.ndarray | None, n_samples: int | None = None) -> KalmanGains:
        """Gains and innovation covariances along schedule ``sched`` ``(N, n_schedule)``.

        Computed by ``filterpy.kalman.KalmanFilter`` with :math:`F, H` set at each step.
        For a model without a schedule give ``sched=None`` and ``n_samples``.
        """
        from filterpy.kalman import KalmanFilter

        ns = self._length(sched, n_samples)
        f, _, _, c_prev, *_ = self._matrices(sched, ns)
        n, p = self.model.n_states, self.model.n_outputs
        kf = KalmanFilter(dim_x=n, dim_z=p)
        kf.Q = self.q
        kf.R = self.r
        kf.x = np.zeros((n, 1))
        kf.P = self.q.copy()
        gain = np.empty((ns, n, p))
        cov = np.empty((ns, p, p))
        zero = np.zeros((p, 1))
        for k in range(ns):
            kf.H = np.array(c_prev[k])
            kf.update(zero)
            gain[k] = kf.K
            cov[k] = kf.S
            kf.F = np.array(f[k])
            kf.predict()
        return KalmanGains(gain, cov)

    def _length(self, sched: np.ndarray | None, n_samples: int | None) -> int:
        if sched is not None:
            s = np.asarray(sched, dtype=np.float64)
            if s.ndim != 2 or not np.all(np.isfinite(s)):
                raise DataError(
                    f"sched must be a finite (n_samples, n_schedule) array; got {describe(sched)}"
                )
            return int(s.shape[0])
        if self.model.needs_schedule:
            raise DataError("sched (the schedule) is required for a linked model; got None")
        if not isinstance(n_samples, int) or n_samples < 1:
            raise ConfigError(f"n_samples must be an integer >= 1; got {describe(n_samples)}")
        return n_samples

    # -- innovations ----------------------------------------------------------------------
    def run(
        self, u: np.ndarray, y: np.ndarray, r: np.ndarray | None = None
    ) -> ScheduledInnovations:
        """Innovations of records ``u`` ``(R, N, m)``, ``y`` ``(R, N, p)``.

        ``r`` is the schedule ``(R, N, n_schedule)``, or ``(1, N, n_schedule)`` for one
        schedule shared by every run (linked models). Runs with identical schedules share
        one filterpy pass for their gains.
        """
        uu, yy, rr = self._check(u, y, r)
        n_runs, ns = uu.shape[:2]
        if rr is None:
            keys = np.zeros(n_runs, dtype=np.intp)
            scheds: list[np.ndarray | None] = [None]
        elif rr.shape[0] == 1:
            keys = np.zeros(n_runs, dtype=np.intp)
            scheds = [rr[0]]
        else:
            seen: dict[bytes, int] = {}
            keys = np.empty(n_runs, dtype=np.intp)
            scheds = []
            for i in range(n_runs):
                key = np.ascontiguousarray(rr[i]).tobytes()
                if key not in seen:
                    seen[key] = len(scheds)
                    scheds.append(rr[i])
                keys[i] = seen[key]
        gam = np.empty_like(yy)
        covs = np.empty((len(scheds), ns, self.model.n_outputs, self.model.n_outputs))
        for g, sched in enumerate(scheds):
            sel = np.nonzero(keys == g)[0]
            kg = self.gains(sched, ns)
            covs[g] = kg.covariance
            gam[sel] = self._filter(uu[sel], yy[sel], sched, kg.gain)
        return ScheduledInnovations(gam, covs, keys)

    def _filter(
        self, u: np.ndarray, y: np.ndarray, sched: np.ndarray | None, k_gain: np.ndarray
    ) -> np.ndarray:
        ns = u.shape[1]
        f, b, ell, c_prev, y0, y0_prev, u0 = self._matrices(sched, ns)
        x = np.zeros((u.shape[0], self.model.n_states))
        out = np.empty_like(y)
        for k in range(ns):
            g = y[:, k] - y0_prev[k] - x @ c_prev[k].T
            out[:, k] = g
            x = (x + g @ k_gain[k].T) @ f[k].T
            x += (u[:, k] - u0[k]) @ b[k].T + (y0_prev[k] - y0[k]) @ ell[k].T
        return out

    def _check(
        self, u: np.ndarray, y: np.ndarray, r: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        m, p = self.model.n_inputs, self.model.n_outputs
        uu = np.asarray(u, dtype=np.float64)
        yy = np.asarray(y, dtype=np.float64)
        if uu.ndim == 2:
            uu, yy = uu[None], yy[None]
            r = None if r is None else np.asarray(r, dtype=np.float64)[None]
        if uu.ndim != 3 or uu.shape[2] != m or yy.shape != (*uu.shape[:2], p):
            raise DataError(
                f"u must be (n_runs, n_samples, {m}) and y (n_runs, n_samples, {p}); got "
                f"{describe(u)} and {describe(y)}"
            )
        if not (np.all(np.isfinite(uu)) and np.all(np.isfinite(yy))):
            raise DataError("u and y must be finite (no NaN or inf)")
        if not self.model.needs_schedule:
            return uu, yy, None
        if r is None:
            raise DataError("r (the schedule) is required for a linked model; got None")
        rr = np.asarray(r, dtype=np.float64)
        if rr.ndim != 3 or rr.shape[0] not in (1, uu.shape[0]) or rr.shape[1] != uu.shape[1]:
            raise DataError(
                f"r must be (n_runs or 1, {uu.shape[1]}, n_schedule) to match u; got {describe(r)}"
            )
        return uu, yy, rr


@dataclass(frozen=True, eq=False)
class ScheduledInnovations:
    """Innovations ``(R, N, p)``; covariances ``(G, N, p, p)`` of the ``G`` distinct
    schedules, and the schedule ``group`` ``(R,)`` of each run."""

    innovations: np.ndarray
    covariance: np.ndarray
    group: np.ndarray

    def steady_covariance(self) -> np.ndarray:
        """The innovation covariance at the end of the records, averaged over schedules."""
        return np.asarray(self.covariance[:, -1].mean(axis=0))
