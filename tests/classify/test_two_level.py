"""TwoLevelClassifier on synthetic residual windows (see conftest.py).

Held-out windows are drawn with a different seed from the training windows: new onsets
and new noise, and severities that were never trained on (the paper's 47.5 deg OPOV and
55 deg FPOV test cases, and 48.5 deg OPOV).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import torch

from ssme_detect.classify import FaultDecision, Layout, Severity, TwoLevelClassifier
from ssme_detect.classify.levels import network_seed
from ssme_detect.core.errors import ConfigError, DataError

SEVERITIES = {"opov": (45.0, 47.0, 50.0), "fpov": (53.0, 57.0, 59.5)}  # as conftest.py

NETWORK_NAMES = Layout(("pc", "mr"), ("opov", "fpov")).names

Windows = Callable[[str, float, int, np.random.Generator], tuple[np.ndarray, np.ndarray]]
Data = tuple[np.ndarray, np.ndarray, list[str], np.ndarray]


@pytest.mark.parametrize(("valve", "severity"), [("opov", 47.5), ("opov", 48.5), ("fpov", 55.0)])
def test_held_out_windows_are_classified_by_both_networks(
    fitted: TwoLevelClassifier, windows: Windows, valve: str, severity: float
) -> None:
    pc, mr = windows(valve, severity, 30, np.random.default_rng(11))
    a = fitted.predict_activations({"pc": pc, "mr": mr})
    right, wrong = (0, 1) if valve == "opov" else (1, 0)
    combined = 0.5 * (a["pc"] + a["mr"])
    assert combined[:, right].min() >= 0.9
    assert combined[:, wrong].max() <= 0.1
    for channel in ("pc", "mr"):  # each network alone points the right way
        assert a[channel][:, right].mean() >= 0.9
        assert (a[channel][:, right] > 0.5).all()
        assert (a[channel][:, wrong] < 0.5).all()
    assert (fitted.predict({"pc": pc, "mr": mr}) == valve).all()
    one = fitted.classify({"mr": mr[0], "pc": pc[0]})  # a mapping: any channel order
    assert isinstance(one, FaultDecision)
    assert one.predicted == valve
    assert one.faults == ("opov", "fpov")
    assert one.by_network == {"pc": valve, "mr": valve}
    # one window and a batch row agree to rounding (BLAS kernels differ with the batch size)
    np.testing.assert_allclose(one.activations["pc"], a["pc"][0], rtol=1e-12)
    np.testing.assert_allclose(one.combined, combined[0], rtol=1e-12)
    assert one.to_dict()["activations"]["mr"] == pytest.approx(list(a["mr"][0]), rel=1e-12)
    # an array (n, channels, m) in channel order is the same input as the mapping
    np.testing.assert_array_equal(
        fitted.predict_proba(np.stack([pc, mr], axis=1)), fitted.predict_proba({"pc": pc, "mr": mr})
    )


def test_fault_free_windows_give_none(fitted: TwoLevelClassifier, windows: Windows) -> None:
    pc, mr = windows("none", np.nan, 100, np.random.default_rng(12))
    a = fitted.predict_activations({"pc": pc, "mr": mr})
    assert max(a["pc"].max(), a["mr"].max()) < 0.5
    assert (fitted.predict({"pc": pc, "mr": mr}) == "none").all()
    p = fitted.predict_proba({"pc": pc, "mr": mr})
    assert (p.argmax(axis=1) == 2).all()  # columns: opov, fpov, none


@pytest.mark.parametrize(
    ("valve", "severity", "bracket"), [("opov", 48.5, (47.0, 50.0)), ("fpov", 55.0, (53.0, 57.0))]
)
def test_unseen_severity_is_interpolated(
    fitted: TwoLevelClassifier,
    windows: Windows,
    valve: str,
    severity: float,
    bracket: tuple[float, float],
) -> None:
    """Severity between two training severities is estimated, not snapped to either.

    Tolerance: a quarter of the bracket width (0.75 deg for 47-50, 1 deg for 53-57), half
    the error of picking the nearest training severity (1.5 and 2 deg), so the test fails
    if the severity level only classifies. The paper's own case, 55.5 deg for a true 55,
    is within it. Measured on these windows (seeds 0 and 1): mean errors <= 0.35 deg.
    """
    pc, mr = windows(valve, severity, 30, np.random.default_rng(13))
    est = fitted.predict_severity({"pc": pc, "mr": mr}, valve)
    tol = (bracket[1] - bracket[0]) / 4.0
    for values in est.estimates.values():
        assert abs(values.mean() - severity) <= tol
        assert ((values > bracket[0]) & (values < bracket[1])).all()  # every window interpolates
    assert not est.extrapolation.any()
    # the two inner severity nodes of the bracket carry the weight
    inner = [fitted.severities_[valve].index(b) for b in bracket]
    a_pc = est.activations["pc"]
    share = a_pc[:, inner].sum(axis=1) / a_pc.sum(axis=1)
    assert share.min() > 0.8
    one = fitted.severity({"pc": pc[0], "mr": mr[0]}, valve)
    assert isinstance(one, Severity)
    assert one.estimates["pc"] == pytest.approx(est.estimates["pc"][0], rel=1e-12)
    assert one.estimates["mr"] == pytest.approx(est.estimates["mr"][0], rel=1e-12)
    assert one.mean == pytest.approx(est.mean[0], rel=1e-12)
    assert one.extrapolation is False


def test_severity_beyond_the_training_range_is_flagged_not_clamped(
    fitted: TwoLevelClassifier, windows: Windows
) -> None:
    pc, mr = windows("opov", 43.0, 20, np.random.default_rng(14))  # 2 deg below 45
    est = fitted.predict_severity({"pc": pc, "mr": mr}, "opov")
    assert est.extrapolation_by_channel["pc"].all()
    assert est.extrapolation_by_channel["mr"].all()
    # the estimate is what the weighted mean gives (inside the range), reported as is
    assert (est.estimates["pc"] >= 45.0).all()
    assert (est.estimates["pc"] < 45.5).all()
    one = fitted.severity({"pc": pc[0], "mr": mr[0]}, "opov")
    assert one.extrapolation is True
    assert one.extrapolation_by_channel["pc"] is True


def test_same_seed_refits_identically(fitted: TwoLevelClassifier, training_set: Data) -> None:
    pc, mr, valve, sev = training_set
    again = TwoLevelClassifier(SEVERITIES, seed=0).fit(np.stack([pc, mr], axis=1), valve, sev)
    assert again.channels_ == ("0", "1")  # unnamed channels of an array
    for name in NETWORK_NAMES:
        twin = name.replace("pc", "0").replace("mr", "1")
        for key, value in fitted.networks_[name].state_dict().items():
            assert torch.equal(value, again.networks_[twin].state_dict()[key]), (name, key)
    assert list(again.reports_.values()) == list(fitted.reports_.values())


def test_each_network_and_each_seed_start_from_different_weights() -> None:
    seeds = {network_seed(s, i) for s in (0, 1) for i in range(len(NETWORK_NAMES))}
    assert len(seeds) == 2 * len(NETWORK_NAMES)


def test_the_forms_before_0_3_still_work_and_warn(
    fitted: TwoLevelClassifier, training_set: Data
) -> None:
    """fit(pc, mr, valve, sev), classify(pc, mr), severities_opov and dict answers: 0.2 code."""
    pc, mr, valve, sev = training_set
    with pytest.warns(DeprecationWarning, match="paper's form before 0.3"):
        old = TwoLevelClassifier(seed=0).fit(pc, mr, valve, sev)
    assert old.channels_ == ("pc", "mr")
    assert old.severities_ == SEVERITIES
    for name in NETWORK_NAMES:  # the very networks of the new form
        for key, value in fitted.networks_[name].state_dict().items():
            assert torch.equal(value, old.networks_[name].state_dict()[key]), (name, key)
    with pytest.warns(DeprecationWarning, match="two arguments"):
        answer = old.classify(pc[0], mr[0])
    with pytest.warns(DeprecationWarning, match="answers are objects since 0.3"):
        assert answer["predicted"] == answer.predicted
    with pytest.warns(DeprecationWarning, match="two arguments"):
        one = old.severity(pc[0], mr[0], valve[0])
    with pytest.warns(DeprecationWarning, match="answers are objects"):
        assert one["pc"] == one.estimates["pc"]
    with pytest.warns(DeprecationWarning, match="two arguments"):
        est = old.predict_severity(pc[:3], mr[:3], valve[0])
    with pytest.warns(DeprecationWarning, match=r"estimates\['mr'\]"):
        np.testing.assert_array_equal(est.mr, est.estimates["mr"])
    with pytest.warns(DeprecationWarning, match="two arguments"):
        before = old.predict(pc, mr)
    np.testing.assert_array_equal(before, fitted.predict({"pc": pc, "mr": mr}))
    changed = TwoLevelClassifier(epochs=1, severities_opov=(44.0, 45.0, 47.0, 50.0))
    with pytest.warns(DeprecationWarning, match="severities_opov"):
        levels = changed._severities()
    assert levels["opov"] == (44.0, 45.0, 47.0, 50.0)


def test_fitted_attributes_and_parameters(fitted: TwoLevelClassifier) -> None:
    assert fitted.n_inputs_ == 200
    assert fitted.severities_ == {"opov": (45.0, 47.0, 50.0), "fpov": (53.0, 57.0, 59.5)}
    shapes = {k: (n.n_inputs, n.n_hidden, n.n_outputs) for k, n in fitted.networks_.items()}
    assert shapes == {
        "pc": (200, 20, 2),
        "mr": (200, 20, 2),
        **{f"{c}-{v}": (200, 20, 3) for c in ("pc", "mr") for v in ("opov", "fpov")},
    }
    assert fitted.channels_ == ("pc", "mr")
    assert fitted.faults_ == ("opov", "fpov")
    params = TwoLevelClassifier().get_params()
    assert params["hidden"] == 20
    assert params["device"] == "cpu"
    assert not hasattr(TwoLevelClassifier(), "networks_")  # __init__ does no work


# ------------------------------------------------------------------ bad input
def _small(training_set: Data) -> Data:
    pc, mr, valve, sev = training_set
    rows = np.r_[0:3, 40:43, 80:83, 120:123, 160:163, 200:203, 240:243]
    return pc[rows], mr[rows], [valve[i] for i in rows], sev[rows]


def _fit(training_set: Data, **changes: object) -> None:
    """Fit (one epoch) on a small training set with some arguments or parameters changed."""
    pc, mr, valve, sev = _small(training_set)
    data: dict[str, object] = {"pc": pc, "mr": mr, "valve": valve, "sev": sev}
    params: dict[str, object] = {"severities": SEVERITIES}
    params |= {k: v for k, v in changes.items() if k not in data}
    data |= {k: v for k, v in changes.items() if k in data}
    clf = TwoLevelClassifier(epochs=1, **params)  # type: ignore[arg-type]
    clf.fit({"pc": data["pc"], "mr": data["mr"]}, data["valve"], data["sev"])


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        (
            {"pc": np.zeros(200)},
            DataError,
            r"windows\['pc'\] must be a real array of shape \(n, m\)",
        ),
        (
            {"mr": np.zeros((20, 200))},
            DataError,
            r"windows\['mr'\] must hold as many windows as windows\['pc'\] \(21\); got 20",
        ),
        (
            {"mr": np.zeros((21, 150))},
            DataError,
            r"windows\['mr'\] must have as many samples .* \(200\); got 150",
        ),
        (
            {"valve": ["opov"] * 20 + ["lox"]},
            ConfigError,
            r"fault\[20\] must be one of 'opov', 'fpov', 'none'; got 'lox'",
        ),
        ({"valve": "opov"}, ConfigError, "fault must be a sequence of 21 labels"),
        (
            {"sev": np.r_[48.0, np.zeros(20)]},
            ConfigError,
            r"severity\[0\] of a 'opov' window must be one of that fault's training "
            r"severities \(45.0, 47.0, 50.0\); got 48.0",
        ),
        (
            {"severities": {**SEVERITIES, "opov": (45.0, 47.0, 50.0, 52.0)}},
            DataError,
            r"needs 'opov' windows at every training severity .* none at \[52.0\]",
        ),
        (
            {"severities": {**SEVERITIES, "fpov": (57.0, 53.0)}},
            ConfigError,
            r"severities\['fpov'\] must be strictly increasing",
        ),
        (
            {"severities": {**SEVERITIES, "none": (1.0, 2.0)}},
            ConfigError,
            "a fault class must be a non-empty name other than 'none'",
        ),
        ({"severities": None}, ConfigError, "severities must be given"),
        (
            {"severities": SEVERITIES, "severities_opov": (1.0, 2.0)},
            ConfigError,
            "cannot be given together",
        ),
        ({"channels": ("pc", "lox")}, DataError, r"windows must hold the channels \['pc', 'lox'\]"),
        ({"seed": -3}, ConfigError, "seed must be an integer >= 0; got -3"),
        ({"hidden": 0}, ConfigError, "hidden must be an integer >= 1; got 0"),
        ({"device": "gpu"}, ConfigError, "device must be 'cpu', 'cuda' or 'cuda:N'; got 'gpu'"),
    ],
)
def test_bad_fit_input_names_the_argument(
    training_set: Data, changes: dict[str, object], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        _fit(training_set, **changes)


def test_network_names_must_not_collide() -> None:
    with pytest.raises(ConfigError, match="give two networks the name 'a-b-c'"):
        Layout(("a", "a-b"), ("b-c", "c"))


def test_nan_windows_and_non_nan_severity_of_a_fault_free_window(training_set: Data) -> None:
    pc, mr, valve, sev = _small(training_set)
    bad = mr.copy()
    bad[4, 17] = np.nan
    clf = TwoLevelClassifier(SEVERITIES, epochs=1)
    with pytest.raises(
        DataError, match=r"windows\['mr'\] must be finite; got nan at row 4, column 17"
    ):
        clf.fit({"pc": pc, "mr": bad}, valve, sev)
    sev = sev.copy()
    sev[-1] = 45.0
    with pytest.raises(ConfigError, match=r"severity\[20\] of a 'none' window must be nan"):
        clf.fit({"pc": pc, "mr": mr}, valve, sev)


def test_cuda_requested_without_cuda_fails_before_training(
    training_set: Data, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(
        ConfigError, match=r"device='cuda' was requested but torch.cuda.is_available\(\) is False"
    ):
        _fit(training_set, device="cuda")


def test_bad_prediction_input_names_the_argument(fitted: TwoLevelClassifier) -> None:
    with pytest.raises(ConfigError, match="not fitted yet"):
        TwoLevelClassifier(SEVERITIES).predict({"pc": np.zeros((1, 200))})
    with pytest.raises(
        DataError,
        match=r"windows\['pc'\] has 150 samples per window, but the classifier was fitted "
        "with 200",
    ):
        fitted.predict({"pc": np.zeros((2, 150)), "mr": np.zeros((2, 200))})
    with pytest.raises(
        DataError, match=r"windows\['mr'\] must hold as many windows as windows\['pc'\] \(2\)"
    ):
        fitted.predict_proba({"pc": np.zeros((2, 200)), "mr": np.zeros((3, 200))})
    with pytest.raises(
        DataError, match=r"windows must hold the channels \['pc', 'mr'\]; got \['pc'\]"
    ):
        fitted.predict({"pc": np.zeros((2, 200))})
    with pytest.raises(DataError, match=r"windows must hold 2 channels \(pc, mr\); got 3"):
        fitted.predict(np.zeros((2, 3, 200)))
    with pytest.raises(
        DataError, match=r"window\['pc'\] must be one residual window of shape \(200,\)"
    ):
        fitted.classify({"pc": np.zeros((1, 200)), "mr": np.zeros(200)})
    with pytest.raises(ConfigError, match="fault must be one of 'opov', 'fpov'; got 'none'"):
        fitted.severity({"pc": np.zeros(200), "mr": np.zeros(200)}, "none")


def test_any_channels_and_fault_classes() -> None:
    """Three channels and three fault classes, none of them the paper's.

    Every fault shows in every channel (the averaging rule's premise, as in the paper),
    each with its own shape, from a random onset in the first half of the window over unit
    white noise: "leak" a step of size ``s`` (its severity), "clog" a step of ``-s``,
    "bias" a ramp rising to ``2 s``, scaled by 1, 0.8 and 0.6 in the three channels.
    Severities 1, 2, 4; held out: 3. A change of >= 1.8 noise SDs over >= 25 samples is
    plain to a linear read-out, so every held-out window must be classified right and its
    severity estimate must interpolate, strictly inside (2, 4).
    """
    rng = np.random.default_rng(5)
    faults = {"leak": (1.0, 2.0, 4.0), "clog": (1.0, 2.0, 4.0), "bias": (1.0, 2.0, 4.0)}
    channels = ("flow", "level", "temp")

    def make(fault: str, s: float, n: int) -> np.ndarray:
        x = rng.normal(size=(n, 3, 50))
        onset = rng.integers(0, 25, size=n)
        gain = np.array([1.0, 0.8, 0.6])[:, None]
        for i in range(n):
            k = np.arange(50 - onset[i])
            shape = {"leak": s + 0 * k, "clog": -s + 0 * k, "bias": 2 * s * k / k[-1]}
            if fault != "none":
                x[i, :, onset[i] :] += gain * shape[fault]
        return x

    xs, labels, sev = [], [], []
    for f, levels in faults.items():
        for s in levels:
            xs.append(make(f, s, 20))
            labels += [f] * 20
            sev += [s] * 20
    xs.append(make("none", 0.0, 20))
    labels += ["none"] * 20
    sev += [np.nan] * 20
    windows = np.concatenate(xs)
    clf = TwoLevelClassifier(faults, channels=channels, seed=1, severity_targets="interpolated")
    clf.fit({c: windows[:, i] for i, c in enumerate(channels)}, labels, sev)
    assert clf.faults_ == ("leak", "clog", "bias")
    assert set(clf.networks_) == {*channels, *(f"{c}-{f}" for c in channels for f in faults)}
    for f in faults:
        test = make(f, 3.0, 10)
        assert (clf.predict(test) == f).all()
        est = clf.predict_severity(test, f)
        assert ((est.mean > 2.0) & (est.mean < 4.0)).all()
    assert (clf.predict(make("none", 0.0, 10)) == "none").all()


def test_deprecation_warnings_point_at_the_callers_line(
    fitted: TwoLevelClassifier, training_set: Data
) -> None:
    """Python shows a DeprecationWarning only where it is attributed to the caller's code."""
    pc, mr, _, _ = training_set
    calls = {
        "classify": lambda: fitted.classify(pc[0], mr[0]),
        "predict": lambda: fitted.predict(pc[:2], mr[:2]),
        "predict_proba": lambda: fitted.predict_proba(pc[:2], mr[:2]),
        "predict_severity": lambda: fitted.predict_severity(pc[:2], mr[:2], "opov"),
        "severity": lambda: fitted.severity(pc[0], mr[0], "opov"),
        "severities_opov": lambda: TwoLevelClassifier(severities_opov=(1.0, 2.0))._severities(),
    }
    for name, call in calls.items():
        with pytest.warns(DeprecationWarning, match="paper's form before 0.3") as record:
            call()
        assert record[0].filename == __file__, name


def test_windows_of_any_key_type_and_nested_lists(fitted: TwoLevelClassifier) -> None:
    w = np.random.default_rng(2).normal(size=(2, 200))
    clf = TwoLevelClassifier(SEVERITIES, epochs=1)
    clf._set_fitted(  # the fitted networks under the channel names "0" and "1"
        Layout(("0", "1"), fitted.faults_),
        fitted.severities_,
        {n.replace("pc", "0").replace("mr", "1"): v for n, v in fitted.networks_.items()},
        fitted.reports_,
    )
    ref = fitted.predict_proba({"pc": w, "mr": w[::-1]})
    np.testing.assert_array_equal(clf.predict_proba({0: w, 1: w[::-1]}), ref)
    # nested lists are one array (n, channels, m), not one entry per channel
    nested = np.stack([w, w[::-1]], axis=1).tolist()
    np.testing.assert_allclose(clf.predict_proba(nested), ref, rtol=1e-12)
    with pytest.raises(DataError, match="two channels have the same name as text"):
        clf.predict({0: w, "0": w})
