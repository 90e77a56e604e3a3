r"""A bank of sequential detectors that watch the same residual for different faults.

One detector per hypothesis (e.g. a CUSUM for each valve's signature) runs on every
sample; the bank's statistic is the largest of theirs,

.. math::  g_k = \max_m g^{(m)}_k, \qquad \text{alarm when any member alarms},

and an alarm restarts every member (monitoring resumes from scratch, whichever
hypothesis fired). Members keep
their own thresholds; a bank built for a common threshold (``make(h)`` building every
member with ``h``) is calibrated as one detector by
:func:`~ssme_detect.detect.calibrate.calibrate_rate`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError
from ssme_detect.detect.base import SequentialDetector

__all__ = ["DetectorBank"]


class DetectorBank(SequentialDetector):
    """Several detectors on one residual; alarms on the first, restarts them all.

    Parameters
    ----------
    members
        The detectors (same residual dimension); their own ``restart`` settings are
        overridden by the bank's.
    names
        A name per member (reported with an alarm); ``member0``, ... by default.
    restart
        Restart every member after an alarm of any.
    """

    name = "bank"

    def __init__(
        self,
        members: Sequence[SequentialDetector],
        *,
        names: Sequence[str] | None = None,
        restart: bool = True,
    ) -> None:
        mem = list(members)
        if not mem or not all(isinstance(m, SequentialDetector) for m in mem):
            kinds = [type(m).__name__ for m in mem]
            raise ConfigError(f"members must be a non-empty list of detectors; got {kinds}")
        dims = {m.dim for m in mem}
        if len(dims) != 1:
            raise ConfigError(f"members must share one residual dimension; got {sorted(dims)}")
        labels = [f"member{i}" for i in range(len(mem))] if names is None else list(names)
        if len(labels) != len(mem):
            raise ConfigError(f"names must give one name per member ({len(mem)}); got {labels}")
        super().__init__(dim=mem[0].dim, restart=restart)
        for m in mem:
            m.restart = False  # the bank restarts them together
        self.members = mem
        self.names = tuple(labels)

    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        state: dict[str, np.ndarray] = {"stat": np.zeros(n_streams)}
        for i, m in enumerate(self.members):
            for key, val in m._initial_state(n_streams).items():
                state[f"{i}:{key}"] = val
        return state

    def _split(self, state: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
        pre = f"{i}:"
        return {k[len(pre) :]: v for k, v in state.items() if k.startswith(pre)}

    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        new: dict[str, np.ndarray] = {}
        stats = np.empty((len(self.members), r.shape[0]))
        alarms = np.empty((len(self.members), r.shape[0]), dtype=bool)
        for i, m in enumerate(self.members):
            sub, stats[i], alarms[i] = m._step(self._split(state, i), r)
            for key, val in sub.items():
                new[f"{i}:{key}"] = val
        stat = np.asarray(stats.max(axis=0))
        alarm = np.asarray(alarms.any(axis=0))
        new["stat"] = stat
        return new, stat, alarm

    def _free_block(
        self, state: dict[str, np.ndarray], arr: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """Every member over the block through its own fast path, none restarted."""
        new: dict[str, np.ndarray] = {}
        stats, alarms = [], []
        skipped = np.zeros(arr.shape[:2], dtype=bool)
        for i, m in enumerate(self.members):
            sub, s, a, sk = m._run_block(self._split(state, i), arr)
            stats.append(s)
            alarms.append(a)
            skipped |= sk
            for key, val in sub.items():
                new[f"{i}:{key}"] = val
        stat = np.max(np.stack(stats), axis=0)
        alarm = np.any(np.stack(alarms), axis=0)
        new["stat"] = stat[:, -1].copy() if stat.shape[1] else state["stat"]
        return new, stat, alarm, skipped

    def _run_block(
        self, state: dict[str, np.ndarray], arr: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """Members through their compiled blocks; after an alarm every member restarts
        (:meth:`~ssme_detect.detect.base.SequentialDetector._restarting_run`), so a bank
        costs about the sum of its members, not a per-sample Python loop."""
        if not self.restart:
            return self._free_block(state, arr)
        return self._restarting_run(state, arr, self._free_block)

    def _alarm_info(self, state: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        return {"members": list(self.names)}
