"""NeuralFaultClassifier: scikit-learn conventions and agreement with the classifier level."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.base import clone, is_classifier
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import StratifiedKFold, cross_val_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from ssme_detect.classify import NeuralFaultClassifier, TwoLevelClassifier
from ssme_detect.core.errors import ConfigError

Data = tuple[np.ndarray, np.ndarray, list[str], np.ndarray]


def _xy(training_set: Data) -> tuple[np.ndarray, np.ndarray]:
    pc, mr, valve, _ = training_set
    return np.hstack([pc, mr]), np.asarray(valve)


def test_clone_and_parameters() -> None:
    est = NeuralFaultClassifier(n_channels=2, hidden=12, seed=3, epochs=50)
    assert is_classifier(est)
    twin = clone(est)
    assert twin is not est
    assert twin.get_params() == est.get_params()
    twin.set_params(hidden=7, lr=0.01)
    assert twin.get_params()["hidden"] == 7
    assert est.get_params()["hidden"] == 12
    assert sorted(est.get_params()) == [
        "device", "epochs", "hidden", "lr", "n_channels", "normal_label", "seed", "tol",
        "weight_decay",
    ]  # fmt: skip


def test_cross_val_score_on_the_synthetic_problem(training_set: Data) -> None:
    x, y = _xy(training_set)
    folds = StratifiedKFold(n_splits=3, shuffle=True, random_state=0)
    scores = cross_val_score(NeuralFaultClassifier(n_channels=2, seed=0), x, y, cv=folds)
    assert scores.shape == (3,)
    assert scores.min() >= 0.95


def test_predictions_follow_the_classifier_level(
    training_set: Data, fitted: TwoLevelClassifier
) -> None:
    x, y = _xy(training_set)
    est = NeuralFaultClassifier(n_channels=2, seed=0).fit(x, y)
    assert list(est.classes_) == ["fpov", "none", "opov"]
    assert list(est.faults_) == ["fpov", "opov"]
    assert est.n_features_in_ == 400
    assert est.n_inputs_ == 200
    p = est.predict_proba(x)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(est.predict(x), est.classes_[p.argmax(axis=1)])
    # same seed, same data, faults in the same order: the very networks of
    # TwoLevelClassifier's classifier level
    pc, mr, valve, sev = training_set
    twin = TwoLevelClassifier({"fpov": (53.0, 57.0, 59.5), "opov": (45.0, 47.0, 50.0)}, seed=0)
    twin.fit({"pc": pc, "mr": mr}, valve, sev)
    w = {"pc": pc, "mr": mr}
    np.testing.assert_array_equal(est.predict(x), twin.predict(w))
    cols = [["fpov", "opov", "none"].index(c) for c in est.classes_]
    np.testing.assert_allclose(p, twin.predict_proba(w)[:, cols], rtol=1e-12)
    np.testing.assert_array_equal(est.predict(x), fitted.predict(w))  # and the decisions


def test_two_classes_only(training_set: Data) -> None:
    x, y = _xy(training_set)
    keep = y != "none"
    est = NeuralFaultClassifier(n_channels=2, seed=0, epochs=100).fit(x[keep], y[keep])
    assert list(est.classes_) == ["fpov", "opov"]
    assert est.predict_proba(x[:3]).shape == (3, 2)


def test_bad_input(training_set: Data) -> None:
    x, y = _xy(training_set)
    with pytest.raises(NotFittedError):
        NeuralFaultClassifier(n_channels=1).predict(x)
    with pytest.raises(ValueError, match="X must have a multiple of n_channels=2 columns"):
        NeuralFaultClassifier(n_channels=2, epochs=1).fit(x[:, :-1], y)
    with pytest.raises(ValueError, match="Unknown label type"):
        NeuralFaultClassifier(n_channels=1, epochs=1).fit(x, np.linspace(0.0, 1.0, x.shape[0]))
    with pytest.raises(ValueError, match="y must hold at least two classes; got one class"):
        NeuralFaultClassifier(n_channels=1, epochs=1).fit(x[:40], y[:40])
    with pytest.raises(ConfigError, match="n_channels must be an integer >= 1; got 0"):
        NeuralFaultClassifier(n_channels=0, epochs=1).fit(x, y)
    est = NeuralFaultClassifier(n_channels=1, epochs=1).fit(x, y)
    with pytest.raises(
        ValueError, match="X has 300 features, but NeuralFaultClassifier is expecting 400"
    ):
        est.predict(x[:, :300])
    with pytest.raises(ValueError, match="NaN"):
        est.predict(np.full((1, 400), np.nan))


def test_any_labels_and_a_normal_label_of_ones_own() -> None:
    """Integer labels, 0 for normal: the normal class gets no network output."""
    rng = np.random.default_rng(3)
    y = np.repeat([0, 1, 2], 60)
    x = rng.normal(size=(180, 3 * 20))
    x[y == 1, :20] += 2.0  # fault 1 shows in channel 0, fault 2 in channel 1 ...
    x[y == 2, 20:40] += 2.0  # ... and both in channel 2, with opposite signs
    x[y == 1, 40:] += 2.0
    x[y == 2, 40:] -= 2.0
    est = NeuralFaultClassifier(n_channels=3, normal_label=0, seed=0).fit(x, y)
    assert list(est.faults_) == [1, 2]
    assert all(net.n_outputs == 2 for net in est.networks_.values())
    test = rng.normal(size=(90, 60))
    ty = np.repeat([0, 1, 2], 30)
    test[ty == 1, :20] += 2.0
    test[ty == 2, 20:40] += 2.0
    test[ty == 1, 40:] += 2.0
    test[ty == 2, 40:] -= 2.0
    # a mean shift of 2 SDs over 20 samples is ~9 SDs in the matched statistic: no errors
    np.testing.assert_array_equal(est.predict(test), ty)


def test_the_0_2_default_still_reads_two_windows_and_warns(
    training_set: Data, fitted: TwoLevelClassifier
) -> None:
    """n_channels=None: Pc|MR halves and the outputs (opov, fpov), so 0.2's very networks."""
    x, y = _xy(training_set)
    with pytest.warns(FutureWarning, match="from 0.4 the default is n_channels=1"):
        est = NeuralFaultClassifier(seed=0).fit(x, y)
    for old, new in (("pc", "0"), ("mr", "1")):
        a, b = fitted.networks_[old].state_dict(), est.networks_[new].state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), old


@parametrize_with_checks([NeuralFaultClassifier(n_channels=1, epochs=60)])
def test_scikit_learn_estimator_checks(estimator, check) -> None:  # type: ignore[no-untyped-def]
    check(estimator)
