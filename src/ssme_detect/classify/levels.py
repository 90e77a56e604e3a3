r"""Training the two levels of the classifier (Duyar & Merrill 1992, Fig. 5).

A classifier reads residual windows of :math:`C` channels and knows :math:`K` fault
classes, each with its training severities (the paper: channels Pc and MR, faults the
stuck OPOV and FPOV, three stuck angles each). Its networks are laid out by a
:class:`Layout`.

Classifier level
    One network per channel, fed that channel's residual window, with one output per
    fault class. A window of fault :math:`v` has target 1 on :math:`v`'s node and 0 on
    the others; a window without a fault (label "none") has target 0 on all. The paper
    trains on the fault scenarios only and leaves "no fault" to the detector upstream;
    the optional "none" windows teach the networks to stay below 0.5 on fault-free
    residuals.

Severity level
    One network per channel and fault class, "<channel>-<fault>", with one output per
    training severity of its fault, trained only on the windows of that fault with
    one-hot targets on the severity of the window (``targets="one-hot"``, the paper).
    With ``targets="interpolated"`` (beyond the paper) a window may have any severity
    :math:`s` between two anchors :math:`s_i \le s \le s_{i+1}`, and its target is the
    pair of barycentric weights

    .. math::  t_i = \frac{s_{i+1} - s}{s_{i+1} - s_i}, \qquad t_{i+1} = 1 - t_i,

    so that the activation-weighted average :math:`\sum_i t_i s_i / \sum_i t_i` of the
    targets is :math:`s` itself: trained on intermediate severities, the readout is
    calibrated between the anchors instead of following whatever the residual features
    do there.

Each network gets its own seed, drawn from ``seed`` and the network's position in
:attr:`Layout.names` through :class:`numpy.random.SeedSequence`, so the networks start
from independent weights and the whole fit is reproducible from one integer.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ssme_detect.classify._checks import check_count, check_labels, check_names, check_windows
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import NONE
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
    "Layout",
    "TrainSettings",
    "fit_classifier_level",
    "fit_severity_level",
    "network_seed",
]


@dataclass(frozen=True)
class Layout:
    """The networks of a two-level classifier: one per channel, one per channel and fault.

    Attributes
    ----------
    channels
        Residual channels, in input order.
    faults
        Fault classes, in the order of the classifier-level outputs.
    """

    channels: tuple[str, ...]
    faults: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", check_names("channels", self.channels))
        object.__setattr__(self, "faults", check_names("faults", self.faults, forbidden=(NONE,)))
        names = self.names
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise ConfigError(
                f"channels {list(self.channels)} and faults {list(self.faults)} give two "
                f"networks the name {dup!r}; rename one"
            )

    @property
    def classifier_networks(self) -> tuple[str, ...]:
        """The classifier-level networks, one per channel (named as the channel)."""
        return self.channels

    @property
    def severity_networks(self) -> tuple[str, ...]:
        """The severity-level networks, ``"<channel>-<fault>"``."""
        return tuple(f"{c}-{v}" for c in self.channels for v in self.faults)

    @property
    def names(self) -> tuple[str, ...]:
        """Every network: the classifier level, then the severity level."""
        return self.classifier_networks + self.severity_networks

    def seed(self, seed: int, name: str) -> int:
        """Seed of network ``name`` in a fit seeded by ``seed`` (:func:`network_seed`)."""
        if name not in self.names:
            raise ConfigError(f"name must be one of {', '.join(self.names)}; got {describe(name)}")
        return network_seed(seed, self.names.index(name))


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


def network_seed(seed: int, index: int) -> int:
    """Seed of the ``index``-th network (of :attr:`Layout.names`) in a fit seeded by ``seed``."""
    s = check_count("seed", seed, minimum=0)
    i = check_count("index", index, minimum=0)
    seq = np.random.SeedSequence([s, i])
    return int(seq.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def fit_classifier_level(
    windows: Mapping[str, np.ndarray],
    fault: np.ndarray,
    layout: Layout,
    *,
    seed: int = 0,
    settings: TrainSettings | None = None,
) -> Trained:
    """Train the classifier-level networks, one per channel, one output per fault class.

    Parameters
    ----------
    windows
        Residual windows ``(n, m)`` per channel of ``layout`` (see
        :func:`check_training`).
    fault
        ``n`` labels: one of ``layout.faults``, or "none" (no fault).
    layout
        The classifier's channels and fault classes.
    seed
        Seed of the whole classifier (see :meth:`Layout.seed`).
    settings
        Training settings; defaults of :class:`TrainSettings` when None.

    Returns
    -------
    dict
        ``{channel: (net, report)}``.
    """
    cfg = settings or TrainSettings()
    targets = np.stack([fault == v for v in layout.faults], axis=1).astype(np.float64)
    return {
        c: cfg.train(windows[c], targets, layout.seed(seed, c)) for c in layout.classifier_networks
    }


def check_training(
    windows: Any, fault: Any, layout_channels: Sequence[str] | None, faults: Sequence[str]
) -> tuple[tuple[str, ...], dict[str, np.ndarray], np.ndarray]:
    """Validated ``(channels, windows, fault)``: windows of one width, a label per window.

    ``windows`` is a mapping ``{channel: (n, m)}`` or an array ``(n, C, m)`` (see
    :func:`~ssme_detect.classify._checks.check_windows`); ``fault`` holds ``n`` labels,
    each one of ``faults`` or "none".
    """
    channels, arrays = check_windows("windows", windows, layout_channels)
    n = arrays[channels[0]].shape[0]
    labels = check_labels("fault", fault, (*faults, NONE), n=n)
    return channels, arrays, labels


def fit_severity_level(
    windows: Mapping[str, np.ndarray],
    fault: np.ndarray,
    severity: Any,
    severities: Mapping[str, tuple[float, ...]],
    layout: Layout,
    *,
    seed: int = 0,
    settings: TrainSettings | None = None,
    targets: str = "one-hot",
) -> Trained:
    """Train the severity-level networks, one per channel and fault class.

    Parameters
    ----------
    windows, fault, layout
        As in :func:`fit_classifier_level`; windows labelled "none" are not used.
    severity
        ``n`` severities (in each fault's own unit); that of a fault window must be one
        of that fault's training severities (within 1e-6) with ``targets="one-hot"``,
        inside them with ``"interpolated"``; that of a "none" window NaN.
    severities
        Training severities per fault, e.g. ``{"opov": (45.0, 47.0, 50.0), ...}``;
        every one of them needs at least one window.
    targets
        "one-hot" (the paper: every severity is a training severity) or
        "interpolated" (any severity inside the anchors, barycentric targets).

    Returns
    -------
    dict
        ``{"<channel>-<fault>": (net, report)}``.
    """
    if targets not in ("one-hot", "interpolated"):
        raise ConfigError(f"targets must be 'one-hot' or 'interpolated'; got {describe(targets)}")
    if targets == "one-hot":
        index = _severity_index(severity, fault, severities)
        target_of = {v: np.eye(len(severities[v]))[index[fault == v]] for v in layout.faults}
    else:
        target_of = _interpolated_targets(severity, fault, severities)
    cfg = settings or TrainSettings()
    out: Trained = {}
    for v in layout.faults:
        rows = fault == v
        for c in layout.channels:
            name = f"{c}-{v}"
            out[name] = cfg.train(windows[c][rows], target_of[v], layout.seed(seed, name))
    return out


def _severity_array(severity: Any, n: int) -> np.ndarray:
    """``severity`` as ``n`` floats (one per window), or a DataError saying why."""
    try:
        sev = np.asarray(severity, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(
            f"severity must hold {n} severities (one per window); got {describe(severity)}"
        ) from None
    if sev.shape != (n,):
        raise DataError(
            f"severity must hold {n} severities (one per window); got shape {sev.shape}"
        )
    return sev


def _interpolated_targets(
    severity: Any, labels: np.ndarray, severities: Mapping[str, tuple[float, ...]]
) -> dict[str, np.ndarray]:
    """Barycentric targets of each fault's windows between its anchor severities."""
    n = labels.shape[0]
    sev = _severity_array(severity, n)
    out = {}
    for fault_name in severities:
        anchors = np.asarray(severities[fault_name], dtype=np.float64)
        rows = np.flatnonzero(labels == fault_name)
        if rows.size == 0:
            raise DataError(f"fault must include windows of {fault_name!r}; got none")
        s = sev[rows]
        bad = rows[~((s >= anchors[0] - 1e-9) & (s <= anchors[-1] + 1e-9))]
        if bad.size:
            raise ConfigError(
                f"severity[{bad[0]}] of a {fault_name!r} window must lie inside the anchors "
                f"[{anchors[0]:g}, {anchors[-1]:g}]; got {float(sev[bad[0]])!r}"
            )
        t = np.zeros((rows.size, anchors.size))
        i = np.clip(np.searchsorted(anchors, s, side="right") - 1, 0, anchors.size - 2)
        w = (anchors[i + 1] - s) / (anchors[i + 1] - anchors[i])
        w = np.clip(w, 0.0, 1.0)
        t[np.arange(rows.size), i] = w
        t[np.arange(rows.size), i + 1] = 1.0 - w
        out[fault_name] = t
    return out


def _severity_index(
    severity: Any, labels: np.ndarray, severities: Mapping[str, tuple[float, ...]]
) -> np.ndarray:
    """Index of each fault window's severity in its fault's training severities (-1: none)."""
    n = labels.shape[0]
    sev = _severity_array(severity, n)
    index = np.full(n, -1, dtype=np.intp)
    for fault_name in severities:
        levels = np.asarray(severities[fault_name], dtype=np.float64)
        rows = np.flatnonzero(labels == fault_name)
        if rows.size == 0:
            raise DataError(f"fault must include windows of {fault_name!r}; got none")
        match = np.abs(sev[rows, None] - levels[None, :]) <= 1e-6
        bad = rows[~match.any(axis=1)]
        if bad.size:
            raise ConfigError(
                f"severity[{bad[0]}] of a {fault_name!r} window must be one of that fault's "
                f"training severities {tuple(levels.tolist())}; got {float(sev[bad[0]])!r}"
            )
        index[rows] = match.argmax(axis=1)
        missing = [s for i, s in enumerate(levels.tolist()) if not (index[rows] == i).any()]
        if missing:
            raise DataError(
                f"severity: the severity level needs {fault_name!r} windows at every training "
                f"severity {tuple(levels.tolist())}; got none at {missing}"
            )
    none_rows = np.flatnonzero(labels == NONE)
    bad_none = none_rows[np.isfinite(sev[none_rows])]
    if bad_none.size:
        raise ConfigError(
            f"severity[{bad_none[0]}] of a 'none' window must be nan (no fault); "
            f"got {float(sev[bad_none[0]])!r}"
        )
    return index
