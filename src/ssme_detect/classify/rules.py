r"""From network activations to answers: fault type, class probabilities, severity.

Classifier level
    The Pc and MR networks each give activations :math:`(a_\mathrm{opov},
    a_\mathrm{fpov})`. Their evidence is combined by averaging,
    :math:`\bar a_v = (a_v^{P_c} + a_v^{MR}) / 2`, and the decision is

    .. math::

        \hat v = \begin{cases}
            v & \text{if } \bar a_v \ge 0.5 \text{ and } \bar a_v > \bar a_{v'}, \\
            \text{none} & \text{otherwise (no output reaches 0.5, or a tie)},
        \end{cases}

    with :math:`v'` the other valve. In the paper both networks activate the right node
    (Figs. 6-7); averaging lets one confident network outvote a hesitant one, and the
    single-network decisions are reported beside it so a disagreement stays visible.

Class probabilities
    Reading each combined activation as the probability that its valve is stuck, and
    allowing one fault at a time,

    .. math::

        p_\mathrm{opov} \propto \bar a_o (1 - \bar a_f), \quad
        p_\mathrm{fpov} \propto \bar a_f (1 - \bar a_o), \quad
        p_\mathrm{none} \propto (1 - \bar a_o)(1 - \bar a_f),

    normalised to sum to one. Their arg-max is the decision above (up to exact ties):
    :math:`p_\mathrm{opov} > p_\mathrm{none} \iff \bar a_o > 0.5` and
    :math:`p_\mathrm{opov} > p_\mathrm{fpov} \iff \bar a_o > \bar a_f`.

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

import numpy as np

from ssme_detect.core.validate import check_in_range

__all__ = [
    "EDGE_WEIGHT",
    "FAULT_CLASSES",
    "VALVES",
    "combine",
    "decide",
    "extrapolation",
    "fault_probabilities",
    "weighted_severity",
]

#: The stuck-valve faults, in the order of the classifier-level outputs.
VALVES: tuple[str, str] = ("opov", "fpov")
#: Column order of :func:`fault_probabilities`.
FAULT_CLASSES: tuple[str, str, str] = ("opov", "fpov", "none")
#: Default weight on an extreme training severity that flags extrapolation.
EDGE_WEIGHT = 0.9

_EPS = 1e-12  # keeps the probabilities defined when both activations saturate at 1


def combine(a_pc: np.ndarray, a_mr: np.ndarray) -> np.ndarray:
    r"""Combined classifier-level evidence :math:`\bar a = (a^{P_c} + a^{MR}) / 2`."""
    return 0.5 * (np.asarray(a_pc, dtype=np.float64) + np.asarray(a_mr, dtype=np.float64))


def decide(a: np.ndarray) -> np.ndarray:
    """Fault decision per row of activations ``(n, 2)`` [opov, fpov]: "opov", "fpov", "none"."""
    act = np.asarray(a, dtype=np.float64)
    opov = (act[:, 0] >= 0.5) & (act[:, 0] > act[:, 1])
    fpov = (act[:, 1] >= 0.5) & (act[:, 1] > act[:, 0])
    return np.where(opov, "opov", np.where(fpov, "fpov", "none"))


def fault_probabilities(a: np.ndarray) -> np.ndarray:
    """Probabilities ``(n, 3)`` of [opov, fpov, none] from activations ``(n, 2)``."""
    act = np.clip(np.asarray(a, dtype=np.float64), _EPS, 1.0 - _EPS)
    ao, af = act[:, 0], act[:, 1]
    p = np.stack([ao * (1.0 - af), af * (1.0 - ao), (1.0 - ao) * (1.0 - af)], axis=1)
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
