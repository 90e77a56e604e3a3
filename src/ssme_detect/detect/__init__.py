"""Detectors with known false-alarm behaviour: NP thresholds, SPRT, CUSUM (and ARLs), GLR.

All follow one protocol (:class:`~ssme_detect.detect.base.SequentialDetector`):
streaming ``update(r) -> Alarm | None`` with ``reset()``, and batch
``run(R) -> DetectionResult``.
"""

from .arl import cusum_arl, llr_cusum_arl, siegmund_arl, threshold_for_arl0
from .base import Alarm, DetectionResult, SequentialDetector
from .calibrate import RateCalibration, calibrate_rate, false_alarm_rate
from .cusum import CUSUM
from .gaussian import GaussianShift, cholesky_factor, whiten
from .glr import GLR, GLREstimate
from .kalman import InnovationsResult, KalmanInnovations, MMAEResult, mmae_bank
from .signature import fault_signature
from .sprt import SPRT, SPRTDecisions, wald_asn
from .store import load_detector, save_detector
from .threshold import NPThreshold

__all__ = [
    "CUSUM",
    "GLR",
    "SPRT",
    "Alarm",
    "DetectionResult",
    "GLREstimate",
    "GaussianShift",
    "InnovationsResult",
    "KalmanInnovations",
    "MMAEResult",
    "NPThreshold",
    "RateCalibration",
    "SPRTDecisions",
    "SequentialDetector",
    "calibrate_rate",
    "cholesky_factor",
    "cusum_arl",
    "false_alarm_rate",
    "fault_signature",
    "llr_cusum_arl",
    "load_detector",
    "mmae_bank",
    "save_detector",
    "siegmund_arl",
    "threshold_for_arl0",
    "wald_asn",
    "whiten",
]
