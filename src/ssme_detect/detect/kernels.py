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

__all__ = ["CUSUM_KIND", "SPRT_KIND", "llr_block"]

CUSUM_KIND = 0
SPRT_KIND = 1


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
            if kind == 0:
                a = max(0.0, a + sp)
                if two_sided:
                    b = max(0.0, b + s_neg[i, k])
            else:
                a = a + sp
                if two_sided:
                    b = b + s_neg[i, k]
            cur = max(a, b) if two_sided else a
            fired = cur >= upper
            alarm[i, k] = fired
            stat[i, k] = cur
            if kind == 1:
                if a <= lower:
                    a = 0.0
                if two_sided and b <= lower:
                    b = 0.0
            if fired and restart:
                a = 0.0
                b = 0.0
        state[i, 0] = a
        state[i, 1] = b
        last[i] = cur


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
