r"""The classifier level as a scikit-learn classifier.

:class:`NeuralFaultClassifier` trains the Pc and MR classifier-level networks of
:mod:`~ssme_detect.classify.levels` and answers through the rules of
:mod:`~ssme_detect.classify.rules`, so it works with scikit-learn's tools
(``clone``, ``cross_val_score``, pipelines, grid search).

A sample is one pair of residual windows laid side by side,

.. math::  X_j = [\,\delta P_c(t_1), \dots, \delta P_c(t_m),\ \delta MR(t_1), \dots,
           \delta MR(t_m)\,],

so ``X`` has shape ``(n, 2 m)`` (``m = 200`` in the paper): the first half of each row
feeds the Pc network, the second half the MR network. Labels are "opov", "fpov" and
"none"; ``classes_`` holds those seen in ``fit``, sorted, and ``predict_proba`` gives
the probabilities of :func:`~ssme_detect.classify.rules.fault_probabilities` restricted
to ``classes_`` and renormalised. ``predict`` is their arg-max, which is the decision
rule of :class:`~ssme_detect.classify.TwoLevelClassifier` whenever all three classes
were seen (up to exact ties).
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_array, check_is_fitted, check_X_y

from ssme_detect.classify._checks import check_count, check_labels
from ssme_detect.classify.levels import TrainSettings, fit_classifier_level
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import FAULT_CLASSES, combine, fault_probabilities
from ssme_detect.classify.training import EPOCHS, LEARNING_RATE, TOL, WEIGHT_DECAY
from ssme_detect.core.errors import DataError

__all__ = ["NeuralFaultClassifier"]


class NeuralFaultClassifier(ClassifierMixin, BaseEstimator):
    """Stuck-valve fault type from concatenated Pc and MR residual windows.

    Parameters
    ----------
    hidden, seed, epochs, lr, weight_decay, tol, device
        As in :class:`~ssme_detect.classify.TwoLevelClassifier`.

    Attributes
    ----------
    classes_ : ndarray of str
        The labels seen in ``fit``, sorted (a subset of "fpov", "none", "opov").
    n_features_in_ : int
        ``2 * n_inputs_``.
    n_inputs_ : int
        Samples per residual window.
    networks_ : dict[str, FeedForward]
        The "pc" and "mr" classifier-level networks.
    """

    def __init__(
        self,
        *,
        hidden: int = 20,
        seed: int = 0,
        epochs: int = EPOCHS,
        lr: float = LEARNING_RATE,
        weight_decay: float = WEIGHT_DECAY,
        tol: float = TOL,
        device: str = "cpu",
    ) -> None:
        self.hidden = hidden
        self.seed = seed
        self.epochs = epochs
        self.lr = lr
        self.weight_decay = weight_decay
        self.tol = tol
        self.device = device

    def fit(self, X: Any, y: Any) -> Self:
        """Train on windows ``X`` ``(n, 2 m)`` with labels ``y`` ("opov", "fpov", "none")."""
        xs, labels = check_X_y(X, y, dtype=np.float64, estimator=self)
        if xs.shape[1] % 2:
            raise DataError(
                f"X must have an even number of columns (Pc window then MR window); "
                f"got {xs.shape[1]}"
            )
        names = check_labels("y", labels.tolist(), FAULT_CLASSES, n=xs.shape[0])
        classes = np.unique(names)
        if classes.size < 2:
            raise DataError(f"y must hold at least two classes; got only {classes.tolist()}")
        m = xs.shape[1] // 2
        trained = fit_classifier_level(
            xs[:, :m],
            xs[:, m:],
            names,
            seed=check_count("seed", self.seed, minimum=0),
            settings=TrainSettings.of(self),
        )
        self.networks_: dict[str, FeedForward] = {k: net for k, (net, _) in trained.items()}
        self.classes_ = classes
        self.n_inputs_ = m
        self.n_features_in_ = 2 * m
        return self

    def predict_proba(self, X: Any) -> np.ndarray:
        """Class probabilities ``(n, len(classes_))``, columns in ``classes_`` order."""
        check_is_fitted(self)
        xs = check_array(X, dtype=np.float64, estimator=self)
        if xs.shape[1] != self.n_features_in_:
            raise DataError(
                f"X has {xs.shape[1]} features, but {type(self).__name__} is expecting "
                f"{self.n_features_in_} features (Pc and MR windows of {self.n_inputs_} "
                "samples each)"
            )
        m = self.n_inputs_
        a = combine(
            self.networks_["pc"].evaluate(xs[:, :m]), self.networks_["mr"].evaluate(xs[:, m:])
        )
        p = fault_probabilities(a)[:, [FAULT_CLASSES.index(c) for c in self.classes_]]
        out: np.ndarray = p / p.sum(axis=1, keepdims=True)
        return out

    def predict(self, X: Any) -> np.ndarray:
        """The most probable label per row of ``X``."""
        p = self.predict_proba(X)  # checks that the estimator is fitted
        out: np.ndarray = self.classes_[np.argmax(p, axis=1)]
        return out
