"""NeuralFaultClassifier: scikit-learn conventions and agreement with the classifier level."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone, is_classifier
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import StratifiedKFold, cross_val_score

from ssme_detect.classify import NeuralFaultClassifier, TwoLevelClassifier
from ssme_detect.core.errors import ConfigError, DataError

Data = tuple[np.ndarray, np.ndarray, list[str], np.ndarray]


def _xy(training_set: Data) -> tuple[np.ndarray, np.ndarray]:
    pc, mr, valve, _ = training_set
    return np.hstack([pc, mr]), np.asarray(valve)


def test_clone_and_parameters() -> None:
    est = NeuralFaultClassifier(hidden=12, seed=3, epochs=50)
    assert is_classifier(est)
    twin = clone(est)
    assert twin is not est
    assert twin.get_params() == est.get_params()
    twin.set_params(hidden=7, lr=0.01)
    assert twin.get_params()["hidden"] == 7
    assert est.get_params()["hidden"] == 12
    assert sorted(est.get_params()) == [
        "device", "epochs", "hidden", "lr", "seed", "tol", "weight_decay",
    ]  # fmt: skip


def test_cross_val_score_on_the_synthetic_problem(training_set: Data) -> None:
    x, y = _xy(training_set)
    folds = StratifiedKFold(n_splits=3, shuffle=True, random_state=0)
    scores = cross_val_score(NeuralFaultClassifier(seed=0), x, y, cv=folds)
    assert scores.shape == (3,)
    assert scores.min() >= 0.95


def test_predictions_follow_the_classifier_level(
    training_set: Data, fitted: TwoLevelClassifier
) -> None:
    x, y = _xy(training_set)
    est = NeuralFaultClassifier(seed=0).fit(x, y)
    assert list(est.classes_) == ["fpov", "none", "opov"]
    assert est.n_features_in_ == 400
    assert est.n_inputs_ == 200
    p = est.predict_proba(x)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(est.predict(x), est.classes_[p.argmax(axis=1)])
    # same seed, same data: the very networks of TwoLevelClassifier's classifier level
    pc, mr, _, _ = training_set
    np.testing.assert_array_equal(est.predict(x), fitted.predict(pc, mr))
    cols = [["opov", "fpov", "none"].index(c) for c in est.classes_]
    np.testing.assert_allclose(p, fitted.predict_proba(pc, mr)[:, cols], rtol=1e-12)


def test_two_classes_only(training_set: Data) -> None:
    x, y = _xy(training_set)
    keep = y != "none"
    est = NeuralFaultClassifier(seed=0, epochs=100).fit(x[keep], y[keep])
    assert list(est.classes_) == ["fpov", "opov"]
    assert est.predict_proba(x[:3]).shape == (3, 2)


def test_bad_input(training_set: Data) -> None:
    x, y = _xy(training_set)
    with pytest.raises(NotFittedError):
        NeuralFaultClassifier().predict(x)
    with pytest.raises(DataError, match="X must have an even number of columns"):
        NeuralFaultClassifier(epochs=1).fit(x[:, :-1], y)
    with pytest.raises(
        ConfigError, match=r"y\[0\] must be one of 'opov', 'fpov', 'none'; got 'LOX'"
    ):
        NeuralFaultClassifier(epochs=1).fit(x, np.r_[["LOX"], y[1:]])
    with pytest.raises(DataError, match="y must hold at least two classes"):
        NeuralFaultClassifier(epochs=1).fit(x[:40], y[:40])
    est = NeuralFaultClassifier(epochs=1).fit(x, y)
    with pytest.raises(
        DataError, match="X has 300 features, but NeuralFaultClassifier is expecting 400"
    ):
        est.predict(x[:, :300])
    with pytest.raises(ValueError, match="NaN"):
        est.predict(np.full((1, 400), np.nan))
