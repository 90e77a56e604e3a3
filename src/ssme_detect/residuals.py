r"""Residual generators: the deadbeat state-variable filter and the state-space model.

Both run the alpha-canonical recursion (Duyar & Merrill, eqs. 4-10). With the deadbeat
gain :math:`L = KH` (so that :math:`A - LC = A_0` is nilpotent), the state-variable filter
of eq. (4) is

.. math::  x_f(n+1) = A_0\,x_f(n) + L\,\delta y(n) + B\,\delta u(n),

whose solution, by the nilpotency of :math:`A_0`, is the finite sum of eqs. (6)-(7),
:math:`x_f(n) = \sum_{i=1}^{\mu} A_0^{i-1}[L : B]\,[\delta y(n-i); \delta u(n-i)]` for
:math:`n \ge \mu`: the filter forgets its initial state after :math:`\mu` samples. The
state-space model of eqs. (9)-(10) is the same recursion fed with its own output
:math:`y_m` instead of the measurement, i.e. a free-running simulation driven by the
input (the valve *command*) alone. The residuals are eqs. (11)-(12):

.. math::  \delta y_1(n) = y(n) - C x_f(n), \qquad \delta y_2(n) = y(n) - C_m x_m(n).

Deviations are taken about the operating point: :math:`\delta y = y - y_0(r)`,
:math:`\delta u = u - u_0(r)`. For a linked (quasilinear) model the matrices and the
operating point are those of the schedule :math:`r(n)` (the requested Pc and MR) in
force over the step from :math:`n` to :math:`n+1`:

.. math::
    x(n+1) &= A_0\,x(n) + L(r_n)\,[f(n) - y_0(r_n)] + B(r_n)\,[u(n) - u_0(r_n)] \\
    \hat y(n+1) &= y_0(r_n) + C(r_n)\,x(n+1)

with :math:`f = y` for the filter and :math:`f = \hat y` for the model. The prediction
starts at :math:`\hat y(0) = y_0(r_0)`, :math:`x(0) = 0`.

Arrays are time-first: ``(n_samples, channels)`` for one run, ``(n_runs, n_samples,
channels)`` for a batch. :meth:`ResidualGenerator.run` processes whole records;
:meth:`ResidualGenerator.update` one sample at a time. Both call the same step
function, so running a record in chunks gives exactly the batch result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .errors import ConfigError, DataError, describe
from .ident.schedule import ScheduledMatrices

__all__ = [
    "ResidualGenerator",
    "ResidualResult",
    "ScheduledMatrices",
    "ScheduledModel",
    "StateSpaceModel",
    "StateVariableFilter",
]

_CHUNK = 4096  # samples per block of scheduled matrices in batch mode


@runtime_checkable
class ScheduledModel(Protocol):
    """What a residual generator needs of a model: its sizes and matrices at a schedule.

    An :class:`~ssme_detect.ident.alpha.AlphaModel` ignores the schedule; a
    :class:`~ssme_detect.ident.linked.LinkedModel` evaluates its regressions there.
    """

    @property
    def n_states(self) -> int: ...

    @property
    def n_outputs(self) -> int: ...

    @property
    def n_inputs(self) -> int: ...

    @property
    def needs_schedule(self) -> bool: ...

    def scheduled(self, r: np.ndarray | None) -> ScheduledMatrices:
        """Matrices at schedule values ``r`` of shape ``(..., n_schedule)`` (or None)."""
        ...


@dataclass(frozen=True)
class ResidualResult:
    """Predictions and residuals of a batch run (time-first, like the inputs)."""

    prediction: np.ndarray
    residual: np.ndarray
    state: np.ndarray


def _step(
    mats: ScheduledMatrices, x: np.ndarray, f: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One step for a batch of runs: ``x`` (R, n), ``f`` (R, p), ``u`` (R, m) -> (x', y')."""
    dy = f - mats.y0
    du = u - mats.u0
    x_next = (
        x @ mats.a0.T
        + np.einsum("...np,...p->...n", mats.gain, dy)
        + np.einsum("...nm,...m->...n", mats.b, du)
    )
    y_next = mats.y0 + np.einsum("...pn,...n->...p", mats.c, x_next)
    return x_next, y_next


def _take(mats: ScheduledMatrices, k: int | slice) -> ScheduledMatrices:
    """Matrices of time index ``k`` when they carry a time axis (axis 1), else as is."""

    def pick(a: np.ndarray, core: int) -> np.ndarray:
        return a[:, k] if a.ndim == core + 2 else a

    return ScheduledMatrices(
        mats.a0,
        pick(mats.gain, 2),
        pick(mats.b, 2),
        pick(mats.c, 2),
        pick(mats.y0, 1),
        pick(mats.u0, 1),
    )


class ResidualGenerator:
    """Common machinery of :class:`StateVariableFilter` and :class:`StateSpaceModel`.

    Parameters
    ----------
    model
        An :class:`~ssme_detect.ident.alpha.AlphaModel`, a
        :class:`~ssme_detect.ident.linked.LinkedModel` or anything with the
        :class:`ScheduledModel` interface.
    """

    feeds_measurement: bool = True

    def __init__(self, model: ScheduledModel) -> None:
        if not isinstance(model, ScheduledModel):
            raise ConfigError(
                f"model must provide scheduled matrices (an AlphaModel or LinkedModel); got "
                f"{type(model).__name__}"
            )
        self.model = model
        self._x: np.ndarray | None = None
        self._y_hat: np.ndarray | None = None

    # -- validation ---------------------------------------------------------------
    def _check(
        self, u: np.ndarray, y: np.ndarray, r: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, bool]:
        u = np.asarray(u, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        single = u.ndim == 2
        if single:
            u, y = u[None], y[None]
            r = None if r is None else np.asarray(r, dtype=np.float64)[None]
        m, p = self.model.n_inputs, self.model.n_outputs
        if u.ndim != 3 or u.shape[2] != m:
            raise DataError(
                f"u must have shape (n_samples, {m}) or (n_runs, n_samples, {m}); got {describe(u)}"
            )
        if y.shape != (*u.shape[:2], p):
            raise DataError(f"y must have shape {(*u.shape[:2], p)} to match u; got {describe(y)}")
        if self.model.needs_schedule:
            if r is None:
                raise DataError(
                    "r (the schedule, e.g. requested power and MR) is required "
                    "for a linked model; got None"
                )
            r = np.asarray(r, dtype=np.float64)
            if r.shape[:2] != u.shape[:2]:
                raise DataError(
                    f"r must have shape {(*u.shape[:2], 'n_schedule')} to match u; got "
                    f"{describe(r)}"
                )
        for name, a in (("u", u), ("y", y), ("r", r)):
            if a is not None and not np.all(np.isfinite(a)):
                raise DataError(f"{name} must be finite (no NaN or inf)")
        return u, y, r, single

    # -- batch ----------------------------------------------------------------------
    def run(self, u: np.ndarray, y: np.ndarray, r: np.ndarray | None = None) -> ResidualResult:
        """Predictions, residuals and states for whole records.

        Parameters
        ----------
        u
            Inputs (valve commands), ``(n_samples, m)`` or ``(n_runs, n_samples, m)``.
        y
            Measured outputs, same leading shape with ``p`` channels.
        r
            Schedule per sample (linked models), same leading shape.
        """
        u, y, r, single = self._check(u, y, r)
        n_runs, n_samples = u.shape[:2]
        n = self.model.n_states
        pred = np.empty_like(y)
        states = np.empty((n_runs, n_samples, n))
        x = np.zeros((n_runs, n))
        y_hat = self._initial_prediction(r, n_runs)
        for k0 in range(0, n_samples, _CHUNK):
            k1 = min(k0 + _CHUNK, n_samples)
            mats = self.model.scheduled(None if r is None else r[:, k0:k1])
            for k in range(k0, k1):
                pred[:, k] = y_hat
                states[:, k] = x
                f = y[:, k] if self.feeds_measurement else y_hat
                x, y_hat = _step(_take(mats, k - k0), x, f, u[:, k])
        res = ResidualResult(pred, y - pred, states)
        if single:
            return ResidualResult(res.prediction[0], res.residual[0], res.state[0])
        return res

    def _initial_prediction(self, r: np.ndarray | None, n_runs: int) -> np.ndarray:
        mats = self.model.scheduled(None if r is None else r[:, 0])
        return np.broadcast_to(mats.y0, (n_runs, self.model.n_outputs)).copy()

    # -- streaming --------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the state: the next :meth:`update` starts a new record."""
        self._x = None
        self._y_hat = None

    def update(
        self, u: np.ndarray, y: np.ndarray, r: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Process one sample; return ``(prediction, residual)`` of this sample.

        ``u`` ``(m,)``, ``y`` ``(p,)`` (or with a leading run axis), ``r`` the schedule.
        """
        u2 = np.atleast_2d(np.asarray(u, dtype=np.float64))
        y2 = np.atleast_2d(np.asarray(y, dtype=np.float64))
        r2 = None if r is None else np.atleast_2d(np.asarray(r, dtype=np.float64))
        uu, yy, rr, _ = self._check(u2[:, None], y2[:, None], None if r2 is None else r2[:, None])
        if self._x is None or self._y_hat is None:
            self._x = np.zeros((uu.shape[0], self.model.n_states))
            self._y_hat = self._initial_prediction(rr, uu.shape[0])
        y_hat = self._y_hat
        mats = self.model.scheduled(None if rr is None else rr[:, 0])
        f = yy[:, 0] if self.feeds_measurement else y_hat
        self._x, self._y_hat = _step(mats, self._x, f, uu[:, 0])
        squeeze = np.ndim(u) == 1
        res = yy[:, 0] - y_hat
        return (y_hat[0], res[0]) if squeeze else (y_hat, res)


class StateVariableFilter(ResidualGenerator):
    """Deadbeat state-variable filter, eqs. (7)-(8); residual :math:`\\delta y_1`, eq. (11)."""

    feeds_measurement = True


class StateSpaceModel(ResidualGenerator):
    """State-space model driven by the input alone, eqs. (9)-(10); residual
    :math:`\\delta y_2`, eq. (12)."""

    feeds_measurement = False
