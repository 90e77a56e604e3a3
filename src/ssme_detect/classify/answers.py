"""What the two-level classifier answers: a fault decision and a severity estimate.

:class:`FaultDecision` (one window per channel) and :class:`Severity` (one window) are
what :meth:`~ssme_detect.classify.TwoLevelClassifier.classify` and
:meth:`~ssme_detect.classify.TwoLevelClassifier.severity` return;
:class:`SeverityEstimate` is the batch form of :meth:`predict_severity`. Each has
``to_dict()`` for JSON. Before 0.3 the one-window answers were dicts of the paper's Pc
and MR channels; reading them by key (``answer["predicted"]``, ``answer["pc"]``) still
works until 0.4, with a DeprecationWarning.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssme_detect.core.dictlike import DeprecatedDictAccess

__all__ = ["FaultDecision", "Severity", "SeverityEstimate"]


@dataclass(frozen=True, eq=False)
class FaultDecision(DeprecatedDictAccess):
    """The classifier level's answer for one window per channel.

    Attributes
    ----------
    predicted
        One of ``faults`` or "none" (the rule of :mod:`~ssme_detect.classify.rules`).
    faults
        The fault classes, in the order of the activations.
    activations
        Per channel, the network's activations ``(K,)``.
    combined
        Their mean over the channels ``(K,)``, on which ``predicted`` is decided.
    by_network
        The decision each channel's network alone would give.
    """

    predicted: str
    faults: tuple[str, ...]
    activations: dict[str, np.ndarray]
    combined: np.ndarray
    by_network: dict[str, str]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values: lists in ``faults`` order."""
        return {
            "predicted": self.predicted,
            "faults": list(self.faults),
            "activations": {c: [float(x) for x in a] for c, a in self.activations.items()},
            "combined": [float(x) for x in self.combined],
            "by_network": dict(self.by_network),
        }

    def _as_dict(self) -> dict[str, Any]:
        return self.to_dict()


@dataclass(frozen=True, eq=False)
class SeverityEstimate:
    """Severity-level answer for a batch of ``n`` windows of one fault.

    Attributes
    ----------
    fault
        The fault class whose severity networks answered.
    severities
        Its training severities :math:`s_i` (output order).
    estimates
        Per channel, the weighted severity estimates ``(n,)``.
    activations
        Per channel, the output activations ``(n, K)``, one column per training severity.
    extrapolation_by_channel
        Per channel, ``(n,)`` flags: the estimate sits on an edge of the training range, so
        the true severity may lie at or beyond it
        (:func:`~ssme_detect.classify.rules.extrapolation`).
    """

    fault: str
    severities: tuple[float, ...]
    estimates: dict[str, np.ndarray]
    activations: dict[str, np.ndarray]
    extrapolation_by_channel: dict[str, np.ndarray]

    @property
    def mean(self) -> np.ndarray:
        """``(n,)``: the estimates averaged over the channels."""
        out: np.ndarray = np.mean(list(self.estimates.values()), axis=0)
        return out

    @property
    def extrapolation(self) -> np.ndarray:
        """``(n,)``: any channel's network flags extrapolation."""
        out: np.ndarray = np.any(list(self.extrapolation_by_channel.values()), axis=0)
        return out

    def row(self, i: int) -> Severity:
        """The answer for window ``i`` alone."""
        return Severity(
            fault=self.fault,
            severities=self.severities,
            estimates={c: float(e[i]) for c, e in self.estimates.items()},
            activations={c: a[i] for c, a in self.activations.items()},
            extrapolation=bool(self.extrapolation[i]),
            extrapolation_by_channel={
                c: bool(x[i]) for c, x in self.extrapolation_by_channel.items()
            },
        )

    def __getattr__(self, name: str) -> Any:
        # the paper's attributes before 0.3: valve, pc, mr, activations_pc, ...
        if name == "valve":
            warnings.warn(
                "SeverityEstimate.valve is deprecated (gone in 0.4); use fault",
                DeprecationWarning,
                stacklevel=2,
            )
            return self.__dict__["fault"]
        for prefix, table in (
            ("activations_", "activations"),
            ("extrapolation_", "extrapolation_by_channel"),
            ("", "estimates"),
        ):
            if name.startswith(prefix) and name.removeprefix(prefix) in self.__dict__.get(
                table, {}
            ):
                warnings.warn(
                    f"SeverityEstimate.{name} is deprecated (gone in 0.4); use "
                    f"{table}[{name.removeprefix(prefix)!r}]",
                    DeprecationWarning,
                    stacklevel=2,
                )
                return self.__dict__[table][name.removeprefix(prefix)]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


@dataclass(frozen=True, eq=False)
class Severity(DeprecatedDictAccess):
    """The severity level's answer for one window per channel of one fault.

    Attributes
    ----------
    fault, severities
        As in :class:`SeverityEstimate`.
    estimates
        Per channel, the weighted severity estimate.
    activations
        Per channel, the activations ``(K,)`` over ``severities``.
    extrapolation
        True when any channel's estimate sits on an edge of the training range (the true
        severity may lie beyond it; the estimate is not clamped or changed).
    extrapolation_by_channel
        Which channels flag it.
    """

    fault: str
    severities: tuple[float, ...]
    estimates: dict[str, float]
    activations: dict[str, np.ndarray]
    extrapolation: bool
    extrapolation_by_channel: dict[str, bool]

    @property
    def mean(self) -> float:
        """The estimates averaged over the channels."""
        return float(np.mean(list(self.estimates.values())))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values."""
        return {
            "fault": self.fault,
            "severities": list(self.severities),
            "estimates": dict(self.estimates),
            "activations": {c: [float(x) for x in a] for c, a in self.activations.items()},
            "extrapolation": self.extrapolation,
            "extrapolation_by_channel": dict(self.extrapolation_by_channel),
        }

    def _as_dict(self) -> dict[str, Any]:
        # the 0.2 dict: valve, one estimate per channel, extrapolation_by_network
        return {
            **self.to_dict(),
            "valve": self.fault,
            "extrapolation_by_network": dict(self.extrapolation_by_channel),
            **self.estimates,
        }
