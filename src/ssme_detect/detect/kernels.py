"""Compiled recursions of the log-likelihood-ratio detectors (CUSUM and SPRT).

Both detectors reduce a residual sample to its log-likelihood ratio, which is an affine
function of the sample and is computed for a whole block at once (one matrix product);
only the recursion over time remains, and it runs here, compiled, for every stream.
The policy matches :class:`~ssme_detect.detect.base.SequentialDetector`: a NaN ratio
(a missing sample) leaves the state and the statistic unchanged and cannot alarm; an
alarm restarts the stream when ``restart`` is set.

``kind`` 0 is the CUSUM, :math:`g = \\max(0, g + s)`; ``kind`` 1 the repeated SPRT,
:math:`S = S + s`, restarted at 0 when it falls to the lower boundary. Column 0 of the
state is the side of :math:`+\\nu`, column 1 that of :math:`-\\nu` (used when
``two_sided``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ssme_detect.core.errors import DataError
from ssme_detect.detect.base import Alarm, check_sample

__all__ = ["CUSUM_KIND", "SPRT_KIND", "LLRRecursion", "llr_block", "llr_step", "llr_update"]

CUSUM_KIND = 0
SPRT_KIND = 1


@njit(cache=True)
def llr_step(
    a: float,
    b: float,
    sp: float,
    sn: float,
    kind: int,
    two_sided: bool,
    restart: bool,
    upper: float,
    lower: float,
) -> tuple[float, float, float, bool]:
    """One sample: the sides ``(a, b)`` after the ratios ``sp``/``sn``, statistic, alarm."""
    if kind == 0:
        a = max(0.0, a + sp)
        if two_sided:
            b = max(0.0, b + sn)
    else:
        a = a + sp
        if two_sided:
            b = b + sn
    cur = max(a, b) if two_sided else a
    fired = cur >= upper
    if kind == 1:
        if a <= lower:
            a = 0.0
        if two_sided and b <= lower:
            b = 0.0
    if fired and restart:
        a = 0.0
        b = 0.0
    return a, b, cur, fired


@njit(cache=True)
def llr_block(
    s_pos: np.ndarray,
    s_neg: np.ndarray,
    kind: int,
    two_sided: bool,
    restart: bool,
    upper: float,
    lower: float,
    state: np.ndarray,
    last: np.ndarray,
    stat: np.ndarray,
    alarm: np.ndarray,
    skipped: np.ndarray,
) -> None:
    """Run the recursion over a block.

    ``s_pos``/``s_neg`` ``(R, N)`` are the log-likelihood ratios of ``+nu``/``-nu``;
    ``state`` ``(R, 2)`` and ``last`` ``(R,)`` (the last statistic) carry across blocks;
    ``stat``, ``alarm``, ``skipped`` ``(R, N)`` receive the outputs.
    """
    n_runs, n_samples = s_pos.shape
    for i in range(n_runs):
        a = state[i, 0]
        b = state[i, 1]
        cur = last[i]
        for k in range(n_samples):
            sp = s_pos[i, k]
            if math.isnan(sp):
                stat[i, k] = cur
                alarm[i, k] = False
                skipped[i, k] = True
                continue
            skipped[i, k] = False
            a, b, now, fired = llr_step(
                a, b, sp, s_neg[i, k], kind, two_sided, restart, upper, lower
            )
            alarm[i, k] = fired
            stat[i, k] = now
            cur = 0.0 if fired and restart else now  # a restart holds the fresh statistic
        state[i, 0] = a
        state[i, 1] = b
        last[i] = cur


@njit(cache=True)
def llr_update(
    r: np.ndarray,
    w: np.ndarray,
    kl: float,
    kind: int,
    two_sided: bool,
    restart: bool,
    upper: float,
    lower: float,
    state: np.ndarray,
    last: np.ndarray,
    stat_out: np.ndarray,
) -> int:
    """One sample ``r`` ``(p,)`` of one stream, in place on ``state`` ``(2,)``/``last`` ``(1,)``;
    ``stat_out`` ``(1,)`` receives the statistic of this sample.

    Returns 1 on an alarm, 0 without, 2 for a skipped (NaN) sample and -1 for an
    infinite one (nothing changes then).
    """
    proj = 0.0
    for j in range(r.shape[0]):
        v = r[j]
        if math.isinf(v):
            return -1
        proj += v * w[j]
    if math.isnan(proj):
        return 2
    a, b, now, fired = llr_step(
        state[0], state[1], proj - kl, -proj - kl, kind, two_sided, restart, upper, lower
    )
    state[0] = a
    state[1] = b
    last[0] = 0.0 if fired and restart else now  # a restart holds the fresh statistic
    stat_out[0] = now
    return 1 if fired else 0


class LLRRecursion:
    """Mixin for detectors that are a recursion on the log-likelihood ratio.

    The host class (a :class:`~ssme_detect.detect.base.SequentialDetector`) sets
    ``_w``, ``_kl`` (the :class:`~ssme_detect.detect.gaussian.GaussianShift` weights and
    information), ``_kind``, ``_upper``, ``_lower``, ``two_sided`` and ``restart``; this
    mixin supplies the state and the block recursion (compiled, :func:`llr_block`).
    """

    _w: np.ndarray
    _kl: float
    _kind: int
    _upper: float
    _lower: float
    two_sided: bool
    restart: bool
    name: str
    _k: int
    _state: dict[str, np.ndarray] | None

    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        return {"sides": np.zeros((n_streams, 2)), "stat": np.zeros(n_streams)}

    def _run_block(
        self, state: dict[str, np.ndarray], arr: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        proj = arr @ self._w  # a missing sample (NaN) gives a NaN ratio
        s_pos = np.ascontiguousarray(proj - self._kl)
        s_neg = np.ascontiguousarray(-proj - self._kl)
        sides = state["sides"].copy()
        last = state["stat"].copy()
        stat = np.empty(s_pos.shape)
        alarm = np.empty(s_pos.shape, dtype=np.bool_)
        skipped = np.empty(s_pos.shape, dtype=np.bool_)
        llr_block(
            s_pos,
            s_neg,
            self._kind,
            self.two_sided,
            self.restart,
            self._upper,
            self._lower,
            sides,
            last,
            stat,
            alarm,
            skipped,
        )
        return {"sides": sides, "stat": last}, stat, alarm, skipped

    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        new, stat, alarm, _ = self._run_block(state, r[:, None, :])
        return new, stat[:, 0], alarm[:, 0]

    def update(self, r: np.ndarray | float) -> Alarm | None:
        """One sample of one stream, through the compiled step :func:`llr_update`."""
        arr = check_sample(r, self._w.shape[0])
        if self._state is None:
            self._state = self._initial_state(1)
        sides, last = self._state["sides"], self._state["stat"]
        now = np.empty(1)
        code = llr_update(
            arr.reshape(-1),
            self._w,
            self._kl,
            self._kind,
            self.two_sided,
            self.restart,
            self._upper,
            self._lower,
            sides[0],
            last,
            now,
        )
        if code < 0:
            raise DataError("residuals must not be infinite (NaN marks a missing sample)")
        k = self._k
        self._k += 1
        if code == 1:
            return Alarm(k, float(now[0]), self.name, {})
        return None
