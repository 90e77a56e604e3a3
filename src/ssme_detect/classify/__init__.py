"""Neural-network fault classification after Duyar & Merrill (1992), Fig. 5.

Two levels of small sigmoid networks read residual windows (200 samples of 0.04 s):
the classifier level (a Pc and an MR network) says which valve is stuck, the severity
level (Pc-OPOV, Pc-FPOV, MR-OPOV, MR-FPOV networks) how badly, as an
activation-weighted average of the training severities.

- :class:`TwoLevelClassifier`: the whole system (``fit``, ``classify``, ``severity``
  and their batch forms); :func:`save_classifier` / :func:`load_classifier` keep it as
  JSON plus safetensors.
- :class:`NeuralFaultClassifier`: the classifier level as a scikit-learn classifier.
- :class:`FeedForward`, :func:`train_network`: one network and its deterministic
  full-batch training.
"""

from ssme_detect.classify.levels import (
    NETWORK_NAMES,
    TrainSettings,
    fit_classifier_level,
    fit_severity_level,
)
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import (
    FAULT_CLASSES,
    VALVES,
    combine,
    decide,
    extrapolation,
    fault_probabilities,
    weighted_severity,
)
from ssme_detect.classify.sklearn_api import NeuralFaultClassifier
from ssme_detect.classify.store import load_classifier, save_classifier
from ssme_detect.classify.training import TrainReport, input_scaling, train_network
from ssme_detect.classify.two_level import SeverityEstimate, TwoLevelClassifier

__all__ = [
    "FAULT_CLASSES",
    "NETWORK_NAMES",
    "VALVES",
    "FeedForward",
    "NeuralFaultClassifier",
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
