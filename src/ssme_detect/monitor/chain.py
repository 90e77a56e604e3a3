r"""What a monitor runs, and the same chain over whole records.

A :class:`Chain` is a residual generator (the deadbeat filter of eqs. 7-8 or the
state-space model of eqs. 9-10, on any identified or linked model), a calibrated
detector on its residual, an optional window diagnoser
(:class:`~ssme_detect.monitor.windows.WindowDiagnoser`), the names of the channels a
sample carries and the sample interval. For each sample :math:`n`:

.. math::
    \delta y(n) = y(n) - \hat y(n) \quad\text{(eq. 11 or 12)}, \qquad
    \text{alarm}(n) = \text{detector}(\delta y(0..n)),

then the episode an alarm opens (:mod:`~ssme_detect.monitor.episodes`). Missing values
are held (an output with ``output_fill`` if the chain has one) and their residual is NaN,
which the detectors skip; the first ``startup`` residuals of a stream are NaN too (the
deadbeat filter's :math:`\mu` samples of start-up).

:meth:`Chain.batch` is the batch pipeline: the generator's and the detector's ``run`` on
the whole record, then the same episodes. A monitor fed the record sample by sample gives
exactly its residuals, alarms and diagnoses (``tests/monitor``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.intake import hold_gaps
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.monitor.episodes import Episode, Episodes
from ssme_detect.monitor.windows import Window, WindowDiagnoser
from ssme_detect.residuals.generators import ResidualGenerator

__all__ = ["Chain", "ChainResult", "Episode"]


@dataclass(frozen=True, eq=False)
class ChainResult:
    """The batch pipeline's output for one record.

    Attributes
    ----------
    residual
        ``(n, p)``; NaN where a sample was missing and over the start-up.
    statistic, alarm
        ``(n,)`` the detector's statistic and alarm flags.
    episodes
        Every episode, in order (the last one "pending" if its window did not complete).
    """

    residual: np.ndarray
    statistic: np.ndarray
    alarm: np.ndarray
    episodes: tuple[Episode, ...]

    @property
    def first_alarm(self) -> int:
        """The first alarm's sample, -1 without one."""
        hits = np.flatnonzero(self.alarm)
        return int(hits[0]) if hits.size else -1


@dataclass(frozen=True, eq=False)
class Chain:
    """A residual generator, a detector and a diagnoser, with their channels.

    Attributes
    ----------
    generator
        :class:`~ssme_detect.residuals.StateVariableFilter` or
        :class:`~ssme_detect.residuals.StateSpaceModel` of the model.
    detector
        The calibrated detector on the residual (restarting after alarms to monitor).
    inputs, outputs
        Column names of the model's inputs and outputs, in its order.
    dt
        Sample interval [s].
    schedule
        Column names of the scheduling variables (a linked model), or empty.
    schedule_of
        Or a function of the sample times ``(n,) -> (n, q)`` (a known request profile).
    diagnoser
        Diagnoses the window an alarm selects (None: alarms only).
    startup
        Residuals left NaN at the start of a stream.
    output_fill
        ``(p,)`` outputs used where one is missing (None: the last value is held).
    fingerprint
        Identifies the files behind the chain; a checkpoint resumes only on the same one.
    """

    generator: ResidualGenerator
    detector: SequentialDetector
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    dt: float
    schedule: tuple[str, ...] = ()
    schedule_of: Callable[[np.ndarray], np.ndarray] | None = None
    diagnoser: WindowDiagnoser | None = None
    startup: int = 0
    output_fill: np.ndarray | None = None
    fingerprint: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.generator, ResidualGenerator):
            raise ConfigError(
                f"generator must be a ResidualGenerator; got {describe(self.generator)}"
            )
        if not isinstance(self.detector, SequentialDetector):
            raise ConfigError(
                f"detector must be a SequentialDetector; got {describe(self.detector)}"
            )
        model = self.generator.model
        if len(self.inputs) != model.n_inputs or len(self.outputs) != model.n_outputs:
            raise ConfigError(
                f"inputs and outputs must name the model's {model.n_inputs} inputs and "
                f"{model.n_outputs} outputs; got {list(self.inputs)} and {list(self.outputs)}"
            )
        if self.detector.dim != model.n_outputs:
            raise ConfigError(
                f"detector must read the {model.n_outputs} residual channels; it reads "
                f"{self.detector.dim}"
            )
        if not (isinstance(self.dt, int | float) and self.dt > 0):
            raise ConfigError(f"dt must be a number > 0; got {describe(self.dt)}")
        if model.needs_schedule and not self.schedule and self.schedule_of is None:
            raise ConfigError("the model is scheduled: give the schedule's columns or schedule_of")
        if self.schedule and self.schedule_of is not None:
            raise ConfigError("give the schedule's columns or schedule_of, not both")
        names = [*self.inputs, *self.outputs, *self.schedule]
        if len(set(names)) != len(names):
            raise ConfigError(f"channel names must be distinct; got {names}")
        if self.diagnoser is not None and not isinstance(self.diagnoser, WindowDiagnoser):
            raise ConfigError(
                f"diagnoser must be a WindowDiagnoser; got {describe(self.diagnoser)}"
            )

    @property
    def n_schedule(self) -> int:
        """Number of scheduling variables a sample carries or the profile gives."""
        if self.schedule:
            return len(self.schedule)
        if self.schedule_of is not None:
            return int(np.atleast_2d(self.schedule_of(np.zeros(1))).shape[1])
        return 0

    def key(self) -> str:
        """The chain's identity for checkpoints: the fingerprint and the channel names."""
        text = repr((self.fingerprint, self.inputs, self.outputs, self.schedule, self.dt))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def episodes(self, origin: int = 0) -> Episodes:
        """A fresh episode tracker for a stream starting at sample ``origin``."""
        d = self.diagnoser
        if d is None:
            return Episodes(0, 0, 0, origin)
        return Episodes(d.length, d.lead, d.delay, origin)

    def diagnose(self, ep: Episode, window: Window) -> dict[str, Any]:
        """The diagnoser's answer with the episode's samples (plain JSON)."""
        if self.diagnoser is None:  # pragma: no cover - Episodes never asks then
            raise ConfigError("this chain has no diagnoser")
        out = dict(self.diagnoser.diagnose(window))
        out.setdefault("label", "unknown")
        return out

    # -- the batch pipeline -------------------------------------------------------------
    def batch(
        self,
        t_s: np.ndarray,
        u: np.ndarray,
        y: np.ndarray,
        schedule: np.ndarray | None = None,
    ) -> ChainResult:
        """The chain over one whole record (module docstring).

        ``t_s (n,)``, ``u (n, m)``, ``y (n, p)`` and, with schedule columns,
        ``schedule (n, q)``; NaN marks a missing value (the first sample must have all).
        """
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        n = t.size
        uu = _table("u", u, n, len(self.inputs))
        yy = _table("y", y, n, len(self.outputs))
        if self.schedule:
            ss = _table("schedule", schedule, n, len(self.schedule))
        elif self.schedule_of is not None:
            ss = np.atleast_2d(np.asarray(self.schedule_of(t), dtype=np.float64)).reshape(n, -1)
        else:
            ss = np.zeros((n, 0))
        missing = np.isnan(uu).any(axis=1) | np.isnan(yy).any(axis=1) | np.isnan(ss).any(axis=1)
        if n and missing[0]:
            raise DataError("the record's first sample must hold every input, output and schedule")
        uu, ss = _hold(uu), _hold(ss)
        yy = _hold(yy) if self.output_fill is None else np.where(np.isnan(yy), self.output_fill, yy)
        res = self.generator.run(uu, yy, ss if ss.shape[1] else None).residual.copy()
        res[missing] = np.nan
        res[: self.startup] = np.nan
        det = self.detector.run(res)
        stat, alarm = det.statistic[0], det.alarm[0]
        track = self.episodes()
        onset = self._onset_of(res) if self.diagnoser is not None else None

        def window(ep: Episode) -> dict[str, Any]:
            s = slice(ep.start, ep.start + track.length)
            w = Window(t[s], uu[s], yy[s], ss[s], res[s], ep.alarm, ep.onset, ep.start, self.dt)
            return self.diagnose(ep, w)

        for k in range(n):
            if alarm[k] or track.open is not None:
                track.advance(k, bool(alarm[k]), onset or _none, window)
        if n:
            track.finish(n - 1, onset or _none)
        return ChainResult(res, stat, alarm, tuple(track.closed))

    def _onset_of(self, res: np.ndarray) -> Callable[[int], int]:
        if self.diagnoser is None:  # pragma: no cover - batch() asks only with one
            return _none
        d: WindowDiagnoser = self.diagnoser

        def onset(end: int) -> int:
            first = max(0, end - d.reach + 1)
            return first + int(d.onset(res[first : end + 1], end - first))

        return onset


def _none(_k: int) -> int:  # pragma: no cover - an onset is never asked without a diagnoser
    return -1


def _table(name: str, value: Any, n: int, cols: int) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be a numeric array; got {describe(value)}") from None
    if cols == 0 and value is None:
        return np.zeros((n, 0))
    if a.ndim == 1 and cols == 1:
        a = a[:, None]
    if a.shape != (n, cols):
        raise DataError(f"{name} must have shape ({n}, {cols}); got {describe(value)}")
    if np.isinf(a).any():
        raise DataError(f"{name} must not be infinite (NaN marks a missing value)")
    return a


def _hold(a: np.ndarray) -> np.ndarray:
    """Every column held over its missing values (the first row is complete)."""
    if not np.isnan(a).any():
        return a
    return np.stack([hold_gaps(a[:, j]) for j in range(a.shape[1])], axis=1)
