"""The benchmark: detectors and classifiers compared on simulated faults.

:mod:`~ssme_detect.bench.campaign` (the quick and full campaigns), :mod:`~ssme_detect.bench.runs`
and :mod:`~ssme_detect.bench.sources` (fault-free and fault runs, residual sources),
:mod:`~ssme_detect.bench.detectors` and :mod:`~ssme_detect.bench.thresholds` (every test on every
source, calibrated to one rate per engine-hour), :mod:`~ssme_detect.bench.oracle` (the bound),
:mod:`~ssme_detect.bench.isolation` (the classifier), :mod:`~ssme_detect.bench.benchmark`
(``run_benchmark``; its steps in :mod:`~ssme_detect.bench.steps`, its result types in
:mod:`~ssme_detect.bench.results`, where tasks run :mod:`~ssme_detect.bench.scheduling`, the
scores :mod:`~ssme_detect.bench.scoring` and :mod:`~ssme_detect.bench.summary`),
:mod:`~ssme_detect.bench.report`; the metrics every comparison reports are
here (:mod:`~ssme_detect.bench.metrics`).
"""

from ssme_detect.bench.metrics import (
    DelaySummary,
    RateEstimate,
    confusion,
    detection_delays,
    false_alarm_rate,
    garwood_rate,
    roc,
    summarise_delays,
)

__all__ = [
    "DelaySummary",
    "RateEstimate",
    "confusion",
    "detection_delays",
    "false_alarm_rate",
    "garwood_rate",
    "roc",
    "summarise_delays",
]
