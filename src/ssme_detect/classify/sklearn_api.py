r"""The classifier level as a scikit-learn classifier.

:class:`NeuralFaultClassifier` trains the classifier-level networks of
:mod:`~ssme_detect.classify.levels` (one per residual channel) and answers through the
rules of :mod:`~ssme_detect.classify.rules`, so it works with scikit-learn's tools
(``clone``, ``cross_val_score``, pipelines, grid search).

A sample is one window per channel laid side by side,

.. math::  X_j = [\,r_1(t_1), \dots, r_1(t_m),\ \dots,\ r_C(t_1), \dots, r_C(t_m)\,],

so ``X`` has shape ``(n, C m)`` with ``C = n_channels``: column block :math:`c` feeds
channel :math:`c`'s network. The paper's classifier has ``C = 2`` (the Pc and MR
residuals, ``m = 200``). Labels may be any values; ``normal_label`` (default "none")
marks windows without a fault, and every other label is a fault class with its own
network output. ``classes_`` holds the labels seen in ``fit``, sorted, and
``predict_proba`` gives the probabilities of
:func:`~ssme_detect.classify.rules.fault_probabilities` in ``classes_`` order
(renormalised without the "no fault" column when no window was labelled
``normal_label``). ``predict`` is their arg-max, which is the decision rule of
:class:`~ssme_detect.classify.TwoLevelClassifier` whenever the normal label was seen
(up to exact ties).
"""

from __future__ import annotations

import warnings
from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from ssme_detect.classify._checks import check_count
from ssme_detect.classify.levels import Layout, TrainSettings, fit_classifier_level
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import NONE, combine, fault_probabilities
from ssme_detect.classify.training import EPOCHS, LEARNING_RATE, TOL, WEIGHT_DECAY

__all__ = ["NeuralFaultClassifier"]

_PAPER_VALVES = ("opov", "fpov")  # the outputs of 0.2's networks, for n_channels=None only


class NeuralFaultClassifier(ClassifierMixin, BaseEstimator):
    """Fault type from residual windows of ``n_channels`` channels laid side by side.

    Parameters
    ----------
    n_channels
        Residual channels per sample; ``X``'s columns split into that many equal blocks
        (paper: 2, Pc then MR). None (the default in 0.3) is the 0.2 behaviour, with a
        FutureWarning: two channels, and the paper's outputs in the order (opov, fpov) when
        those are the fault labels; from 0.4 the default is 1.
    normal_label
        The label of windows without a fault (it gets no network output).
    hidden, seed, epochs, lr, weight_decay, tol, device
        As in :class:`~ssme_detect.classify.TwoLevelClassifier`.

    Attributes
    ----------
    classes_ : ndarray
        The labels seen in ``fit``, sorted.
    faults_ : ndarray
        The fault classes (``classes_`` without ``normal_label``), in output order.
    n_features_in_ : int
        ``n_channels * n_inputs_``.
    n_inputs_ : int
        Samples per residual window.
    networks_ : dict[str, FeedForward]
        One classifier-level network per channel, named "0", "1", ...
    """

    def __init__(
        self,
        *,
        n_channels: int | None = None,
        normal_label: Any = NONE,
        hidden: int = 20,
        seed: int = 0,
        epochs: int = EPOCHS,
        lr: float = LEARNING_RATE,
        weight_decay: float = WEIGHT_DECAY,
        tol: float = TOL,
        device: str = "cpu",
    ) -> None:
        self.n_channels = n_channels
        self.normal_label = normal_label
        self.hidden = hidden
        self.seed = seed
        self.epochs = epochs
        self.lr = lr
        self.weight_decay = weight_decay
        self.tol = tol
        self.device = device

    def fit(self, X: Any, y: Any) -> Self:
        """Train on windows ``X`` ``(n, n_channels m)`` with labels ``y``."""
        xs, labels = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(labels)
        legacy = self.n_channels is None
        if legacy:
            warnings.warn(
                "NeuralFaultClassifier(n_channels=None) reads X as two windows side by side "
                "(the paper's Pc then MR), as 0.2 did; from 0.4 the default is n_channels=1. "
                "Pass n_channels to choose",
                FutureWarning,
                stacklevel=2,
            )
        n_channels = 2 if legacy else check_count("n_channels", self.n_channels)
        if xs.shape[1] % n_channels:
            raise ValueError(
                f"X must have a multiple of n_channels={n_channels} columns (one window per "
                f"channel, side by side); got {xs.shape[1]}"
            )
        classes = np.unique(labels)
        if classes.size < 2:
            raise ValueError(f"y must hold at least two classes; got one class: {classes.tolist()}")
        is_normal = np.array([bool(c == self.normal_label) for c in classes])
        faults = classes[~is_normal]
        if legacy and set(faults.tolist()) == set(_PAPER_VALVES):  # 0.2's output order
            faults = np.asarray(_PAPER_VALVES, dtype=classes.dtype)
        m = xs.shape[1] // n_channels
        layout = Layout(
            tuple(str(c) for c in range(n_channels)),
            tuple(f"class{i}" for i in range(faults.size)),
        )
        fault = np.full(labels.shape[0], NONE, dtype=object)
        for name, label in zip(layout.faults, faults, strict=True):
            fault[labels == label] = name
        trained = fit_classifier_level(
            {c: xs[:, i * m : (i + 1) * m] for i, c in enumerate(layout.channels)},
            fault.astype(str),
            layout,
            seed=check_count("seed", self.seed, minimum=0),
            settings=TrainSettings.of(self),
        )
        self.networks_: dict[str, FeedForward] = {k: net for k, (net, _) in trained.items()}
        self.classes_ = classes
        self.faults_ = faults
        self.n_inputs_ = m
        # the fault-probability column of each class: its fault's, or "none" (the last)
        self._columns = np.array(
            [faults.size if normal else int(np.flatnonzero(faults == c)[0])
             for c, normal in zip(classes, is_normal, strict=True)]
        )  # fmt: skip
        return self

    def predict_proba(self, X: Any) -> np.ndarray:
        """Class probabilities ``(n, len(classes_))``, columns in ``classes_`` order."""
        check_is_fitted(self)
        xs = validate_data(self, X, dtype=np.float64, reset=False)
        m = self.n_inputs_
        a = combine(
            *(
                net.evaluate(xs[:, i * m : (i + 1) * m])
                for i, net in enumerate(self.networks_.values())
            )
        )
        p = fault_probabilities(a, [str(f) for f in self.faults_])[:, self._columns]
        out: np.ndarray = p / p.sum(axis=1, keepdims=True)
        return out

    def predict(self, X: Any) -> np.ndarray:
        """The most probable label per row of ``X``."""
        p = self.predict_proba(X)  # checks that the estimator is fitted
        out: np.ndarray = self.classes_[np.argmax(p, axis=1)]
        return out
