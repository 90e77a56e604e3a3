r"""Training the two levels of the classifier (Duyar & Merrill 1992, Fig. 5).

Classifier level
    Two networks, one fed the chamber-pressure (Pc) residual window and one the
    mixture-ratio (MR) residual window, each with outputs [OPOV stuck, FPOV stuck]. A
    window of a stuck valve has target 1 on its valve's node and 0 on the other; a window
    without a fault (label "none") has target 0 on both. The paper trains on the six
    fault scenarios only and leaves "no fault" to the detector upstream; the optional
    "none" windows teach the networks to stay below 0.5 on fault-free residuals.

Severity level
    Four networks, Pc-OPOV, Pc-FPOV, MR-OPOV and MR-FPOV, each with one output per
    training severity of its valve, trained only on the windows of that valve with
    one-hot targets on the severity of the window (``targets="one-hot"``, the paper).
    With ``targets="interpolated"`` (beyond the paper) a window may have any severity
    :math:`s` between two anchors :math:`s_i \le s \le s_{i+1}`, and its target is the
    pair of barycentric weights

    .. math::  t_i = \frac{s_{i+1} - s}{s_{i+1} - s_i}, \qquad t_{i+1} = 1 - t_i,

    so that the activation-weighted average :math:`\sum_i t_i s_i / \sum_i t_i` of the
    targets is :math:`s` itself: trained on intermediate severities, the readout is
    calibrated between the anchors instead of following whatever the residual features
    do there.

Each network gets its own seed, drawn from ``seed`` and the network's name through
:class:`numpy.random.SeedSequence`, so the six networks start from independent weights
and the whole fit is reproducible from one integer.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ssme_detect.classify._checks import check_count, check_labels, check_matrix
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import VALVES
from ssme_detect.classify.training import (
    EPOCHS,
    LEARNING_RATE,
    TOL,
    WEIGHT_DECAY,
    TrainReport,
    train_network,
)
from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = [
    "CLASSIFIER_NETWORKS",
    "NETWORK_NAMES",
    "SEVERITY_NETWORKS",
    "TrainSettings",
    "fit_classifier_level",
    "fit_severity_level",
    "network_seed",
]

#: Residual channels, in input order.
CHANNELS: tuple[str, str] = ("pc", "mr")
#: The classifier-level networks, one per residual channel.
CLASSIFIER_NETWORKS: tuple[str, ...] = CHANNELS
#: The severity-level networks, "<channel>-<valve>".
SEVERITY_NETWORKS: tuple[str, ...] = tuple(f"{c}-{v}" for c in CHANNELS for v in VALVES)
#: All six networks of the two-level classifier.
NETWORK_NAMES: tuple[str, ...] = CLASSIFIER_NETWORKS + SEVERITY_NETWORKS

Trained = dict[str, tuple[FeedForward, TrainReport]]


@dataclass(frozen=True)
class TrainSettings:
    """The training settings shared by every network (see :func:`train_network`)."""

    hidden: int = 20
    epochs: int = EPOCHS
    lr: float = LEARNING_RATE
    weight_decay: float = WEIGHT_DECAY
    tol: float = TOL
    device: str = "cpu"

    @classmethod
    def of(cls, estimator: Any) -> TrainSettings:
        """The settings held by an estimator's parameters of the same names."""
        return cls(**{f.name: getattr(estimator, f.name) for f in fields(cls)})

    def train(
        self, x: np.ndarray, targets: np.ndarray, seed: int
    ) -> tuple[FeedForward, TrainReport]:
        """:func:`train_network` on ``(x, targets)`` with these settings."""
        return train_network(
            x,
            targets,
            hidden=self.hidden,
            seed=seed,
            epochs=self.epochs,
            lr=self.lr,
            weight_decay=self.weight_decay,
            tol=self.tol,
            device=self.device,
        )


def network_seed(seed: int, name: str) -> int:
    """Seed of network ``name`` (one of :data:`NETWORK_NAMES`) in a fit seeded by ``seed``."""
    s = check_count("seed", seed, minimum=0)
    if name not in NETWORK_NAMES:
        raise ConfigError(f"name must be one of {', '.join(NETWORK_NAMES)}; got {describe(name)}")
    seq = np.random.SeedSequence([s, NETWORK_NAMES.index(name)])
    return int(seq.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _check_training_windows(
    pc_windows: Any, mr_windows: Any, valve: Any, allowed: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated ``(pc, mr, valve)``: windows of one width and a label per window."""
    pc = check_matrix("pc_windows", pc_windows)
    mr = check_matrix("mr_windows", mr_windows, n_rows=pc.shape[0])
    if mr.shape[1] != pc.shape[1]:
        raise DataError(
            f"mr_windows must have as many samples per window as pc_windows "
            f"({pc.shape[1]}); got {mr.shape[1]}"
        )
    labels = check_labels("valve", valve, allowed, n=pc.shape[0])
    return pc, mr, labels


def fit_classifier_level(
    pc_windows: Any,
    mr_windows: Any,
    valve: Any,
    *,
    seed: int = 0,
    settings: TrainSettings | None = None,
) -> Trained:
    """Train the Pc and MR classifier-level networks, outputs [OPOV stuck, FPOV stuck].

    Parameters
    ----------
    pc_windows, mr_windows
        Residual windows ``(n, n_inputs)`` of chamber pressure and mixture ratio.
    valve
        ``n`` labels: "opov", "fpov" (stuck valve) or "none" (no fault).
    seed
        Seed of the whole level (see :func:`network_seed`).
    settings
        Training settings; defaults of :class:`TrainSettings` when None.

    Returns
    -------
    dict
        ``{"pc": (net, report), "mr": (net, report)}``.
    """
    pc, mr, labels = _check_training_windows(pc_windows, mr_windows, valve, (*VALVES, "none"))
    cfg = settings or TrainSettings()
    targets = np.stack([labels == v for v in VALVES], axis=1).astype(np.float64)
    return {
        name: cfg.train(x, targets, network_seed(seed, name))
        for name, x in zip(CLASSIFIER_NETWORKS, (pc, mr), strict=True)
    }


def fit_severity_level(
    pc_windows: Any,
    mr_windows: Any,
    valve: Any,
    severity: Any,
    severities: Mapping[str, tuple[float, ...]],
    *,
    seed: int = 0,
    settings: TrainSettings | None = None,
    targets: str = "one-hot",
) -> Trained:
    """Train the four severity-level networks on the windows of their valve.

    Parameters
    ----------
    pc_windows, mr_windows, valve
        As in :func:`fit_classifier_level`; windows labelled "none" are not used.
    severity
        ``n`` stuck angles in degrees; that of an "opov" or "fpov" window must be one of
        that valve's training severities (within 1e-6 deg), that of a "none" window NaN.
    severities
        Training severities per valve, ``{"opov": (45.0, 47.0, 50.0), "fpov": (...)}``;
        every one of them needs at least one window.
    targets
        "one-hot" (the paper: every severity is a training severity) or
        "interpolated" (any severity inside the anchors, barycentric targets).

    Returns
    -------
    dict
        ``{"pc-opov": (net, report), "pc-fpov": ..., "mr-opov": ..., "mr-fpov": ...}``.
    """
    pc, mr, labels = _check_training_windows(pc_windows, mr_windows, valve, (*VALVES, "none"))
    if targets not in ("one-hot", "interpolated"):
        raise ConfigError(f"targets must be 'one-hot' or 'interpolated'; got {describe(targets)}")
    if targets == "one-hot":
        index = _severity_index(severity, labels, severities)
        target_of = {v: np.eye(len(severities[v]))[index[labels == v]] for v in VALVES}
    else:
        target_of = _interpolated_targets(severity, labels, severities)
    cfg = settings or TrainSettings()
    out: Trained = {}
    for valve_name in VALVES:
        rows = labels == valve_name
        for channel, x in zip(CHANNELS, (pc, mr), strict=True):
            name = f"{channel}-{valve_name}"
            out[name] = cfg.train(x[rows], target_of[valve_name], network_seed(seed, name))
    return out


def _severity_array(severity: Any, n: int) -> np.ndarray:
    """``severity`` as ``n`` floats (degrees, one per window), or a DataError saying why."""
    try:
        sev = np.asarray(severity, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(
            f"severity must hold {n} angles in degrees (one per window); got {describe(severity)}"
        ) from None
    if sev.shape != (n,):
        raise DataError(
            f"severity must hold {n} angles in degrees (one per window); got shape {sev.shape}"
        )
    return sev


def _interpolated_targets(
    severity: Any, labels: np.ndarray, severities: Mapping[str, tuple[float, ...]]
) -> dict[str, np.ndarray]:
    """Barycentric targets of each valve's windows between its anchor severities."""
    n = labels.shape[0]
    sev = _severity_array(severity, n)
    out = {}
    for valve_name in VALVES:
        anchors = np.asarray(severities[valve_name], dtype=np.float64)
        rows = np.flatnonzero(labels == valve_name)
        if rows.size == 0:
            raise DataError(f"valve must include windows of {valve_name!r}; got none")
        s = sev[rows]
        bad = rows[~((s >= anchors[0] - 1e-9) & (s <= anchors[-1] + 1e-9))]
        if bad.size:
            raise ConfigError(
                f"severity[{bad[0]}] of a {valve_name!r} window must lie inside the anchors "
                f"[{anchors[0]:g}, {anchors[-1]:g}] deg; got {float(sev[bad[0]])!r}"
            )
        t = np.zeros((rows.size, anchors.size))
        i = np.clip(np.searchsorted(anchors, s, side="right") - 1, 0, anchors.size - 2)
        w = (anchors[i + 1] - s) / (anchors[i + 1] - anchors[i])
        w = np.clip(w, 0.0, 1.0)
        t[np.arange(rows.size), i] = w
        t[np.arange(rows.size), i + 1] = 1.0 - w
        out[valve_name] = t
    return out


def _severity_index(
    severity: Any, labels: np.ndarray, severities: Mapping[str, tuple[float, ...]]
) -> np.ndarray:
    """Index of each fault window's severity in its valve's training severities (-1: none)."""
    n = labels.shape[0]
    sev = _severity_array(severity, n)
    index = np.full(n, -1, dtype=np.intp)
    for valve_name in VALVES:
        levels = np.asarray(severities[valve_name], dtype=np.float64)
        rows = np.flatnonzero(labels == valve_name)
        if rows.size == 0:
            raise DataError(f"valve must include windows of {valve_name!r}; got none")
        match = np.abs(sev[rows, None] - levels[None, :]) <= 1e-6
        bad = rows[~match.any(axis=1)]
        if bad.size:
            raise ConfigError(
                f"severity[{bad[0]}] of a {valve_name!r} window must be one of that valve's "
                f"training severities {tuple(levels.tolist())} deg; got {float(sev[bad[0]])!r}"
            )
        index[rows] = match.argmax(axis=1)
        missing = [s for i, s in enumerate(levels.tolist()) if not (index[rows] == i).any()]
        if missing:
            raise DataError(
                f"severity: the severity level needs {valve_name!r} windows at every training "
                f"severity {tuple(levels.tolist())} deg; got none at {missing}"
            )
    none_rows = np.flatnonzero(labels == "none")
    bad_none = none_rows[np.isfinite(sev[none_rows])]
    if bad_none.size:
        raise ConfigError(
            f"severity[{bad_none[0]}] of a 'none' window must be nan (no fault); "
            f"got {float(sev[bad_none[0]])!r}"
        )
    return index
