"""Neural-network fault classification after Duyar & Merrill (1992), Fig. 5.

Two levels of small sigmoid networks read residual windows of any channels: the
classifier level (one network per channel) says which fault is present, the severity
level (one network per channel and fault) how badly, as an activation-weighted average
of the training severities. The paper's classifier (Pc and MR windows of 200 samples,
the stuck OPOV and FPOV) is :func:`ssme_detect.ssme.classifier.paper_classifier`.

- :class:`TwoLevelClassifier`: the whole system (``fit``, ``classify``, ``severity``
  and their batch forms), answering with :class:`FaultDecision`, :class:`Severity` and
  :class:`SeverityEstimate`; :func:`save_classifier` / :func:`load_classifier` keep it
  as one verified artefact file.
- :class:`NeuralFaultClassifier`: the classifier level as a scikit-learn classifier.
- :class:`FeedForward`, :func:`train_network`: one network and its deterministic
  full-batch training; :class:`Layout` names a classifier's networks.
"""

from typing import Any as _Any

from ssme_detect.classify.answers import FaultDecision, Severity, SeverityEstimate
from ssme_detect.classify.levels import (
    Layout,
    TrainSettings,
    fit_classifier_level,
    fit_severity_level,
)
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import (
    NONE,
    combine,
    decide,
    extrapolation,
    fault_probabilities,
    paper_name,
    weighted_severity,
)
from ssme_detect.classify.sklearn_api import NeuralFaultClassifier
from ssme_detect.classify.store import load_classifier, save_classifier
from ssme_detect.classify.training import TrainReport, input_scaling, train_network
from ssme_detect.classify.two_level import TwoLevelClassifier

__all__ = [
    "NONE",
    "FaultDecision",
    "FeedForward",
    "Layout",
    "NeuralFaultClassifier",
    "Severity",
    "SeverityEstimate",
    "TrainReport",
    "TrainSettings",
    "TwoLevelClassifier",
    "combine",
    "decide",
    "extrapolation",
    "fault_probabilities",
    "fit_classifier_level",
    "fit_severity_level",
    "input_scaling",
    "load_classifier",
    "save_classifier",
    "train_network",
    "weighted_severity",
]


def __getattr__(name: str) -> _Any:
    # the paper's VALVES, FAULT_CLASSES, NETWORK_NAMES before 0.3 (deprecated, gone in 0.4)
    return paper_name(__name__, name)
