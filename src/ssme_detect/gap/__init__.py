"""Diagnosing the sim-to-real gap: intake of real data, alignment, where the mismatch lies.

In progress (issue 7): :mod:`~ssme_detect.gap.intake` (files, names, units, the model's
grid, dropouts), :mod:`~ssme_detect.gap.units`, :mod:`~ssme_detect.gap.align` (time
alignment by cross-correlation), :mod:`~ssme_detect.gap.where` (per channel, segment,
region, frequency band; whiteness and cross-correlation)
:mod:`~ssme_detect.gap.model_error` (the model-error model and its confidence region),
:mod:`~ssme_detect.gap.effects` (the candidate library) and
:mod:`~ssme_detect.gap.attribution` (fitting, ranking, the verdict, pairs),
:mod:`~ssme_detect.gap.simulators`, :mod:`~ssme_detect.gap.diagnosis` (``diagnose_gap``)
and :mod:`~ssme_detect.gap.report`. Still to come: the blind check (``gap-trials``) and
the downstream effect on the detectors and the classifier.
"""

from .align import Alignment, align_runs, estimate_lag
from .diagnosis import GapResult, diagnose_gap
from .intake import RealRuns, read_runs, resample
from .units import UNITS, convert

__all__ = [
    "UNITS",
    "Alignment",
    "GapResult",
    "RealRuns",
    "align_runs",
    "convert",
    "diagnose_gap",
    "estimate_lag",
    "read_runs",
    "resample",
]
