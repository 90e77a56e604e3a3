r"""From network activations to answers: fault type, class probabilities, severity.

A classifier of :math:`K` fault classes :math:`v_1, \dots, v_K` has, per residual
channel :math:`c`, a network whose outputs are activations :math:`a^c_v \in (0, 1)`, one
per fault class. The paper (Duyar & Merrill 1992) has two channels (Pc and MR) and two
classes (the stuck OPOV and FPOV); nothing below depends on those numbers.

Classifier level
    The channels' evidence is combined by averaging,
    :math:`\bar a_v = \frac1C \sum_c a^c_v`, and the decision is

    .. math::

        \hat v = \begin{cases}
            v & \text{if } \bar a_v \ge 0.5 \text{ and } \bar a_v > \bar a_{w}
                \ \forall w \ne v, \\
            \text{none} & \text{otherwise (no output reaches 0.5, or a tie)}.
        \end{cases}

    In the paper both networks activate the right node (Figs. 6-7); averaging lets one
    confident network outvote a hesitant one, and the single-network decisions are
    reported beside it so a disagreement stays visible.

Class probabilities
    Reading each combined activation as the probability that its fault is present, and
    allowing one fault at a time,

    .. math::

        p_v \propto \bar a_v \prod_{w \ne v} (1 - \bar a_w), \qquad
        p_\mathrm{none} \propto \prod_w (1 - \bar a_w),

    normalised to sum to one. Their arg-max is the decision above (up to exact ties):
    :math:`p_v > p_\mathrm{none} \iff \bar a_v > 0.5` and :math:`p_v > p_w \iff
    \bar a_v > \bar a_w`, since :math:`p_v / p_w = \bar a_v (1 - \bar a_w) / (\bar a_w
    (1 - \bar a_v))`.

Severity level
    A severity network has one output per training severity :math:`s_i`; the estimate is
    the activation-weighted average (the paper's 55.5 deg for a true 55 deg):

    .. math::  \hat s = \frac{\sum_i a_i s_i}{\sum_i a_i}.

    :math:`\hat s` always lies in :math:`[s_1, s_K]`, so a severity outside the training
    range cannot be reported as such. It is flagged instead: ``extrapolation`` is set when
    the normalised weight :math:`w_i = a_i / \sum_j a_j` of an extreme severity
    (:math:`s_1` or :math:`s_K`) is at least ``edge_weight`` (0.9 by default). Then the
    network sees an edge pattern and nothing of the inner severities, so the true value
    may lie at or beyond that edge; the estimate is returned unclamped and unchanged.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_in_range

__all__ = [
    "EDGE_WEIGHT",
    "NONE",
    "PAPER_NAMES",
    "combine",
    "decide",
    "extrapolation",
    "fault_probabilities",
    "paper_name",
    "weighted_severity",
]

#: The label of "no fault" in every answer.
NONE = "none"
#: Default weight on an extreme training severity that flags extrapolation.
EDGE_WEIGHT = 0.9

_EPS = 1e-12  # keeps the probabilities defined when activations saturate at 1

# The paper's stuck valves: the fault names ``decide`` assumed before 0.3 (deprecated).
_PAPER_VALVES = ("opov", "fpov")
#: The paper's names the classify package exported before 0.3 (deprecated, gone in 0.4).
PAPER_NAMES: dict[str, tuple[str, ...]] = {
    "VALVES": _PAPER_VALVES,
    "FAULT_CLASSES": (*_PAPER_VALVES, NONE),
    "NETWORK_NAMES": ("pc", "mr", "pc-opov", "pc-fpov", "mr-opov", "mr-fpov"),
}


def paper_name(module: str, name: str) -> tuple[str, ...]:
    """The deprecated ``module.name`` of :data:`PAPER_NAMES`, with a warning at the caller of
    the module's ``__getattr__`` (AttributeError for any other name)."""
    if name not in PAPER_NAMES:
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    warnings.warn(
        f"{module}.{name} is deprecated (gone in 0.4): a classifier's channels and faults are "
        "its own (TwoLevelClassifier.channels_, .faults_); the paper's are in "
        "ssme_detect.ssme.classifier",
        DeprecationWarning,
        stacklevel=3,
    )
    return PAPER_NAMES[name]


def __getattr__(name: str) -> Any:
    if name == "NETWORK_NAMES":  # never a name of this module
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return paper_name(__name__, name)


def combine(*activations: np.ndarray) -> np.ndarray:
    r"""Combined classifier-level evidence :math:`\bar a = \frac1C \sum_c a^c`.

    Parameters
    ----------
    *activations
        One array of activations ``(n, K)`` per channel, all of one shape.
    """
    if not activations:
        raise ConfigError("combine needs the activations of at least one channel; got none")
    arrays = [np.asarray(a, dtype=np.float64) for a in activations]
    if any(a.shape != arrays[0].shape for a in arrays):
        raise DataError(
            "combine needs activations of one shape per channel; got "
            + ", ".join(str(a.shape) for a in arrays)
        )
    out: np.ndarray = np.mean(arrays, axis=0)
    return out


def _fault_names(faults: Sequence[str] | None, k: int) -> tuple[str, ...]:
    if faults is None:
        if k != len(_PAPER_VALVES):
            raise ConfigError(f"faults must name the {k} fault classes (columns); got None")
        warnings.warn(
            "decide/fault_probabilities without faults= assume the paper's ('opov', 'fpov'); "
            "pass faults= (this default goes in 0.4)",
            DeprecationWarning,
            stacklevel=3,
        )
        return _PAPER_VALVES
    names = tuple(faults)
    if len(names) != k:
        raise ConfigError(
            f"faults must name the {k} columns of the activations; got {describe(faults)}"
        )
    return names


def decide(a: np.ndarray, faults: Sequence[str] | None = None) -> np.ndarray:
    """Fault decision per row of activations ``(n, K)``: one of ``faults``, or "none".

    Parameters
    ----------
    a
        Combined activations, one column per fault class.
    faults
        The ``K`` fault names, in column order.
    """
    act = np.asarray(a, dtype=np.float64)
    names = _fault_names(faults, act.shape[1])
    best = np.argmax(act, axis=1)
    top = act[np.arange(act.shape[0]), best]
    others = np.where(np.eye(act.shape[1], dtype=bool)[best], -np.inf, act)
    unique = top > others.max(axis=1) if act.shape[1] > 1 else np.ones(act.shape[0], bool)
    fault = (top >= 0.5) & unique
    labels = np.asarray(names, dtype=object)[best]
    out: np.ndarray = np.where(fault, labels, NONE).astype(str)
    return out


def fault_probabilities(a: np.ndarray, faults: Sequence[str] | None = None) -> np.ndarray:
    """Probabilities ``(n, K + 1)`` of [faults..., none] from activations ``(n, K)``.

    ``faults`` only checks the column count (it names the columns of the answer).
    """
    act = np.clip(np.asarray(a, dtype=np.float64), _EPS, 1.0 - _EPS)
    _fault_names(faults, act.shape[1])
    # in logs, so that many saturated classes do not underflow the products
    log_miss = np.log1p(-act)
    total = log_miss.sum(axis=1, keepdims=True)
    logp = np.concatenate([np.log(act) + total - log_miss, total], axis=1)
    p = np.exp(logp - logp.max(axis=1, keepdims=True))
    out: np.ndarray = p / p.sum(axis=1, keepdims=True)
    return out


def weighted_severity(a: np.ndarray, severities: tuple[float, ...]) -> np.ndarray:
    r"""Activation-weighted severity :math:`\sum_i a_i s_i / \sum_i a_i` per row ``(n, K)``."""
    act = np.asarray(a, dtype=np.float64)
    out: np.ndarray = act @ np.asarray(severities, dtype=np.float64) / act.sum(axis=1)
    return out


def extrapolation(a: np.ndarray, edge_weight: float = EDGE_WEIGHT) -> np.ndarray:
    """Per row ``(n, K)``: True when an extreme severity holds ``>= edge_weight`` of the weight."""
    edge = check_in_range("edge_weight", edge_weight, 0.5, 1.0)
    act = np.asarray(a, dtype=np.float64)
    w = act / act.sum(axis=1, keepdims=True)
    flagged: np.ndarray = (w[:, 0] >= edge) | (w[:, -1] >= edge)
    return flagged
