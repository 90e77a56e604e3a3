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

from ssme_detect.classify import NETWORK_NAMES, TwoLevelClassifier
from ssme_detect.classify.levels import network_seed
from ssme_detect.core.errors import ConfigError, DataError

Windows = Callable[[str, float, int, np.random.Generator], tuple[np.ndarray, np.ndarray]]
Data = tuple[np.ndarray, np.ndarray, list[str], np.ndarray]


@pytest.mark.parametrize(("valve", "severity"), [("opov", 47.5), ("opov", 48.5), ("fpov", 55.0)])
def test_held_out_windows_are_classified_by_both_networks(
    fitted: TwoLevelClassifier, windows: Windows, valve: str, severity: float
) -> None:
    pc, mr = windows(valve, severity, 30, np.random.default_rng(11))
    a = fitted.predict_activations(pc, mr)
    right, wrong = (0, 1) if valve == "opov" else (1, 0)
    combined = 0.5 * (a["pc"] + a["mr"])
    assert combined[:, right].min() >= 0.9
    assert combined[:, wrong].max() <= 0.1
    for channel in ("pc", "mr"):  # each network alone points the right way
        assert a[channel][:, right].mean() >= 0.9
        assert (a[channel][:, right] > 0.5).all()
        assert (a[channel][:, wrong] < 0.5).all()
    assert (fitted.predict(pc, mr) == valve).all()
    one = fitted.classify(pc[0], mr[0])
    assert one["predicted"] == valve
    assert one["by_network"] == {"pc": valve, "mr": valve}
    # one window and a batch row agree to rounding (BLAS kernels differ with the batch size)
    np.testing.assert_allclose(one["activations"]["pc"], a["pc"][0], rtol=1e-12)


def test_fault_free_windows_give_none(fitted: TwoLevelClassifier, windows: Windows) -> None:
    pc, mr = windows("none", np.nan, 100, np.random.default_rng(12))
    a = fitted.predict_activations(pc, mr)
    assert max(a["pc"].max(), a["mr"].max()) < 0.5
    assert (fitted.predict(pc, mr) == "none").all()
    p = fitted.predict_proba(pc, mr)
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
    est = fitted.predict_severity(pc, mr, valve)
    tol = (bracket[1] - bracket[0]) / 4.0
    for values in (est.pc, est.mr):
        assert abs(values.mean() - severity) <= tol
        assert ((values > bracket[0]) & (values < bracket[1])).all()  # every window interpolates
    assert not est.extrapolation.any()
    # the two inner severity nodes of the bracket carry the weight
    inner = [fitted.severities_[valve].index(b) for b in bracket]
    share = est.activations_pc[:, inner].sum(axis=1) / est.activations_pc.sum(axis=1)
    assert share.min() > 0.8
    one = fitted.severity(pc[0], mr[0], valve)
    assert one["pc"] == pytest.approx(est.pc[0], rel=1e-12)
    assert one["mr"] == pytest.approx(est.mr[0], rel=1e-12)
    assert one["extrapolation"] is False


def test_severity_beyond_the_training_range_is_flagged_not_clamped(
    fitted: TwoLevelClassifier, windows: Windows
) -> None:
    pc, mr = windows("opov", 43.0, 20, np.random.default_rng(14))  # 2 deg below 45
    est = fitted.predict_severity(pc, mr, "opov")
    assert est.extrapolation_pc.all()
    assert est.extrapolation_mr.all()
    # the estimate is what the weighted mean gives (inside the range), reported as is
    assert (est.pc >= 45.0).all()
    assert (est.pc < 45.5).all()
    one = fitted.severity(pc[0], mr[0], "opov")
    assert one["extrapolation"] is True
    assert one["extrapolation_by_network"]["pc"] is True


def test_same_seed_refits_identically(fitted: TwoLevelClassifier, training_set: Data) -> None:
    again = TwoLevelClassifier(seed=0).fit(*training_set)
    for name in NETWORK_NAMES:
        for key, value in fitted.networks_[name].state_dict().items():
            assert torch.equal(value, again.networks_[name].state_dict()[key]), (name, key)
    assert again.reports_ == fitted.reports_
    pc, mr, _, _ = training_set
    np.testing.assert_array_equal(again.predict_proba(pc, mr), fitted.predict_proba(pc, mr))


def test_each_network_and_each_seed_start_from_different_weights() -> None:
    seeds = {network_seed(s, name) for s in (0, 1) for name in NETWORK_NAMES}
    assert len(seeds) == 2 * len(NETWORK_NAMES)


def test_fitted_attributes_and_parameters(fitted: TwoLevelClassifier) -> None:
    assert fitted.n_inputs_ == 200
    assert fitted.severities_ == {"opov": (45.0, 47.0, 50.0), "fpov": (53.0, 57.0, 59.5)}
    shapes = {k: (n.n_inputs, n.n_hidden, n.n_outputs) for k, n in fitted.networks_.items()}
    assert shapes == {
        "pc": (200, 20, 2),
        "mr": (200, 20, 2),
        **{f"{c}-{v}": (200, 20, 3) for c in ("pc", "mr") for v in ("opov", "fpov")},
    }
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
    params = {k: v for k, v in changes.items() if k not in data}
    data |= {k: v for k, v in changes.items() if k in data}
    clf = TwoLevelClassifier(epochs=1, **params)
    clf.fit(data["pc"], data["mr"], data["valve"], data["sev"])


@pytest.mark.parametrize(
    ("changes", "error", "match"),
    [
        ({"pc": np.zeros(200)}, DataError, r"pc_windows must be a real array of shape \(n, m\)"),
        ({"mr": np.zeros((20, 200))}, DataError, "mr_windows must have 21 rows"),
        (
            {"mr": np.zeros((21, 150))},
            DataError,
            r"mr_windows must have as many samples .* \(200\); got 150",
        ),
        (
            {"valve": ["opov"] * 20 + ["lox"]},
            ConfigError,
            r"valve\[20\] must be one of 'opov', 'fpov', 'none'; got 'lox'",
        ),
        ({"valve": "opov"}, ConfigError, "valve must be a sequence of 21 labels"),
        (
            {"sev": np.r_[48.0, np.zeros(20)]},
            ConfigError,
            r"severity\[0\] of a 'opov' window must be one of that valve's training "
            r"severities \(45.0, 47.0, 50.0\) deg; got 48.0",
        ),
        (
            {"severities_opov": (45.0, 47.0, 50.0, 52.0)},
            DataError,
            r"needs 'opov' windows at every training severity .* none at \[52.0\]",
        ),
        (
            {"severities_fpov": (57.0, 53.0)},
            ConfigError,
            "severities_fpov must be strictly increasing",
        ),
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


def test_nan_windows_and_non_nan_severity_of_a_fault_free_window(training_set: Data) -> None:
    pc, mr, valve, sev = _small(training_set)
    bad = mr.copy()
    bad[4, 17] = np.nan
    with pytest.raises(DataError, match="mr_windows must be finite; got nan at row 4, column 17"):
        TwoLevelClassifier(epochs=1).fit(pc, bad, valve, sev)
    sev = sev.copy()
    sev[-1] = 45.0
    with pytest.raises(ConfigError, match=r"severity\[20\] of a 'none' window must be nan"):
        TwoLevelClassifier(epochs=1).fit(pc, mr, valve, sev)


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
        TwoLevelClassifier().predict(np.zeros((1, 200)), np.zeros((1, 200)))
    with pytest.raises(
        DataError,
        match="pc_windows has 150 samples per window, but the classifier was fitted with 200",
    ):
        fitted.predict(np.zeros((2, 150)), np.zeros((2, 200)))
    with pytest.raises(
        DataError, match=r"mr_windows must hold as many windows as pc_windows \(2\); got 3"
    ):
        fitted.predict_proba(np.zeros((2, 200)), np.zeros((3, 200)))
    with pytest.raises(DataError, match=r"pc_window must be one residual window of shape \(200,\)"):
        fitted.classify(np.zeros((1, 200)), np.zeros(200))
    with pytest.raises(ConfigError, match="valve must be 'opov' or 'fpov'; got 'none'"):
        fitted.severity(np.zeros(200), np.zeros(200), "none")
