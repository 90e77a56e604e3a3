"""The answer: fitted candidates, the verdict and its ties, and the correction it implies.

:func:`explains` is the open-set test (does a fit leave only noise?) and :func:`decide` the
verdict (the best candidate that explains the gap, "unexplained", or "ambiguous"), both as
:mod:`~ssme_detect.gap.attribution`'s notes say.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ssme_detect.gap.candidate import Candidate, Simulator, predict
from ssme_detect.gap.evidence import vuong_z

__all__ = ["NO_GAP_Z", "Attribution", "Fit", "decide", "explains"]

#: A held-out gap within this many noise standard deviations of zero is no gap.
NO_GAP_Z = 3.0


@dataclass(frozen=True)
class Fit:
    """One fitted candidate."""

    effect: str
    channel: str
    params: dict[str, float]
    evidence: float
    heldout_nrmse_before: float
    heldout_nrmse_after: float
    shrink_ratio: float
    significant: bool
    leftover: float = float("nan")
    leftover_z: float = float("nan")
    leftover_cal: float = float("nan")
    leftover_z_cal: float = float("nan")
    adequate: bool = True
    structure_z: float = float("nan")
    clip_levels: tuple[float, float] | None = None  # a saturation's (low, high), in units

    def to_dict(self) -> dict[str, Any]:
        """Plain form (the ``ranking`` entries of ``ssme-detect gap``)."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class Attribution:
    """The ranking, the verdict, and what could not be tested."""

    ranking: list[Fit]
    verdict: str
    verdict_channel: str | None
    tied: list[dict[str, str]]
    untested: list[dict[str, str]] = field(default_factory=list)
    pair: dict[str, Any] | None = None
    correction: tuple[tuple[Candidate, float], ...] = field(default=(), repr=False)
    scores: dict[tuple[str, str], np.ndarray] = field(default_factory=dict, repr=False)
    tie: float = 2.0

    def without(self, effect: str) -> tuple[str, str | None, list[dict[str, str]]]:
        """The decision had ``effect`` not been in the library (leave-one-effect-out:
        the other candidates' fits do not depend on the library)."""
        rest = [f for f in self.ranking if f.effect != effect]
        return decide(rest, tie=self.tie, scores=self.scores)

    def corrected(
        self, u: np.ndarray, y_sim: np.ndarray, dt: float, simulate: Simulator | None = None
    ) -> np.ndarray:
        """The simulator's outputs with the answer's effects added (the verdict's and its
        pair's, or the best tied candidate's; unchanged when the answer is
        "unexplained")."""
        if not self.correction:
            return np.asarray(y_sim, dtype=np.float64).copy()
        *fixed, (c, theta) = self.correction
        return predict(c, theta, u, y_sim, dt, simulate, fixed)


def explains(
    allowed: float,
    left: tuple[float, float],
    left_cal: tuple[float, float],
    held_gap: bool,
    max_leftover: float,
    z_max: float,
    structure: float = float("nan"),
) -> bool:
    """Whether a fit leaving ``left`` = (fraction, z) of the held-out gap and ``left_cal``
    of the calibration runs' explains the gap, for an ``allowed`` fraction (see the module
    notes): 0, an exact form, must leave the runs within the noise, and its leftover
    white (``structure``, :func:`~ssme_detect.gap.structure.structure_z`, at most
    ``z_max`` where known); where the noise is unknown (z NaN) it is judged by
    ``max_leftover`` like the others."""

    def quiet(z: float) -> bool:
        return bool(np.isfinite(z) and z <= z_max)

    if allowed == 0.0:
        if np.isfinite(left[1]) and np.isfinite(left_cal[1]):
            white = not np.isfinite(structure) or structure <= z_max
            within = (quiet(left[1]) and quiet(left_cal[1])) if held_gap else quiet(left_cal[1])
            return within and white
        allowed = max_leftover
    return (left[0] <= allowed or quiet(left[1])) if held_gap else left_cal[0] <= allowed


def decide(
    fits: Sequence[Fit],
    *,
    tie: float = 2.0,
    scores: Mapping[tuple[str, str], np.ndarray] | None = None,
    z_tie: float = 1.96,
) -> tuple[str, str | None, list[dict[str, str]]]:
    """Verdict, its channel, and the tied candidates, from fitted candidates: the best
    one that is significant and explains the gap (``adequate``), ``"unexplained"`` when
    none is, ``"ambiguous"`` when another such one is not told from the best: its
    evidence within ``tie``, or (given the samples' ``scores``) Vuong's test not
    rejecting equal fit at 5 %
    (:func:`vuong_z` within ``z_tie``). See the module notes."""
    sig = sorted((f for f in fits if f.significant and f.adequate), key=lambda f: -f.evidence)
    if not sig:
        return "unexplained", None, []
    best = sig[0]

    def same(f: Fit) -> bool:
        if best.evidence - f.evidence <= tie:
            return True
        if scores is None:
            return False
        a, b = scores.get((f.effect, f.channel)), scores.get((best.effect, best.channel))
        return a is not None and b is not None and abs(vuong_z(a, b)) < z_tie

    tied = [f for f in sig[1:] if same(f)]
    if tied:
        return (
            "ambiguous",
            None,
            [{"effect": f.effect, "channel": f.channel} for f in [best, *tied]],
        )
    return best.effect, best.channel, []
