r"""The two-level neural-network fault classifier of Duyar & Merrill (1992), Fig. 5.

The classifier level says which valve is stuck; the severity level then says how badly,
with the two networks trained for that valve (the other two stay dormant, as in the
paper). See :mod:`~ssme_detect.classify.levels` for how each level is trained and
:mod:`~ssme_detect.classify.rules` for how activations become answers:

.. math::

    \bar a_v = \tfrac12 (a_v^{P_c} + a_v^{MR}), \qquad
    \hat v = v \text{ if } \bar a_v \ge 0.5 \text{ and } \bar a_v > \bar a_{v'}
    \text{ else none}, \qquad
    \hat s = \frac{\sum_i a_i s_i}{\sum_i a_i}.

Examples
--------
.. code-block:: python

    clf = TwoLevelClassifier(seed=0).fit(pc_windows, mr_windows, valve, severity)
    answer = clf.classify(pc_window, mr_window)  # {"predicted": ..., "activations": ...}
    if answer["predicted"] != "none":
        clf.severity(pc_window, mr_window, answer["predicted"])  # {"pc": deg, "mr": deg, ...}
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator

from ssme_detect.classify._checks import check_count, check_severities, check_window
from ssme_detect.classify.levels import (
    CHANNELS,
    NETWORK_NAMES,
    TrainSettings,
    fit_classifier_level,
    fit_severity_level,
)
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import (
    EDGE_WEIGHT,
    VALVES,
    combine,
    decide,
    extrapolation,
    fault_probabilities,
    weighted_severity,
)
from ssme_detect.classify.training import EPOCHS, LEARNING_RATE, TOL, WEIGHT_DECAY, TrainReport
from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_in_range

__all__ = ["SeverityEstimate", "TwoLevelClassifier"]


@dataclass(frozen=True)
class SeverityEstimate:
    """Severity-level answer for a batch of ``n`` windows of one valve.

    Attributes
    ----------
    valve
        "opov" or "fpov": which pair of severity networks answered.
    severities
        The valve's training severities :math:`s_i` in degrees (output order).
    pc, mr
        Weighted severity estimates ``(n,)`` in degrees from the Pc and MR networks.
    activations_pc, activations_mr
        Output activations ``(n, K)``, one column per training severity.
    extrapolation_pc, extrapolation_mr
        ``(n,)`` flags: the estimate sits on an edge of the training range, so the true
        severity may lie at or beyond it (see :func:`~ssme_detect.classify.rules.extrapolation`).
    """

    valve: str
    severities: tuple[float, ...]
    pc: np.ndarray
    mr: np.ndarray
    activations_pc: np.ndarray
    activations_mr: np.ndarray
    extrapolation_pc: np.ndarray
    extrapolation_mr: np.ndarray

    @property
    def extrapolation(self) -> np.ndarray:
        """``(n,)``: either network flags extrapolation."""
        out: np.ndarray = self.extrapolation_pc | self.extrapolation_mr
        return out


class TwoLevelClassifier(BaseEstimator):
    """Stuck-valve classifier: fault type from two networks, severity from two more.

    Parameters
    ----------
    hidden
        Hidden sigmoid units of every network (paper: 20).
    seed
        Seed of the whole fit; each of the six networks draws its own from it.
    epochs, lr, weight_decay, tol
        Training settings of every network (see
        :func:`~ssme_detect.classify.training.train_network`).
    device
        "cpu" or "cuda"; ConfigError at ``fit`` when CUDA is asked for but missing.
    severities_opov, severities_fpov
        Training severities (stuck angles, deg) of each valve, strictly increasing
        (paper: 45, 47, 50 and 53, 57, 59.5); one severity-network output per angle.
    edge_weight
        Weight on an extreme training severity from which an estimate is flagged as a
        possible extrapolation, in [0.5, 1].
    severity_targets
        "one-hot" (the paper: windows at the training severities only) or
        "interpolated" (windows at any severity between them, with barycentric targets;
        see :mod:`~ssme_detect.classify.levels`).

    Attributes
    ----------
    networks_ : dict[str, FeedForward]
        The six trained networks: "pc", "mr" (classifier level) and "pc-opov",
        "pc-fpov", "mr-opov", "mr-fpov" (severity level).
    reports_ : dict[str, TrainReport]
        How the training of each network went.
    severities_ : dict[str, tuple[float, ...]]
        Training severities per valve.
    n_inputs_ : int
        Samples per residual window (paper: 200, 8 s at 0.04 s).
    """

    def __init__(
        self,
        *,
        hidden: int = 20,
        seed: int = 0,
        epochs: int = EPOCHS,
        lr: float = LEARNING_RATE,
        weight_decay: float = WEIGHT_DECAY,
        tol: float = TOL,
        device: str = "cpu",
        severities_opov: tuple[float, ...] = (45.0, 47.0, 50.0),
        severities_fpov: tuple[float, ...] = (53.0, 57.0, 59.5),
        edge_weight: float = EDGE_WEIGHT,
        severity_targets: str = "one-hot",
    ) -> None:
        self.hidden = hidden
        self.seed = seed
        self.epochs = epochs
        self.lr = lr
        self.weight_decay = weight_decay
        self.tol = tol
        self.device = device
        self.severities_opov = severities_opov
        self.severities_fpov = severities_fpov
        self.edge_weight = edge_weight
        self.severity_targets = severity_targets

    # ------------------------------------------------------------------ fitting
    def fit(self, pc_windows: Any, mr_windows: Any, valve: Any, severity: Any) -> Self:
        """Train the six networks.

        Parameters
        ----------
        pc_windows, mr_windows
            Chamber-pressure and mixture-ratio residual windows, ``(n, n_inputs)`` each,
            finite, row ``j`` of both from the same run and time span.
        valve
            ``n`` labels: "opov" or "fpov" (that valve stuck), or "none" (no fault;
            used by the classifier level only, to learn to stay below 0.5).
        severity
            ``n`` stuck angles in degrees: one of the valve's training severities for a
            fault window, NaN for a "none" window.

        Returns
        -------
        TwoLevelClassifier
            ``self``, fitted.
        """
        severities = self._severities()
        seed = check_count("seed", self.seed, minimum=0)
        check_in_range("edge_weight", self.edge_weight, 0.5, 1.0)
        settings = TrainSettings.of(self)
        # severity level first: it checks every argument before any network is trained
        trained = fit_severity_level(
            pc_windows,
            mr_windows,
            valve,
            severity,
            severities,
            seed=seed,
            settings=settings,
            targets=self.severity_targets,
        )
        trained |= fit_classifier_level(pc_windows, mr_windows, valve, seed=seed, settings=settings)
        self._set_fitted(
            {name: trained[name][0] for name in NETWORK_NAMES},
            {name: trained[name][1] for name in NETWORK_NAMES},
        )
        return self

    def _set_fitted(
        self, networks: dict[str, FeedForward], reports: dict[str, TrainReport]
    ) -> None:
        """Install trained networks (from :meth:`fit` or a saved file)."""
        self.networks_ = networks
        self.reports_ = reports
        self.severities_ = self._severities()
        self.n_inputs_ = networks["pc"].n_inputs

    # --------------------------------------------------------------- batch forms
    def predict_activations(self, pc_windows: Any, mr_windows: Any) -> dict[str, np.ndarray]:
        """Classifier-level activations ``{"pc": (n, 2), "mr": (n, 2)}``, [OPOV, FPOV]."""
        pc, mr = self._check_windows(pc_windows, mr_windows, single=False)
        return {"pc": self.networks_["pc"].evaluate(pc), "mr": self.networks_["mr"].evaluate(mr)}

    def predict_proba(self, pc_windows: Any, mr_windows: Any) -> np.ndarray:
        """Probabilities ``(n, 3)`` of [opov, fpov, none] (``rules.FAULT_CLASSES``)."""
        a = self.predict_activations(pc_windows, mr_windows)
        return fault_probabilities(combine(a["pc"], a["mr"]))

    def predict(self, pc_windows: Any, mr_windows: Any) -> np.ndarray:
        """Fault decision per window: "opov", "fpov" or "none" (``rules.decide``)."""
        a = self.predict_activations(pc_windows, mr_windows)
        return decide(combine(a["pc"], a["mr"]))

    def predict_severity(self, pc_windows: Any, mr_windows: Any, valve: str) -> SeverityEstimate:
        """Severity estimates of windows of a stuck ``valve`` ("opov" or "fpov")."""
        if not isinstance(valve, str) or valve not in VALVES:
            raise ConfigError(f"valve must be 'opov' or 'fpov'; got {describe(valve)}")
        windows = dict(zip(CHANNELS, self._check_windows(pc_windows, mr_windows), strict=True))
        levels = self.severities_[valve]
        act = {c: self.networks_[f"{c}-{valve}"].evaluate(windows[c]) for c in CHANNELS}
        return SeverityEstimate(
            valve=valve,
            severities=levels,
            pc=weighted_severity(act["pc"], levels),
            mr=weighted_severity(act["mr"], levels),
            activations_pc=act["pc"],
            activations_mr=act["mr"],
            extrapolation_pc=extrapolation(act["pc"], self.edge_weight),
            extrapolation_mr=extrapolation(act["mr"], self.edge_weight),
        )

    # -------------------------------------------------------------- one window
    def classify(self, pc_window: Any, mr_window: Any) -> dict[str, Any]:
        """Fault type of one pair of residual windows ``(n_inputs,)``.

        Returns
        -------
        dict
            ``"predicted"``: "opov", "fpov" or "none" (the rule of
            :mod:`~ssme_detect.classify.rules`); ``"activations"``: ``{"pc": [a_opov,
            a_fpov], "mr": [a_opov, a_fpov]}``; ``"combined"``: their mean;
            ``"by_network"``: the decision each network alone would give.
        """
        pc, mr = self._check_windows(pc_window, mr_window, single=True)
        a = self.predict_activations(pc, mr)
        both = combine(a["pc"], a["mr"])
        return {
            "predicted": str(decide(both)[0]),
            "activations": {c: a[c][0].tolist() for c in CHANNELS},
            "combined": both[0].tolist(),
            "by_network": {c: str(decide(a[c])[0]) for c in CHANNELS},
        }

    def severity(self, pc_window: Any, mr_window: Any, valve: str) -> dict[str, Any]:
        """Severity of one pair of residual windows of a stuck ``valve``.

        Returns
        -------
        dict
            ``"pc"``, ``"mr"``: weighted estimates in degrees; ``"activations"``:
            ``{"pc": [...], "mr": [...]}`` over ``"severities"``; ``"extrapolation"``:
            True when either estimate sits on an edge of the training range (the true
            severity may lie beyond it; the estimate is not clamped or changed), with
            ``"extrapolation_by_network"`` saying which.
        """
        pc, mr = self._check_windows(pc_window, mr_window, single=True)
        est = self.predict_severity(pc, mr, valve)
        return {
            "valve": est.valve,
            "pc": float(est.pc[0]),
            "mr": float(est.mr[0]),
            "severities": list(est.severities),
            "activations": {
                "pc": est.activations_pc[0].tolist(),
                "mr": est.activations_mr[0].tolist(),
            },
            "extrapolation": bool(est.extrapolation[0]),
            "extrapolation_by_network": {
                "pc": bool(est.extrapolation_pc[0]),
                "mr": bool(est.extrapolation_mr[0]),
            },
        }

    # ----------------------------------------------------------------- helpers
    def _severities(self) -> dict[str, tuple[float, ...]]:
        return {
            "opov": check_severities("severities_opov", self.severities_opov),
            "fpov": check_severities("severities_fpov", self.severities_fpov),
        }

    def _check_windows(
        self, pc_windows: Any, mr_windows: Any, *, single: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        if not hasattr(self, "networks_"):
            raise ConfigError(f"this {type(self).__name__} is not fitted yet; call fit first")
        n = self.n_inputs_
        pre = "" if single else "s"
        pc = check_window(f"pc_window{pre}", pc_windows, n, single=single)
        mr = check_window(f"mr_window{pre}", mr_windows, n, single=single)
        if mr.shape[0] != pc.shape[0]:
            raise DataError(
                f"mr_windows must hold as many windows as pc_windows ({pc.shape[0]}); "
                f"got {mr.shape[0]}"
            )
        return pc, mr
