"""The benchmark: detectors and classifiers compared on simulated faults (issue 6, in progress).

So far: :mod:`~ssme_detect.bench.metrics`, the metrics every comparison reports.
"""

from ssme_detect.bench.metrics import (
    DelaySummary,
    RateEstimate,
    confusion,
    detection_delays,
    false_alarm_rate,
    roc,
    summarise_delays,
)

__all__ = [
    "DelaySummary",
    "RateEstimate",
    "confusion",
    "detection_delays",
    "false_alarm_rate",
    "roc",
    "summarise_delays",
]
