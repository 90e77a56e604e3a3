"""Diagnosing the sim-to-real gap: where the mismatch lies, which effect causes it, how much.

:mod:`~ssme_detect.core.intake` (files, names, units, the model's grid, dropouts),
:mod:`~ssme_detect.core.units`, :mod:`~ssme_detect.gap.align` (time alignment by
cross-correlation), :mod:`~ssme_detect.gap.where` (per channel, segment, region,
frequency band; whiteness and cross-correlation), :mod:`~ssme_detect.gap.model_error`
(the model-error model and its confidence region), :mod:`~ssme_detect.gap.effects` (the
candidate library), :mod:`~ssme_detect.gap.attribution` (``attribute``: fit, rank, decide;
its pieces in :mod:`~ssme_detect.gap.candidate`, :mod:`~ssme_detect.gap.evidence`,
:mod:`~ssme_detect.gap.fitting` and :mod:`~ssme_detect.gap.verdict`),
:mod:`~ssme_detect.gap.how_much` (before and after on held-out runs),
:mod:`~ssme_detect.gap.simulators`, :mod:`~ssme_detect.gap.diagnosis`
(``diagnose_gap``) and :mod:`~ssme_detect.gap.report`; the blind check
(:mod:`~ssme_detect.gap.hidden`, :mod:`~ssme_detect.gap.trials`, ``gap_trials``) and the
downstream study of the detector and the classifier (:mod:`~ssme_detect.gap.downstream`).
"""

from ssme_detect.core.intake import RealRuns, read_runs, resample
from ssme_detect.core.units import UNITS, convert
from ssme_detect.gap.align import Alignment, align_runs, estimate_lag
from ssme_detect.gap.diagnosis import GapResult, GapWhere, diagnose_gap
from ssme_detect.gap.trials import gap_trials

__all__ = [
    "UNITS",
    "Alignment",
    "GapResult",
    "GapWhere",
    "RealRuns",
    "align_runs",
    "convert",
    "diagnose_gap",
    "estimate_lag",
    "gap_trials",
    "read_runs",
    "resample",
]
