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
input (the *command*; for the SSME the valve commands) alone. The residuals are eqs. (11)-(12):

.. math::  \delta y_1(n) = y(n) - C x_f(n), \qquad \delta y_2(n) = y(n) - C_m x_m(n).

Deviations are taken about the operating point: :math:`\delta y = y - y_0(r)`,
:math:`\delta u = u - u_0(r)`. For a linked (quasilinear) model the matrices and the
operating point are those of the schedule :math:`r(n)` (the scheduling variables; for the
SSME the requested Pc and MR) in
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

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.residuals.kernels import residual_block, stream_step
from ssme_detect.residuals.schedule import ScheduledMatrices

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


def _full(a: np.ndarray, lead: tuple[int, int], core: int) -> np.ndarray:
    """``a`` broadcast to ``lead + core shape``: the run and time axes of a block."""
    if a.ndim == core + 2:
        return a if a.shape[0] == lead[0] else np.broadcast_to(a, lead + a.shape[2:])
    if a.ndim == core + 1:  # a run axis but no time axis
        return np.broadcast_to(a[:, None], lead + a.shape[1:])
    return np.broadcast_to(a, lead + a.shape)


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
        self._mats: ScheduledMatrices | None = None
        self._mats_key: bytes | None = None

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
                    "schedule (the scheduling variables of each sample) is required "
                    "for a linked model; got None"
                )
            r = np.asarray(r, dtype=np.float64)
            shared = r.ndim == 3 and r.shape[0] == 1 and r.shape[1] == u.shape[1]
            if r.shape[:2] != u.shape[:2] and not shared:
                raise DataError(
                    f"schedule must have shape {(*u.shape[:2], 'n_schedule')} to match u (or a "
                    f"leading 1: one schedule for every run); got {describe(r)}"
                )
        for name, a in (("u", u), ("y", y), ("schedule", r)):
            if a is not None and not np.all(np.isfinite(a)):
                raise DataError(f"{name} must be finite (no NaN or inf)")
        return u, y, r, single

    # -- batch ----------------------------------------------------------------------
    def run(
        self,
        u: np.ndarray,
        y: np.ndarray,
        schedule: np.ndarray | None = None,
        *,
        r: np.ndarray | None = None,
    ) -> ResidualResult:
        """Predictions, residuals and states for whole records.

        Parameters
        ----------
        u
            Inputs (the commands; for the SSME the valve commands), ``(n_samples, m)`` or
            ``(n_runs, n_samples, m)``.
        y
            Measured outputs, same leading shape with ``p`` channels.
        schedule
            Scheduling variables per sample (linked models), same leading shape; ``(1,
            n_samples, n_schedule)`` shares one schedule among all runs (its matrices are
            then evaluated once).
        r
            The name of ``schedule`` before 0.3 (it goes in 0.4).
        """
        u, y, r, single = self._check(u, y, _schedule_arg(schedule, r))
        n_runs, n_samples = u.shape[:2]
        n = self.model.n_states
        pred = np.empty_like(y)
        states = np.empty((n_runs, n_samples, n))
        x = np.zeros((n_runs, n))
        y_hat = self._initial_prediction(r, n_runs)
        u = np.ascontiguousarray(u)
        y = np.ascontiguousarray(y)
        for k0 in range(0, n_samples, _CHUNK):
            k1 = min(k0 + _CHUNK, n_samples)
            mats = self.model.scheduled(None if r is None else r[:, k0:k1])
            lead = (n_runs, k1 - k0)
            residual_block(
                np.ascontiguousarray(mats.a0),
                _full(mats.gain, lead, 2),
                _full(mats.b, lead, 2),
                _full(mats.c, lead, 2),
                _full(mats.y0, lead, 1),
                _full(mats.u0, lead, 1),
                u[:, k0:k1],
                y[:, k0:k1],
                self.feeds_measurement,
                x,
                y_hat,
                pred[:, k0:k1],
                states[:, k0:k1],
            )
        _check_diverged(pred, type(self).__name__)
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
        self._mats = None
        self._mats_key = None

    def _matrices_at(self, r: np.ndarray | None) -> ScheduledMatrices:
        """Contiguous matrices at schedule ``r`` (one stream), reused while ``r`` holds."""
        if not self.model.needs_schedule:
            key = id(self.model).to_bytes(8, "little")
        else:
            if r is None:
                raise DataError(
                    "schedule (the scheduling variables of each sample) is required for "
                    "a linked model; got None"
                )
            key = id(self.model).to_bytes(8, "little") + r.tobytes()
        if self._mats_key != key or self._mats is None:
            m = self.model.scheduled(r if self.model.needs_schedule else None)
            self._mats = ScheduledMatrices(
                *(
                    np.ascontiguousarray(a, dtype=np.float64)
                    for a in (m.a0, m.gain, m.b, m.c, m.y0, m.u0)
                )
            )
            self._mats_key = key
        return self._mats

    def update(
        self,
        u: np.ndarray,
        y: np.ndarray,
        schedule: np.ndarray | None = None,
        *,
        r: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Process one sample; return ``(prediction, residual)`` of this sample.

        ``u`` ``(m,)``, ``y`` ``(p,)`` and the ``schedule`` ``(n_schedule,)`` for one
        stream; with a leading run axis (``(R, m)`` and so on) for several streams at once.
        ``r`` is the name of ``schedule`` before 0.3 (it goes in 0.4).
        """
        r = _schedule_arg(schedule, r)
        try:
            uu = np.asarray(u, dtype=np.float64)
            yy = np.asarray(y, dtype=np.float64)
        except (TypeError, ValueError):
            raise DataError(
                f"u and y must be numeric arrays; got u={describe(u)}, y={describe(y)}"
            ) from None
        if uu.ndim == 0:
            raise DataError(
                f"u must have shape ({self.model.n_inputs},) for one stream; got {describe(u)}"
            )
        if uu.ndim != 1:
            return self._update_streams(uu, yy, r)
        m, p = self.model.n_inputs, self.model.n_outputs
        if uu.shape[0] != m:
            raise DataError(f"u must have shape ({m},) for one stream; got {describe(u)}")
        if yy.shape != (p,):
            raise DataError(f"y must have shape ({p},) to match u; got {describe(y)}")
        rr = None
        if r is not None and self.model.needs_schedule:
            rr = np.asarray(r, dtype=np.float64)
            if rr.ndim != 1 or not np.all(np.isfinite(rr)):
                raise DataError(
                    f"schedule must be a finite vector for one stream; got {describe(r)}"
                )
        mats = self._matrices_at(rr)
        if self._x is None or self._y_hat is None:
            self._x = np.zeros((1, self.model.n_states))
            self._y_hat = mats.y0.reshape(1, p).copy()
        elif self._x.shape[0] != 1:
            raise DataError(
                f"this generator streams {self._x.shape[0]} runs; got one sample (call reset())"
            )
        pred = np.empty(p)
        res = np.empty(p)
        code = stream_step(
            mats.a0,
            mats.gain,
            mats.b,
            mats.c,
            mats.y0,
            mats.u0,
            uu,
            yy,
            self.feeds_measurement,
            self._x[0],
            self._y_hat[0],
            pred,
            res,
        )
        if code:
            name = "u" if code == 1 else "y"
            raise DataError(
                f"{name} must be finite (no NaN or inf); got {describe(u if code == 1 else y)}"
            )
        _check_diverged(pred[None, None], type(self).__name__)
        return pred, res

    def _update_streams(
        self, u: np.ndarray, y: np.ndarray, r: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`update` for a leading run axis: one block of one sample per stream."""
        n_runs = np.atleast_2d(u).shape[0]
        if self._x is None or self._y_hat is None:
            self._x, self._y_hat = self.initial_state(n_runs, r)
        elif self._x.shape[0] != n_runs:
            raise DataError(
                f"this generator streams {self._x.shape[0]} runs; got {n_runs} (call reset())"
            )
        return self.step(self._x, self._y_hat, u, y, r)

    def initial_state(
        self, n_streams: int, schedule: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        r"""State ``x (n_streams, n)`` and prediction ``y_hat (n_streams, p)`` of new records.

        :math:`x(0) = 0` and :math:`\hat y(0) = y_0(r_0)`, with ``schedule`` the first
        sample's scheduling variables ``(n_streams, n_schedule)`` of a linked model.
        """
        rr = None
        if self.model.needs_schedule:
            if schedule is None:
                raise DataError(
                    "schedule (the scheduling variables of each sample) is required for "
                    "a linked model; got None"
                )
            rr = np.atleast_2d(np.asarray(schedule, dtype=np.float64))[:, None]
        return np.zeros((int(n_streams), self.model.n_states)), self._initial_prediction(
            rr, int(n_streams)
        )

    def step(
        self,
        x: np.ndarray,
        y_hat: np.ndarray,
        u: np.ndarray,
        y: np.ndarray,
        schedule: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One sample of ``R`` independent streams whose state the caller keeps.

        ``x (R, n)`` and ``y_hat (R, p)`` (from :meth:`initial_state`) are advanced in
        place; ``u (R, m)``, ``y (R, p)``, ``schedule (R, n_schedule)``. Returns the
        prediction and the residual ``(R, p)`` of this sample. It is the recursion of
        :meth:`run` (the same compiled block), so a record stepped sample by sample
        gives the batch residual exactly; a monitor holding many streams gathers and
        scatters their rows around this call.
        """
        r2 = None if schedule is None else np.atleast_2d(np.asarray(schedule, dtype=np.float64))
        uu, yy, rr, _ = self._check(
            np.atleast_2d(u)[:, None],
            np.atleast_2d(y)[:, None],
            None if r2 is None else r2[:, None],
        )
        n_runs = uu.shape[0]
        if x.shape != (n_runs, self.model.n_states) or y_hat.shape != (n_runs, yy.shape[2]):
            raise DataError(
                f"x and y_hat must be ({n_runs}, {self.model.n_states}) and ({n_runs}, "
                f"{yy.shape[2]}) for {n_runs} streams; got {describe(x)} and {describe(y_hat)}"
            )
        mats = self.model.scheduled(None if rr is None else rr)
        lead = (n_runs, 1)
        pred = np.empty((n_runs, 1, self.model.n_outputs))
        states = np.empty((n_runs, 1, self.model.n_states))
        residual_block(
            np.ascontiguousarray(mats.a0),
            _full(mats.gain, lead, 2),
            _full(mats.b, lead, 2),
            _full(mats.c, lead, 2),
            _full(mats.y0, lead, 1),
            _full(mats.u0, lead, 1),
            np.ascontiguousarray(uu),
            np.ascontiguousarray(yy),
            self.feeds_measurement,
            x,
            y_hat,
            pred,
            states,
        )
        _check_diverged(pred, type(self).__name__)
        return pred[:, 0], yy[:, 0] - pred[:, 0]


def _schedule_arg(schedule: np.ndarray | None, r: np.ndarray | None) -> np.ndarray | None:
    """``schedule``, or the 0.2 keyword ``r`` with a DeprecationWarning (not both)."""
    if r is None:
        return schedule
    if schedule is not None:
        raise ConfigError("give schedule or its old name r, not both")
    import warnings

    warnings.warn(
        "the keyword r of run() and update() is now schedule (r goes in 0.4)",
        DeprecationWarning,
        stacklevel=3,
    )
    return r


def _check_diverged(pred: np.ndarray, who: str) -> None:
    """Refuse a prediction that is not finite: the inputs were, so the recursion diverged.

    ``pred`` is ``(n_runs, n_samples, p)``. A non-finite residual is never a sensor dropout
    (detectors skip NaN as one); it means the model is unstable (a spectral radius of
    :math:`A = A_0 + K H C` above 1 in free run) or the records far outside its range.
    """
    bad = ~np.isfinite(pred)
    if not bad.any():
        return
    runs, samples = np.nonzero(bad.any(axis=2))
    first = int(np.argmin(samples))
    where = f"sample {int(samples[first])}" + (
        f" of run {int(runs[first])}" if pred.shape[0] > 1 else ""
    )
    raise DataError(
        f"{who}: the prediction is not finite from {where} on although u and y are: the model "
        "diverges (an unstable model, spectral radius >= 1, run free over a long record). Check "
        "the model's stability (AlphaFit.spectral_radius) or refit it with "
        "fit_alpha(..., stability='constrain')"
    )


class StateVariableFilter(ResidualGenerator):
    """Deadbeat state-variable filter, eqs. (7)-(8); residual :math:`\\delta y_1`, eq. (11)."""

    feeds_measurement = True


class StateSpaceModel(ResidualGenerator):
    """State-space model driven by the input alone, eqs. (9)-(10); residual
    :math:`\\delta y_2`, eq. (12)."""

    feeds_measurement = False
