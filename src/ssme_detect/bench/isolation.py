r"""Isolation and severity: the two-level classifier against scikit-learn's MLP.

In the paper's setting (stuck valves on the ``paper`` profile, open-loop replay, the
first 200 samples of :math:`\delta y_2` in Pc and MR), both are trained on the same
windows, the interpolated training set of :mod:`ssme_detect.ssme.reproduce` (the paper's six
faults plus intermediate severities, with sensor noise), and tested on ``n_test`` fresh
faults: valve drawn evenly, stuck angle uniform in that valve's training range, noise
seeds disjoint from training.

* Two-level classifier (Duyar & Merrill, Fig. 5): the valve from the classifier level,
  the severity from that valve's severity networks (the mean of the Pc and MR readings).
* Baseline: :class:`sklearn.neural_network.MLPClassifier` on the standardised
  concatenated windows for the valve, and one
  :class:`sklearn.neural_network.MLPRegressor` per valve (standardised target) for the
  severity.

Severity errors are over the runs whose valve was named correctly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ssme_detect.bench.metrics import confusion
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.classifier import PAPER_VALVES, paper_classifier, paper_windows
from ssme_detect.ssme.reproduce import (
    PaperSettings,
    fault_windows,
    interpolated_training_set,
    stuck_test_faults,
)

__all__ = ["LABELS", "IsolationResult", "isolation_benchmark"]

#: Class labels of the isolation confusion matrices.
LABELS: tuple[str, ...] = ("opov", "fpov", "none")


@dataclass(frozen=True)
class IsolationResult:
    """Isolation accuracy, confusion and severity MAE, of the classifier and the baseline."""

    n_test: int
    accuracy: float
    confusion: dict[str, Any]
    mae_deg: float | None
    baseline_accuracy: float
    baseline_confusion: dict[str, Any]
    baseline_mae_deg: float | None

    def to_dict(self) -> dict[str, Any]:
        """Plain form."""
        return dict(self.__dict__)


def _test_faults(n: int, seed: int) -> list[tuple[str, float]]:
    return stuck_test_faults(n, np.random.default_rng([seed, 7]))


def _mae(true: np.ndarray, est: np.ndarray, ok: np.ndarray) -> float | None:
    return float(np.mean(np.abs(true[ok] - est[ok]))) if ok.any() else None


def isolation_benchmark(linked: LinkedModel, n_test: int, *, seed: int = 0) -> IsolationResult:
    """Train both on the interpolated training set and score them on ``n_test`` faults."""
    from sklearn.compose import TransformedTargetRegressor
    from sklearn.neural_network import MLPClassifier, MLPRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    ps = PaperSettings(seed=seed)
    faults, pc, mr = interpolated_training_set(linked, ps)
    valves = np.array([v for v, _ in faults])
    sev = np.array([s for _, s in faults])
    clf = paper_classifier(seed=seed, severity_targets="interpolated")
    clf.fit(paper_windows(pc, mr), valves, sev)

    tests = _test_faults(n_test, seed)
    tpc, tmr = fault_windows(linked, tests, noise="default", seed=20_000_000 + 1000 * seed)
    t_valve = np.array([v for v, _ in tests])
    t_sev = np.array([s for _, s in tests])

    pred = clf.predict(paper_windows(tpc, tmr))
    est = np.full(n_test, np.nan)
    for v in PAPER_VALVES:
        sel = pred == v
        if sel.any():
            est[sel] = clf.predict_severity(paper_windows(tpc[sel], tmr[sel]), v).mean

    x = np.hstack([pc, mr])
    tx = np.hstack([tpc, tmr])
    net = make_pipeline(
        StandardScaler(), MLPClassifier(hidden_layer_sizes=(32,), max_iter=3000, random_state=seed)
    ).fit(x, valves)
    b_pred = net.predict(tx)
    b_est = np.full(n_test, np.nan)
    for v in ("opov", "fpov"):
        reg = TransformedTargetRegressor(
            make_pipeline(
                StandardScaler(),
                MLPRegressor(hidden_layer_sizes=(32,), max_iter=3000, random_state=seed),
            ),
            transformer=StandardScaler(),
        ).fit(x[valves == v], sev[valves == v])
        sel = b_pred == v
        if sel.any():
            b_est[sel] = reg.predict(tx[sel])

    ok = pred == t_valve
    b_ok = b_pred == t_valve
    return IsolationResult(
        n_test=n_test,
        accuracy=float(ok.mean()),
        confusion=confusion(list(t_valve), list(pred), LABELS),
        mae_deg=_mae(t_sev, est, ok),
        baseline_accuracy=float(b_ok.mean()),
        baseline_confusion=confusion(list(t_valve), list(b_pred), LABELS),
        baseline_mae_deg=_mae(t_sev, b_est, b_ok),
    )
