"""The protocol every detector follows: streaming ``update`` and batch ``run``.

A detector consumes residual samples ``r_k`` (a vector of ``dim`` channels) and keeps a
statistic per stream. :meth:`SequentialDetector.update` takes one sample and returns an
:class:`Alarm` or None; :meth:`SequentialDetector.run` takes whole records
``(n_samples, dim)`` or ``(n_runs, n_samples, dim)`` and returns a
:class:`DetectionResult`. Both call the detector's one step function on the state
arrays of all streams at once, so processing a record in chunks gives exactly the batch
result.

Missing samples (NaN in any channel, a sensor dropout) are *skipped and flagged*: the
statistic holds its value, no alarm can fire on that sample, and the sample is marked
in ``DetectionResult.skipped``.

After an alarm a monitoring detector *restarts* (its statistic returns to the initial
value), so a long fault-free record yields a sequence of false alarms whose rate can be
counted; ``restart=False`` keeps the statistic running instead.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssme_detect.core.errors import DataError, describe
from ssme_detect.core.validate import real_array

__all__ = ["Alarm", "DetectionResult", "SequentialDetector"]


def check_sample(r: Any, dim: int) -> np.ndarray:
    """One sample of ``dim`` channels as a float array ``(dim,)``; DataError otherwise.

    A number is a sample of a one-channel detector; anything else must have shape
    ``(dim,)`` exactly (a ``(2, 2)`` array is not a sample of four channels).
    """
    one = real_array("a sample", r, error=DataError)
    if one.ndim > 1 or one.size != dim:
        raise DataError(
            f"a sample must be {'a number or ' if dim == 1 else ''}an array of shape "
            f"({dim},); got {describe(r)}"
        )
    return one.reshape(-1)


@dataclass(frozen=True)
class Alarm:
    """One alarm of a streaming detector.

    Attributes
    ----------
    index
        Sample index since the last :meth:`~SequentialDetector.reset` (0-based).
    statistic
        Value of the decision statistic that crossed the threshold.
    detector
        Name of the detector.
    info
        Detector-specific detail (e.g. which side of a two-sided test fired).
    """

    index: int
    statistic: float
    detector: str
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class DetectionResult:
    """Batch output, time-first like the residuals.

    Attributes
    ----------
    statistic
        ``(n_runs, n_samples)`` decision statistic after each sample.
    alarm
        ``(n_runs, n_samples)`` True where an alarm fired.
    skipped
        ``(n_runs, n_samples)`` True where the sample was missing (NaN) and skipped.
    """

    statistic: np.ndarray
    alarm: np.ndarray
    skipped: np.ndarray

    @property
    def first_alarm(self) -> np.ndarray:
        """Index of each run's first alarm, or -1 where none fired."""
        any_ = self.alarm.any(axis=1)
        first = np.argmax(self.alarm, axis=1)
        return np.where(any_, first, -1)

    @property
    def n_alarms(self) -> np.ndarray:
        """Number of alarms in each run."""
        return self.alarm.sum(axis=1)


class SequentialDetector(ABC):
    """Base class: subclasses define the state, its initial value and one step.

    Subclasses implement :meth:`_initial_state` and :meth:`_step`; everything else
    (validation, NaN handling, restarts, streaming and batch drivers) lives here.
    """

    name: str = "detector"
    #: True for detectors without memory: every sample is tested on its own, so a batch
    #: is one call of the step function on all samples at once.
    memoryless: bool = False

    def __init__(self, *, dim: int, restart: bool = True) -> None:
        self.dim = int(dim)
        self.restart = bool(restart)
        self._state: dict[str, np.ndarray] | None = None
        self._k = 0

    # -- to implement ----------------------------------------------------------------
    @abstractmethod
    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        """State arrays for ``n_streams`` streams at the start (and after a restart)."""

    @abstractmethod
    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """Advance all streams by one sample ``r`` ``(n_streams, dim)``.

        Returns the new state, the statistic ``(n_streams,)`` and the alarm flags.
        """

    def _alarm_info(self, state: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        """Detail for an alarm of stream ``i`` (override to add more)."""
        return {}

    # -- shared machinery ------------------------------------------------------------
    def _advance(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        missing = np.isnan(r).any(axis=1)
        any_missing = bool(missing.any())
        r_safe = np.where(missing[:, None], 0.0, r) if any_missing else r
        new, stat, alarm = self._step(state, r_safe)
        if any_missing:
            for key, val in new.items():
                keep = missing.reshape((-1,) + (1,) * (val.ndim - 1))
                new[key] = np.where(keep, state[key], val)
            stat = np.where(missing, self._statistic(state), stat)
            alarm = alarm & ~missing
        if self.restart and alarm.any():
            fresh = self._initial_state(r.shape[0])
            for key, val in new.items():
                mask = alarm.reshape((-1,) + (1,) * (val.ndim - 1))
                new[key] = np.where(mask, fresh[key], val)
        return new, stat, alarm, missing

    def _statistic(self, state: dict[str, np.ndarray]) -> np.ndarray:
        """Current statistic of each stream (used to hold it over skipped samples)."""
        return state["stat"]

    def _check(self, r: np.ndarray) -> tuple[np.ndarray, bool]:
        arr = real_array("residuals", r, error=DataError)
        single = arr.ndim <= 2
        if arr.ndim == 1:
            arr = arr[:, None] if self.dim == 1 else arr[None, :]
        if arr.ndim == 2:
            arr = arr[None]
        if arr.ndim != 3 or arr.shape[2] != self.dim:
            raise DataError(
                f"residuals must have shape (n_samples, {self.dim}) or (n_runs, n_samples, "
                f"{self.dim}); got {describe(r)}"
            )
        if np.any(np.isinf(arr)):
            raise DataError("residuals must not be infinite (NaN marks a missing sample)")
        return arr, single

    def reset(self) -> None:
        """Forget everything: the next :meth:`update` starts a new stream."""
        self._state = None
        self._k = 0

    def update(self, r: np.ndarray | float) -> Alarm | None:
        """Process one sample (``dim`` values); return an :class:`Alarm` if one fires."""
        arr = check_sample(r, self.dim).reshape(1, -1)
        if np.any(np.isinf(arr)):
            raise DataError("residuals must not be infinite (NaN marks a missing sample)")
        if self._state is None:
            self._state = self._initial_state(1)
        before = self._state
        self._state, stat, alarm, _ = self._run_block(self._state, arr[:, None, :])
        k = self._k
        self._k += 1
        if alarm[0, 0]:
            return Alarm(k, float(stat[0, 0]), self.name, self._alarm_info(before, 0))
        return None

    def new_state(self, n_streams: int) -> dict[str, np.ndarray]:
        """State arrays of ``n_streams`` new streams, for :meth:`step_streams`."""
        return self._initial_state(int(n_streams))

    def step_streams(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """One sample ``r (n_streams, dim)`` of streams whose state the caller keeps.

        Returns the new state, the statistic, the alarm flags and the skipped flags
        ``(n_streams,)`` of this sample. It is the step :meth:`update` and :meth:`run`
        share (missing samples skipped, restarts after alarms), so a monitor that keeps
        the rows of many streams and steps any subset of them gets the batch result for
        each; :meth:`alarm_info` gives the detail of an alarm from the state before it.
        """
        arr = np.asarray(r, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise DataError(f"r must have shape (n_streams, {self.dim}); got {describe(r)}")
        new, stat, alarm, skipped = self._run_block(state, arr[:, None, :])
        return new, stat[:, 0], alarm[:, 0], skipped[:, 0]

    def alarm_info(self, state: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        """Detail of an alarm of stream ``i`` from the state before the alarming sample."""
        return self._alarm_info(state, i)

    def _run_block(
        self, state: dict[str, np.ndarray], arr: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """Advance every stream over a block ``(n_streams, n_samples, dim)``.

        The default steps through time with :meth:`_step`; detectors with a compiled
        recursion override this one method, which both :meth:`update` and :meth:`run`
        call, so streaming and batch still share one implementation.
        """
        n_runs, n_samples, _ = arr.shape
        stat = np.empty((n_runs, n_samples))
        alarm = np.zeros((n_runs, n_samples), dtype=bool)
        skipped = np.zeros((n_runs, n_samples), dtype=bool)
        for k in range(n_samples):
            state, stat[:, k], alarm[:, k], skipped[:, k] = self._advance(state, arr[:, k])
        return state, stat, alarm, skipped

    def _restarting_run(
        self,
        state: dict[str, np.ndarray],
        arr: np.ndarray,
        block: Callable[
            [dict[str, np.ndarray], np.ndarray],
            tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray],
        ],
        chunk: int = 256,
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_run_block` with restarts, from a fast ``block`` that never restarts.

        ``block`` advances every stream over a block without restarting after alarms. Chunks
        of ``chunk`` samples go through it for all streams at once; a stream that alarms in
        a chunk is re-run from the sample after its alarm with a fresh state, as often as it
        alarms, so the cost of an alarm is at most one chunk and the result is that of the
        per-sample recursion with restarts.
        """
        n_runs, n, _ = arr.shape
        stat = np.empty((n_runs, n))
        alarm = np.zeros((n_runs, n), dtype=bool)
        skipped = np.zeros((n_runs, n), dtype=bool)
        cur = {k: np.array(v, copy=True) for k, v in state.items()}
        for c0 in range(0, n, chunk):
            c1 = min(c0 + chunk, n)
            new, s, a, sk = block(cur, arr[:, c0:c1])
            stat[:, c0:c1], alarm[:, c0:c1], skipped[:, c0:c1] = s, a, sk
            hit = a.any(axis=1)
            for key in cur:
                cur[key][~hit] = new[key][~hit]
            for i in np.flatnonzero(hit):
                j = c0 + int(np.argmax(a[i]))
                final = self._initial_state(1)
                while j + 1 < c1:
                    alarm[i, j + 1 : c1] = False
                    st1, s1, a1, sk1 = block(self._initial_state(1), arr[i : i + 1, j + 1 : c1])
                    stat[i, j + 1 : c1], alarm[i, j + 1 : c1] = s1[0], a1[0]
                    skipped[i, j + 1 : c1] = sk1[0]
                    if not a1[0].any():
                        final = st1
                        break
                    j = j + 1 + int(np.argmax(a1[0]))
                    final = self._initial_state(1)
                for key in cur:
                    cur[key][i] = final[key][0]
        return cur, stat, alarm, skipped

    def run(self, r: np.ndarray, *, carry: bool = False) -> DetectionResult:
        """Run on whole records ``(n_samples, dim)`` or ``(n_runs, n_samples, dim)``.

        With ``carry=False`` every run starts fresh and the streaming state is neither
        used nor changed. With ``carry=True`` the runs continue from the detector's
        state and leave it where they end, so a long record can be processed in chunks
        (the result equals one call on the whole record; sample indices restart at 0
        in each chunk's result).
        """
        arr, _ = self._check(r)
        n_runs, n_samples, _ = arr.shape
        if self.memoryless:
            flat = arr.reshape(n_runs * n_samples, self.dim)
            _, st, al, sk = self._advance(self._initial_state(flat.shape[0]), flat)
            if carry:
                self._k += n_samples
            return DetectionResult(
                st.reshape(n_runs, n_samples),
                al.reshape(n_runs, n_samples),
                sk.reshape(n_runs, n_samples),
            )
        if carry and self._state is not None:
            if self._state["stat"].shape[0] != n_runs:
                raise DataError(
                    f"carry=True continues {self._state['stat'].shape[0]} streams; got "
                    f"{n_runs} runs (call reset() to start over)"
                )
            state = self._state
        else:
            state = self._initial_state(n_runs)
        state, stat, alarm, skipped = self._run_block(state, arr)
        if carry:
            self._state = state
            self._k += n_samples
        return DetectionResult(stat, alarm, skipped)
