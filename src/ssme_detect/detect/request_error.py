r"""The model's error in the transients, predicted from the request's recent moves.

A quasilinear model fitted at operating points errs most while the operating point moves,
and to first order its error then is a linear response to the moves themselves: a lag or
a gain it has slightly wrong shows as a residual proportional to the request's recent
rates. :class:`RequestErrorModel` fits that response on fault-free runs, as a finite
impulse response from the schedule's rates to the residual,

.. math::  \hat e_k = b + \sum_{j=0}^{L-1} B_j\,\dot s_{k-j},
           \qquad \dot s_k = \frac{s_k - s_{k-1}}{\Delta t},
           \qquad L = \mathrm{round}(\text{memory\_s}/\Delta t),

(:math:`\dot s_k = 0` before the record starts, so a run that begins held starts at
rest), by ridge least squares on the standardised regressors,

.. math::  \min_{b,B}\ \sum_k \lVert e_k - \hat e_k \rVert^2
           + \lambda \sum_j \lVert B_j D_j \rVert_F^2,
           \qquad \lambda = \text{ridge}\cdot n,

with :math:`D_j` the regressors' standard deviations and :math:`n` the fitted samples;
the intercept is not penalised. The prediction reads the request alone, which a fault
does not move (open loop, or closed loop around a request the controller is given), so
subtracting it removes the model's share of the residual and leaves a fault's share
whole: the fault signatures are unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_positive, real_array

__all__ = ["RequestErrorModel"]


class RequestErrorModel:
    """Finite impulse response from the schedule's rates to the residual (module notes).

    Parameters
    ----------
    memory_s
        Length :math:`L\\,\\Delta t` of the response [s].
    ridge
        :math:`\\lambda / n`, the penalty per fitted sample on the standardised taps.

    Attributes
    ----------
    coef_
        ``(1 + L c, p)``: the intercept, then the taps of lag 0, 1, ... (``c`` schedule
        variables each), after :meth:`fit`.
    dt_
        The sample interval the taps were fitted at [s].
    """

    def __init__(self, memory_s: float = 2.0, *, ridge: float = 1e-3) -> None:
        self.memory_s = check_positive("memory_s", memory_s)
        self.ridge = check_positive("ridge", ridge)

    def _regressors(self, sched: np.ndarray, dt: float) -> np.ndarray:
        s = real_array("sched", sched, error=DataError)
        if s.ndim not in (2, 3) or s.shape[-2] == 0 or not np.all(np.isfinite(s)):
            raise DataError(
                f"sched must be a finite (N, c) or (R, N, c) array; got {describe(sched)}"
            )
        lags = max(1, round(self.memory_s / dt))
        rate = np.diff(s, axis=-2, prepend=s[..., :1, :]) / dt
        n = s.shape[-2]
        cols = [np.ones((*s.shape[:-1], 1))]
        for j in range(lags):
            shifted = np.zeros_like(rate)
            shifted[..., j:, :] = rate[..., : n - j, :]
            cols.append(shifted)
        return np.concatenate(cols, axis=-1)

    def fit(
        self, residuals: Sequence[np.ndarray], scheds: Sequence[np.ndarray], dt: float
    ) -> RequestErrorModel:
        """Fit on fault-free ``residuals`` ``[(R, N, p), ...]`` and their ``scheds``
        ``[(R, N, c) or (N, c), ...]`` (NaN samples of a residual are left out)."""
        step = check_positive("dt", dt)
        if len(residuals) != len(scheds) or not residuals:
            raise ConfigError(
                f"fit needs one schedule per residual and at least one; got "
                f"{len(residuals)} residuals and {len(scheds)} schedules"
            )
        xs, ys = [], []
        for i, (r, sc) in enumerate(zip(residuals, scheds, strict=True)):
            res = real_array(f"residuals[{i}]", r, error=DataError)
            x = self._regressors(sc, step)
            if res.ndim != 3 or res.shape[1] != x.shape[-2]:
                raise DataError(
                    f"residuals[{i}] must be (R, N, p) with the N = {x.shape[-2]} samples of "
                    f"its schedule; got {describe(r)}"
                )
            if x.ndim == 3 and x.shape[0] not in (1, res.shape[0]):
                raise DataError(
                    f"scheds[{i}] must be (N, c), (1, N, c) or one schedule per run of "
                    f"residuals[{i}] ({res.shape[0]}); got {describe(sc)}"
                )
            x = np.broadcast_to(x, (*res.shape[:2], x.shape[-1]))
            ok = np.all(np.isfinite(res), axis=-1)
            xs.append(x[ok])
            ys.append(res[ok])
        x_all, y_all = np.concatenate(xs), np.concatenate(ys)
        if x_all.shape[0] <= x_all.shape[1]:
            raise DataError(
                f"fit needs more finite samples than its {x_all.shape[1]} regressors; got "
                f"{x_all.shape[0]}"
            )
        scale = x_all.std(axis=0)
        scale[scale == 0.0] = 1.0
        scale[0] = 1.0
        z = x_all / scale
        penalty = self.ridge * x_all.shape[0] * np.eye(z.shape[1])
        penalty[0, 0] = 0.0
        self.coef_ = np.linalg.solve(z.T @ z + penalty, z.T @ y_all) / scale[:, None]
        self.dt_ = step
        return self

    def predict(self, sched: np.ndarray, dt: float) -> np.ndarray:
        """:math:`\\hat e_k` ``(..., N, p)`` for the schedule ``(..., N, c)``."""
        if not hasattr(self, "coef_"):
            raise ConfigError("RequestErrorModel must be fitted before predict (call fit)")
        step = check_positive("dt", dt)
        if not np.isclose(step, self.dt_, rtol=1e-9, atol=0.0):
            raise DataError(f"dt must be the fitted {self.dt_:g} s; got {step:g}")
        x = self._regressors(sched, step)
        if x.shape[-1] != self.coef_.shape[0]:
            n_vars = (self.coef_.shape[0] - 1) // max(1, round(self.memory_s / step))
            raise DataError(f"sched must have {n_vars} variables; got {describe(sched)}")
        return x @ self.coef_
