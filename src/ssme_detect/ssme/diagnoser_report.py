r"""How well the diagnosis level does, measured: ``ssme-detect diagnosis --json F``.

:func:`diagnosis_report` trains a :class:`~ssme_detect.ssme.diagnoser.FaultDiagnoser`
(:func:`~ssme_detect.ssme.diagnoser_training.train_diagnoser`) and measures it on fresh draws:

* ``grid`` -- stuck valves at 10 angles per valve strictly between the paper's training
  extremes, on each of the two :func:`~ssme_detect.ssme.scenarios.corner_sweeps` (neither
  the paper's profile nor a random one), onsets uniform in 1-3 s, default sensor noise,
  ``n_grid`` runs per valve: the accuracy of the part named (the valve), of the exact
  mode and of the mode-or-alternatives, the mean absolute error of the diagnosed
  valve's stuck angle and the coverage of its 90 % interval;
* ``random`` -- ``n_test`` runs per mode on random profiles: exact, set (the mode or
  one of its reported alternatives) and part accuracy; per-mode severity error and the
  coverage of the intervals of the true mode;
* ``withheld`` -- a second diagnoser fitted without the Pc sensor bias: how often that
  fault is called "unknown", and how often known faults are;
* ``none`` -- fault-free runs that alarm;
* ``baseline`` -- the mode network with the paper's sigmoid outputs on the squared error
  instead of the softmax, and scikit-learn's :class:`~sklearn.neural_network.MLPClassifier` (one
  hidden layer of the same width, Adam, the same standardised features) trained on the
  same windows: its exact and part accuracy on the random test, and the fit times.
"""

from __future__ import annotations

import collections
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from ssme_detect.classify.training import train_network
from ssme_detect.ident.linked import ExtrapolationWarning, LinkedModel
from ssme_detect.ssme.diagnoser_training import (
    CaseEvidence,
    DiagnoserSettings,
    case_evidence,
    fit_diagnoser,
    train_diagnoser,
)
from ssme_detect.ssme.evidence import component_of
from ssme_detect.ssme.scenarios import DIAGNOSIS_MODES, corner_sweeps, draw_cases, simulate_cases

__all__ = ["GRID", "diagnosis_report"]

#: Stuck angles of the grid: 10 per valve strictly between the training extremes.
GRID: dict[str, Sequence[float]] = {
    "opov-stuck": [float(x) for x in np.linspace(45.25, 49.75, 10)],
    "fpov-stuck": [float(x) for x in np.linspace(53.4, 59.1, 10)],
}
WITHHELD = "sensor-bias:pc_psia"


def diagnosis_report(
    linked: LinkedModel,
    settings: DiagnoserSettings | None = None,
    *,
    n_test: int = 40,
    n_grid: int = 20,
    n_nominal: int = 100,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Train, then measure (module docstring); returns a JSON-ready dict."""
    s = settings if settings is not None else DiagnoserSettings()
    say = progress or (lambda _m: None)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)  # 109 % is the hull's edge
        diag, train, cal = train_diagnoser(linked, s, progress=say)
        t_train = time.perf_counter() - t0
        front, d = diag.front_end_, s.duration
        labels = [m.label for m in DIAGNOSIS_MODES if m.label in s.labels]
        say(f"test cases: {n_test} per mode")
        test = case_evidence(
            draw_cases(labels, n_test, seed=s.seed + 10, duration=d), linked, front, duration=d
        )
        grid = []
        for k, prof in enumerate(corner_sweeps(d)):
            say(f"grid on {prof.name}")
            cases = draw_cases(
                ["opov-stuck", "fpov-stuck"],
                n_grid,
                seed=s.seed + 20 + k,
                duration=d,
                profiles=[prof],
                magnitudes=GRID,
                onset=(1.0, 3.0),
            )
            grid.append(
                {
                    "profile": prof.name,
                    **_grid(diag, case_evidence(cases, linked, front, duration=d), len(cases)),
                }
            )
        say("fault-free runs")
        _, rn = simulate_cases(
            draw_cases(["none"], n_nominal, seed=s.seed + 30, duration=d), linked, duration=d
        )
    alarms = sum(x.label != "none" for x in diag.diagnose(rn))
    say("diagnoser without the Pc sensor bias")
    blind = fit_diagnoser(
        train.without(WITHHELD), cal.without(WITHHELD), front, linked, seed=s.seed, **s.diagnoser
    )
    got = np.array([x.label for x in _rows(blind, test)])
    truth = np.array(test.labels)
    return {
        "settings": {
            "n_train": s.n_train,
            "n_calibration": s.n_calibration,
            "n_nominal": s.n_nominal,
            "duration_s": d,
            "seed": s.seed,
            "n_test": n_test,
            "n_grid": n_grid,
        },
        "training": {
            "windows": len(train.evidence),
            "calibration_windows": len(cal.evidence),
            "seconds": t_train,
            "mode_network_mse": diag.report_.mse,
        },
        "grid": grid,
        "random": _random(diag, test),
        "withheld": {
            "mode": WITHHELD,
            "unknown_rate": float(np.mean(got[truth == WITHHELD] == "unknown")),
            "known_called_unknown": float(np.mean(got[truth != WITHHELD] == "unknown")),
            "called": dict(collections.Counter(got[truth == WITHHELD].tolist())),
        },
        "none": {"runs": n_nominal, "alarm_rate": alarms / n_nominal, "target": s.false_alarm},
        "baseline": _baseline(diag, train, test),
    }


def _rate(flags: Iterable[bool]) -> float:
    return float(np.mean(list(flags)))


def _rows(diag: Any, ev: CaseEvidence) -> list[Any]:
    answers = diag.diagnose_evidence(ev.evidence)
    return [answers[int(i)] for i in ev.evidence.records]


def _grid(diag: Any, ev: CaseEvidence, n_runs: int) -> dict[str, Any]:
    rows = _rows(diag, ev)
    part = [r.component == component_of(lab) for r, lab in zip(rows, ev.labels, strict=True)]
    err, hit = [], []
    for k, r in enumerate(rows):
        if r.component not in ("opov", "fpov"):
            continue  # no valve named: no severity level to ask (a miss in part_accuracy)
        mean, lo, hi = diag.severity_of(ev.evidence.take(np.array([k])), f"{r.component}-stuck")
        err.append(abs(mean[0] - ev.magnitudes[k]))
        hit.append(lo[0] <= ev.magnitudes[k] <= hi[0])
    return {
        "runs": n_runs,
        "windows": len(rows),
        "part_accuracy": float(np.mean(part)),
        "mode_accuracy": _rate(r.label == lab for r, lab in zip(rows, ev.labels, strict=True)),
        "set_accuracy": _rate(
            r.label == lab or lab in r.alternatives for r, lab in zip(rows, ev.labels, strict=True)
        ),
        "severity_mae_deg": float(np.mean(err)) if err else None,
        "interval_coverage": float(np.mean(hit)) if hit else None,
        "severity_windows": len(err),
        "labels": dict(collections.Counter(r.label for r in rows)),
    }


def _random(diag: Any, ev: CaseEvidence) -> dict[str, Any]:
    rows = _rows(diag, ev)
    lab = ev.labels
    out: dict[str, Any] = {
        "windows": len(rows),
        "exact_accuracy": _rate(r.label == t for r, t in zip(rows, lab, strict=True)),
        "set_accuracy": _rate(
            r.label == t or t in r.alternatives for r, t in zip(rows, lab, strict=True)
        ),
        "part_accuracy": _rate(
            r.component == component_of(t) for r, t in zip(rows, lab, strict=True)
        ),
    }
    mae, hits = {}, []
    for mode in diag.ensembles_:
        idx = np.flatnonzero(np.array(lab) == mode)
        if idx.size == 0:
            continue
        mean, lo, hi = diag.severity_of(ev.evidence.take(idx), mode)
        m = ev.magnitudes[idx]
        mae[mode] = float(np.mean(np.abs(mean - m)))
        hits += list((lo <= m) & (m <= hi))
    out["severity_mae"] = mae
    out["interval_coverage"] = float(np.mean(hits))
    out["interval_windows"] = len(hits)
    out["interval_level"] = 1.0 - diag.interval_alpha
    return out


def _baseline(diag: Any, train: CaseEvidence, test: CaseEvidence) -> dict[str, Any]:
    from sklearn.neural_network import MLPClassifier

    z, zt = diag._z(train.evidence.features), diag._z(test.evidence.features)
    t0 = time.perf_counter()
    mlp = MLPClassifier(hidden_layer_sizes=(diag.hidden,), max_iter=2000, random_state=diag.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ConvergenceWarning is reported as n_iter
        mlp.fit(z, list(train.labels))
    t_mlp = time.perf_counter() - t0
    t0 = time.perf_counter()
    k = np.array([diag.modes_.index(lab) for lab in train.labels])
    onehot = np.eye(len(diag.modes_))[k]
    common: dict[str, Any] = {
        "hidden": diag.hidden,
        "seed": diag.seed,
        "epochs": diag.epochs,
        "lr": diag.lr,
        "weight_decay": diag.weight_decay,
        "tol": 0.0,
    }
    train_network(z, onehot, output="softmax", **common)
    t_ours = time.perf_counter() - t0
    # the paper's output units (sigmoids on the squared error) on the same features
    paper_net, _ = train_network(z, onehot, output="sigmoid", **common)
    paper_pred = [diag.modes_[j] for j in paper_net.evaluate(zt).argmax(axis=1)]
    pred = mlp.predict(zt)
    lab = test.labels
    return {
        "model": f"sklearn MLPClassifier(hidden_layer_sizes=({diag.hidden},), adam)",
        "exact_accuracy": float(np.mean(pred == np.array(lab))),
        "part_accuracy": _rate(
            component_of(p) == component_of(t) for p, t in zip(pred, lab, strict=True)
        ),
        "n_iter": int(mlp.n_iter_),
        "sigmoid_output_exact_accuracy": _rate(
            p == t for p, t in zip(paper_pred, lab, strict=True)
        ),
        "sigmoid_output_part_accuracy": _rate(
            component_of(p) == component_of(t) for p, t in zip(paper_pred, lab, strict=True)
        ),
        "fit_seconds": t_mlp,
        "mode_network_fit_seconds": t_ours,
    }
