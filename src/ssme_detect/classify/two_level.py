r"""The two-level neural-network fault classifier of Duyar & Merrill (1992), Fig. 5.

The classifier level says which fault is present; the severity level then says how
badly, with the networks trained for that fault (the others stay dormant, as in the
paper). Residual windows of any number of channels and any fault classes with their
training severities are accepted; the paper's classifier (Pc and MR windows, the stuck
OPOV and FPOV) is :func:`ssme_detect.ssme.classifier.paper_classifier`. See
:mod:`~ssme_detect.classify.levels` for how each level is trained and
:mod:`~ssme_detect.classify.rules` for how activations become answers:

.. math::

    \bar a_v = \frac1C \sum_c a_v^{c}, \qquad
    \hat v = v \text{ if } \bar a_v \ge 0.5 \text{ and } \bar a_v > \bar a_{w}\
    \forall w \ne v \text{ else none}, \qquad
    \hat s = \frac{\sum_i a_i s_i}{\sum_i a_i}.

Examples
--------
.. code-block:: python

    clf = TwoLevelClassifier({"leak": (1.0, 2.0, 4.0), "stuck": (10.0, 50.0)}, seed=0)
    clf.fit({"flow": flow_windows, "level": level_windows}, fault, severity)
    answer = clf.classify({"flow": one_flow_window, "level": one_level_window})
    if answer.predicted != "none":
        clf.severity({"flow": ..., "level": ...}, answer.predicted).estimates  # per channel
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, Self

import numpy as np
from sklearn.base import BaseEstimator

from ssme_detect.classify._checks import (
    check_count,
    check_names,
    check_severities,
    check_windows,
)
from ssme_detect.classify.answers import FaultDecision, Severity, SeverityEstimate
from ssme_detect.classify.levels import (
    Layout,
    TrainSettings,
    check_training,
    fit_classifier_level,
    fit_severity_level,
)
from ssme_detect.classify.networks import FeedForward
from ssme_detect.classify.rules import (
    EDGE_WEIGHT,
    NONE,
    combine,
    decide,
    extrapolation,
    fault_probabilities,
    weighted_severity,
)
from ssme_detect.classify.training import EPOCHS, LEARNING_RATE, TOL, WEIGHT_DECAY, TrainReport
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.validate import check_in_range

__all__ = ["FaultDecision", "Severity", "SeverityEstimate", "TwoLevelClassifier"]

# Before 0.3 the classifier was the paper's only: Pc and MR windows as two positional
# arguments, the valves' severities as two parameters. Those forms still work, with a
# DeprecationWarning, until 0.4 (store.py reads 0.2's files with the same names).
PAPER_CHANNELS = ("pc", "mr")
_PAPER_SEVERITIES = {"opov": (45.0, 47.0, 50.0), "fpov": (53.0, 57.0, 59.5)}


def _warn_paper_form(what: str, stacklevel: int) -> None:
    """Warn at the caller ``stacklevel - 1`` frames up from here (2: who called this)."""
    warnings.warn(
        f"TwoLevelClassifier: {what} is the paper's form before 0.3 and is deprecated (gone "
        "in 0.4); pass the windows as one mapping {channel: windows} and the faults' "
        "severities as severities={fault: (s1, s2, ...)}, or use "
        "ssme_detect.ssme.classifier.paper_classifier()",
        DeprecationWarning,
        stacklevel=stacklevel,
    )


_EXTRA = "takes the windows as one mapping; got {n} more positional arguments than 0.2 had"


class TwoLevelClassifier(BaseEstimator):
    """Fault type from one network per residual channel, severity from one per fault more.

    Parameters
    ----------
    severities
        The fault classes and their training severities, ``{fault: (s_1, ..., s_K)}``
        (each strictly increasing, in the fault's own unit; one severity-network output
        per value). The paper's: ``{"opov": (45, 47, 50), "fpov": (53, 57, 59.5)}`` deg.
        "none" is reserved for windows without a fault.
    channels
        Names of the residual channels, in input order; None takes them from the
        windows given to ``fit`` (a mapping's keys, or "0", "1", ... for an array).
    hidden
        Hidden sigmoid units of every network (paper: 20).
    seed
        Seed of the whole fit; each network draws its own from it.
    epochs, lr, weight_decay, tol
        Training settings of every network (see
        :func:`~ssme_detect.classify.training.train_network`).
    device
        "cpu" or "cuda"; ConfigError at ``fit`` when CUDA is asked for but missing.
    edge_weight
        Weight on an extreme training severity from which an estimate is flagged as a
        possible extrapolation, in [0.5, 1].
    severity_targets
        "one-hot" (the paper: windows at the training severities only) or
        "interpolated" (windows at any severity between them, with barycentric targets;
        see :mod:`~ssme_detect.classify.levels`).
    severities_opov, severities_fpov
        Deprecated (the paper's valves before 0.3): use ``severities``.

    Attributes
    ----------
    channels_ : tuple[str, ...]
        The residual channels.
    faults_ : tuple[str, ...]
        The fault classes, in the order of the classifier-level outputs.
    severities_ : dict[str, tuple[float, ...]]
        Training severities per fault.
    networks_ : dict[str, FeedForward]
        The trained networks: one per channel (classifier level, named as the channel)
        and one per channel and fault, ``"<channel>-<fault>"`` (severity level).
    reports_ : dict[str, TrainReport]
        How the training of each network went.
    n_inputs_ : int
        Samples per residual window (paper: 200, 8 s at 0.04 s).
    """

    def __init__(
        self,
        severities: Mapping[str, tuple[float, ...]] | None = None,
        *,
        channels: tuple[str, ...] | None = None,
        hidden: int = 20,
        seed: int = 0,
        epochs: int = EPOCHS,
        lr: float = LEARNING_RATE,
        weight_decay: float = WEIGHT_DECAY,
        tol: float = TOL,
        device: str = "cpu",
        edge_weight: float = EDGE_WEIGHT,
        severity_targets: str = "one-hot",
        severities_opov: tuple[float, ...] | None = None,
        severities_fpov: tuple[float, ...] | None = None,
    ) -> None:
        self.severities = severities
        self.channels = channels
        self.hidden = hidden
        self.seed = seed
        self.epochs = epochs
        self.lr = lr
        self.weight_decay = weight_decay
        self.tol = tol
        self.device = device
        self.edge_weight = edge_weight
        self.severity_targets = severity_targets
        self.severities_opov = severities_opov
        self.severities_fpov = severities_fpov

    # ------------------------------------------------------------------ fitting
    def fit(self, windows: Any, fault: Any, severity: Any, *legacy: Any) -> Self:
        """Train every network.

        Parameters
        ----------
        windows
            Residual windows per channel: a mapping ``{channel: (n, m)}`` or an array
            ``(n, C, m)`` in ``channels`` order; finite, row ``j`` of every channel from
            the same run and time span.
        fault
            ``n`` labels: a fault class of ``severities`` (that fault present), or
            "none" (no fault; used by the classifier level only, to learn to stay
            below 0.5).
        severity
            ``n`` severities: one of the fault's training severities for a fault window
            (inside their range with ``severity_targets="interpolated"``), NaN for a
            "none" window.

        Returns
        -------
        TwoLevelClassifier
            ``self``, fitted.
        """
        if len(legacy) > 1:
            raise ConfigError("fit " + _EXTRA.format(n=len(legacy) - 1))
        if legacy:  # fit(pc_windows, mr_windows, valve, severity), before 0.3
            _warn_paper_form("fit(pc_windows, mr_windows, valve, severity)", 3)
            windows, fault, severity = {"pc": windows, "mr": fault}, severity, legacy[0]
        if self.channels is not None:
            check_names("channels", self.channels)
        severities = self._severities(paper=bool(legacy), stacklevel=4)
        seed = check_count("seed", self.seed, minimum=0)
        check_in_range("edge_weight", self.edge_weight, 0.5, 1.0)
        settings = TrainSettings.of(self)
        channels, arrays, labels = check_training(windows, fault, self.channels, tuple(severities))
        layout = Layout(channels, tuple(severities))
        # severity level first: it checks the severities before any network is trained
        trained = fit_severity_level(
            arrays,
            labels,
            severity,
            severities,
            layout,
            seed=seed,
            settings=settings,
            targets=self.severity_targets,
        )
        trained |= fit_classifier_level(arrays, labels, layout, seed=seed, settings=settings)
        self._set_fitted(
            layout,
            severities,
            {name: trained[name][0] for name in layout.names},
            {name: trained[name][1] for name in layout.names},
        )
        return self

    def _set_fitted(
        self,
        layout: Layout,
        severities: Mapping[str, tuple[float, ...]],
        networks: dict[str, FeedForward],
        reports: dict[str, TrainReport],
    ) -> None:
        """Install trained networks (from :meth:`fit` or a saved file)."""
        self.channels_ = layout.channels
        self.faults_ = layout.faults
        self.severities_ = dict(severities)
        self.networks_ = networks
        self.reports_ = reports
        self.n_inputs_ = networks[layout.channels[0]].n_inputs

    # --------------------------------------------------------------- batch forms
    def predict_activations(self, windows: Any, *legacy: Any) -> dict[str, np.ndarray]:
        """Classifier-level activations per channel, ``{channel: (n, K)}`` in ``faults_`` order."""
        return self._activations(self._check_windows(windows, legacy, single=False))

    def predict_proba(self, windows: Any, *legacy: Any) -> np.ndarray:
        """Probabilities ``(n, K + 1)`` of [``faults_``..., "none"] (``fault_probabilities``)."""
        a = self._activations(self._check_windows(windows, legacy, single=False))
        return fault_probabilities(combine(*a.values()), self.faults_)

    def predict(self, windows: Any, *legacy: Any) -> np.ndarray:
        """Fault decision per window: one of ``faults_`` or "none" (``rules.decide``)."""
        a = self._activations(self._check_windows(windows, legacy, single=False))
        return decide(combine(*a.values()), self.faults_)

    def _activations(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {c: self.networks_[c].evaluate(arrays[c]) for c in self.channels_}

    def predict_severity(self, windows: Any, fault: Any, *legacy: Any) -> SeverityEstimate:
        """Severity estimates of windows of a present ``fault`` (one of ``faults_``)."""
        # predict_severity(pc_windows, mr_windows, valve), before 0.3
        arrays, fault = self._windows_and_fault("predict_severity", windows, fault, legacy)
        self._check_fault(fault)
        levels = self.severities_[fault]
        act = {c: self.networks_[f"{c}-{fault}"].evaluate(arrays[c]) for c in self.channels_}
        return SeverityEstimate(
            fault=fault,
            severities=levels,
            estimates={c: weighted_severity(a, levels) for c, a in act.items()},
            activations=act,
            extrapolation_by_channel={
                c: extrapolation(a, self.edge_weight) for c, a in act.items()
            },
        )

    # -------------------------------------------------------------- one window
    def classify(self, window: Any, *legacy: Any) -> FaultDecision:
        """Fault type of one window per channel (``{channel: (m,)}`` or ``(C, m)``)."""
        arrays = self._check_windows(window, legacy, single=True)
        a = self._activations(arrays)
        both = combine(*a.values())
        return FaultDecision(
            predicted=str(decide(both, self.faults_)[0]),
            faults=self.faults_,
            activations={c: a[c][0] for c in self.channels_},
            combined=both[0],
            by_network={c: str(decide(a[c], self.faults_)[0]) for c in self.channels_},
        )

    def severity(self, window: Any, fault: Any, *legacy: Any) -> Severity:
        """Severity of one window per channel of a present ``fault``."""
        # severity(pc_window, mr_window, valve), before 0.3
        arrays, fault = self._windows_and_fault("severity", window, fault, legacy, single=True)
        return self.predict_severity(arrays, fault).row(0)

    # ----------------------------------------------------------------- helpers
    def _severities(
        self, *, paper: bool = False, stacklevel: int = 3
    ) -> dict[str, tuple[float, ...]]:
        old = {"opov": self.severities_opov, "fpov": self.severities_fpov}
        given = {k: v for k, v in old.items() if v is not None}
        if self.severities is not None:
            if given:
                raise ConfigError(
                    "severities and the deprecated severities_opov/severities_fpov cannot be "
                    f"given together; got both (severities={describe(self.severities)})"
                )
            if not isinstance(self.severities, Mapping) or not self.severities:
                raise ConfigError(
                    "severities must map each fault class to its training severities, "
                    f"{{fault: (s1, s2, ...)}}; got {describe(self.severities)}"
                )
            out = {}
            for k, v in self.severities.items():
                if not isinstance(k, str) or not k or k == NONE:
                    raise ConfigError(
                        f"severities: a fault class must be a non-empty name other than "
                        f"'none'; got {describe(k)}"
                    )
                out[k] = check_severities(f"severities[{k!r}]", v)
            return out
        if not (paper or given):
            raise ConfigError(
                "severities must be given: the fault classes and their training severities, "
                "{fault: (s1, s2, ...)}; got None"
            )
        if given:
            _warn_paper_form("severities_opov / severities_fpov", stacklevel)
        return {
            v: check_severities(f"severities_{v}", old[v] if old[v] is not None else default)
            for v, default in _PAPER_SEVERITIES.items()
        }

    def _check_fault(self, fault: Any) -> None:
        if not isinstance(fault, str) or fault not in self.faults_:
            raise ConfigError(
                f"fault must be one of {', '.join(map(repr, self.faults_))}; got {describe(fault)}"
            )

    def _windows_and_fault(
        self,
        method: str,
        windows: Any,
        fault: Any,
        legacy: tuple[Any, ...],
        *,
        single: bool = False,
    ) -> tuple[dict[str, np.ndarray], Any]:
        """The windows and the fault of ``method(windows, fault)`` or of the 0.2 form
        ``method(pc, mr, valve)`` (then ``fault`` is the MR windows, ``legacy`` the valve)."""
        if len(legacy) > 1:
            raise ConfigError(f"{method} " + _EXTRA.format(n=len(legacy) - 1))
        if legacy:
            # this -> _check_windows -> _warn_paper_form: one frame deeper than a direct call
            return self._check_windows(windows, (fault,), single=single, depth=1), legacy[0]
        return self._check_windows(windows, (), single=single), fault

    def _check_windows(
        self, windows: Any, legacy: tuple[Any, ...], *, single: bool, depth: int = 0
    ) -> dict[str, np.ndarray]:
        if not hasattr(self, "networks_"):
            raise ConfigError(f"this {type(self).__name__} is not fitted yet; call fit first")
        name = "window" if single else "windows"
        if legacy:  # (pc_window(s), mr_window(s)), before 0.3
            if len(legacy) != 1 or self.channels_ != PAPER_CHANNELS:
                raise ConfigError(
                    f"{name} must be one mapping {{channel: {name}}} of the channels "
                    f"{list(self.channels_)}; got {1 + len(legacy)} positional arrays"
                )
            # this -> _check_windows [-> _windows_and_fault] -> the public method -> the user
            _warn_paper_form("passing the Pc and MR windows as two arguments", 4 + depth)
            windows = {"pc": windows, "mr": legacy[0]}
        _, arrays = check_windows(name, windows, self.channels_, self.n_inputs_, single=single)
        return arrays
