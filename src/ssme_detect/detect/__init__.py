"""Detectors with known false-alarm behaviour: NP thresholds, SPRT, CUSUM (and ARLs), GLR.

All follow one protocol (:class:`~ssme_detect.detect.base.SequentialDetector`):
streaming ``update(r) -> Alarm | None`` with ``reset()``, and batch
``run(R) -> DetectionResult``.
"""

from ssme_detect.detect.arl import cusum_arl, llr_cusum_arl, siegmund_arl, threshold_for_arl0
from ssme_detect.detect.bank import DetectorBank
from ssme_detect.detect.base import Alarm, DetectionResult, SequentialDetector
from ssme_detect.detect.calibrate import RateCalibration, calibrate_rate, false_alarm_rate
from ssme_detect.detect.conditional import ConditionalStats, condition_features
from ssme_detect.detect.cusum import CUSUM
from ssme_detect.detect.gaussian import GaussianShift, cholesky_factor, whiten
from ssme_detect.detect.glr import GLR, GLREstimate
from ssme_detect.detect.kalman import InnovationsResult, KalmanInnovations, MMAEResult, mmae_bank
from ssme_detect.detect.mewma import MEWMA, mewma_arl0, mewma_threshold_for_arl0
from ssme_detect.detect.request_error import RequestErrorModel
from ssme_detect.detect.signature import fault_signature
from ssme_detect.detect.sprt import SPRT, SPRTDecisions, wald_asn
from ssme_detect.detect.store import load_detector, save_detector
from ssme_detect.detect.threshold import NPThreshold

__all__ = [
    "CUSUM",
    "GLR",
    "MEWMA",
    "SPRT",
    "Alarm",
    "ConditionalStats",
    "DetectionResult",
    "DetectorBank",
    "GLREstimate",
    "GaussianShift",
    "InnovationsResult",
    "KalmanInnovations",
    "MMAEResult",
    "NPThreshold",
    "RateCalibration",
    "RequestErrorModel",
    "SPRTDecisions",
    "SequentialDetector",
    "calibrate_rate",
    "cholesky_factor",
    "condition_features",
    "cusum_arl",
    "false_alarm_rate",
    "fault_signature",
    "llr_cusum_arl",
    "load_detector",
    "mewma_arl0",
    "mewma_threshold_for_arl0",
    "mmae_bank",
    "save_detector",
    "siegmund_arl",
    "threshold_for_arl0",
    "wald_asn",
    "whiten",
]
