r"""The diagnosis level: every fault mode of the engine, "unknown", severity with an interval.

Beyond the paper's two stuck valves, :class:`FaultDiagnoser` answers for every fault
mode it was trained on, in operation (any onset, any profile):

1. **Detection and window** -- no alarm is "none"; an alarm whose window is not yet
   complete is "pending" (:class:`~ssme_detect.classify.windows.AlarmWindows`).
2. **Evidence** -- valve deficits and hypothesis-fit features of the window
   (:mod:`~ssme_detect.ssme.evidence`), standardised and compressed,
   :math:`z = \operatorname{asinh}((x - \mu)/\sigma)`, so that a gross fault does not
   dominate the scale.
3. **Mode** -- a feedforward network like the paper's (sigmoid hidden units, one
   output per mode) gives activations :math:`a_k`. Its outputs are a softmax trained on
   the cross-entropy, not the paper's sigmoids on the squared error: with twelve modes
   that was the better of the two on the random-profile test (``ssme-detect
   diagnosis``), and the activations are probabilities. The answer is
   :math:`\arg\max_k a_k`, unless the Mahalanobis gate
   (:class:`~ssme_detect.classify.openset.MahalanobisGate`) finds :math:`z` far from
   every trained mode: then it is "unknown". Modes whose activation is at least half
   the winner's are reported as ``alternatives``, and so is the stuck (frozen) twin of
   a frozen (stuck) valve whenever the command never went below the held position in
   the window (:func:`~ssme_detect.ssme.evidence.stuck_or_frozen`): then the two
   leave exactly the same trace, and the diagnosis says so.
4. **Severity** -- the mode's :class:`~ssme_detect.classify.ensemble.SeverityEnsemble`
   (model-based base estimate plus learned correction) with its conformal interval.
   An estimate outside the magnitudes the mode was trained on (their sizes, for a
   signed magnitude such as a bias) is flagged ``extrapolation`` and never clamped.
   For a frozen valve the "severity" is the position it holds [deg].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.classify.ensemble import SeverityEnsemble
from ssme_detect.classify.openset import MahalanobisGate
from ssme_detect.classify.training import train_network
from ssme_detect.classify.windows import AlarmWindows
from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.engine_residuals import EngineResiduals
from ssme_detect.ssme.evidence import (
    Evidence,
    base_estimate,
    component_of,
    gather_evidence,
    stuck_or_frozen,
)

__all__ = ["Diagnosis", "FaultDiagnoser"]


@dataclass(frozen=True)
class Diagnosis:
    """The diagnosis of one record.

    Attributes
    ----------
    label
        A trained mode, or ``"none"`` (no alarm), ``"pending"`` (alarm, window not yet
        complete) or ``"unknown"`` (a fault unlike every trained mode).
    component
        The part the mode names (``"opov"``, ``"pc_psia"`` ...), or None.
    activations
        Mode-network probability per trained mode (empty without a window).
    alternatives
        Other modes with at least half the winner's activation.
    severity, interval
        Magnitude estimate and its conformal interval (None without one).
    unit
        Unit of the magnitude.
    extrapolation
        The estimate lies outside the magnitudes the mode was trained on.
    alarm, onset
        Alarm sample and GLR onset estimate (-1 without an alarm).
    distance
        The gate's distance :math:`D(z)` to the nearest trained mode (NaN without a
        window).
    nearest
        The mode network's choice, also for an "unknown" window (None without a
        window). An "unknown" window still gets that mode's severity, flagged
        ``extrapolation`` (it lies outside everything trained, so its interval carries
        no guarantee): a stuck angle beyond the training range is typically unknown.
    """

    label: str
    component: str | None
    activations: Mapping[str, float]
    alternatives: tuple[str, ...]
    severity: float | None
    interval: tuple[float, float] | None
    unit: str
    extrapolation: bool
    alarm: int
    onset: int
    distance: float
    nearest: str | None = None


class FaultDiagnoser:
    """Diagnosis level over every trained fault mode (module docstring).

    Parameters
    ----------
    seed
        Seed of every network (mode network and ensemble members).
    hidden
        Hidden units of the mode network.
    epochs, weight_decay, lr
        Training of the mode network (:func:`~ssme_detect.classify.training.train_network`).
    gate_alpha
        Probability that a window of a trained mode is called "unknown".
    interval_alpha
        Miscoverage of the severity intervals (0.1: 90 % intervals).
    n_members
        Networks per severity ensemble.
    """

    def __init__(
        self,
        *,
        seed: int = 0,
        hidden: int = 32,
        epochs: int = 1500,
        weight_decay: float = 1e-4,
        lr: float = 0.01,
        gate_alpha: float = 0.02,
        interval_alpha: float = 0.1,
        n_members: int = 5,
    ) -> None:
        self.seed = seed
        self.hidden = hidden
        self.epochs = epochs
        self.weight_decay = weight_decay
        self.lr = lr
        self.gate_alpha = gate_alpha
        self.interval_alpha = interval_alpha
        self.n_members = n_members

    # -- training --------------------------------------------------------------------
    def fit(
        self,
        train: Evidence,
        labels: Sequence[str],
        magnitudes: Sequence[float] | np.ndarray,
        calibration: Evidence,
        cal_labels: Sequence[str],
        cal_magnitudes: Sequence[float] | np.ndarray,
        *,
        front_end: AlarmWindows,
        linked: LinkedModel,
        units: Mapping[str, str] | None = None,
    ) -> FaultDiagnoser:
        """Train on the windows of ``train``; calibrate gate and intervals on ``calibration``.

        ``labels`` and ``magnitudes`` are aligned with ``train``'s rows (NaN for a mode
        without a magnitude), and likewise for the calibration windows, which must be
        separate draws (the conformal guarantees rest on it).
        """
        y, mag = _aligned("labels", labels, "magnitudes", magnitudes, len(train))
        yc, magc = _aligned(
            "cal_labels", cal_labels, "cal_magnitudes", cal_magnitudes, len(calibration)
        )
        modes = tuple(sorted(set(y)))
        if len(modes) < 2:
            raise DataError(f"labels must hold at least two modes; got {list(modes)}")
        unseen = sorted(set(yc) - set(modes))
        if unseen:
            raise DataError(f"cal_labels hold modes absent from labels: {unseen}")
        need = int(np.ceil((1.0 - self.interval_alpha) / self.interval_alpha))
        for mode in modes:
            n_cal = sum(lab == mode for lab in yc)
            has_mag = bool(np.isfinite(mag[[lab == mode for lab in y]]).any())
            if has_mag and n_cal < need:
                raise DataError(
                    f"cal_labels hold {n_cal} windows of {mode!r}; its "
                    f"{1 - self.interval_alpha:.0%} interval needs at least {need} (draw more "
                    "calibration runs)"
                )
        self.modes_ = modes
        self.front_end_ = front_end
        self.linked_ = linked
        self.units_ = dict(units or {})
        x = train.features
        self.feature_mean_ = x.mean(axis=0)
        sd = x.std(axis=0)
        self.feature_sd_ = np.where(sd > 0, sd, 1.0)
        z, zc = self._z(x), self._z(calibration.features)
        k = np.array([modes.index(lab) for lab in y])
        kc = np.array([modes.index(lab) for lab in yc])
        self.network_, self.report_ = train_network(
            z,
            np.eye(len(modes))[k],
            hidden=self.hidden,
            seed=self.seed,
            epochs=self.epochs,
            lr=self.lr,
            weight_decay=self.weight_decay,
            tol=0.0,
            output="softmax",
        )
        self.gate_ = MahalanobisGate(self.gate_alpha).fit(z, k, zc, kc)
        self.ensembles_: dict[str, SeverityEnsemble] = {}
        self.ranges_: dict[str, tuple[float, float]] = {}
        self.signed_: set[str] = set()
        for j, mode in enumerate(modes):
            sel, selc = k == j, kc == j
            if not np.isfinite(mag[sel]).any():
                continue  # a mode without a magnitude
            if not (np.isfinite(mag[sel]).all() and np.isfinite(magc[selc]).all()):
                raise DataError(f"magnitudes of {mode!r} must be all finite or all NaN")
            base = base_estimate(mode, train)[sel]
            base_c = base_estimate(mode, calibration)[selc]
            self.ensembles_[mode] = SeverityEnsemble(
                n_members=self.n_members, alpha=self.interval_alpha, seed=self.seed + 1 + j
            ).fit(z[sel], mag[sel], base, zc[selc], magc[selc], base_c)
            m = mag[sel]
            if m.min() < 0.0 < m.max():  # a signed magnitude: its size has the range
                m = np.abs(m)
                self.signed_.add(mode)
            self.ranges_[mode] = (float(m.min()), float(m.max()))
        return self

    # -- answers ---------------------------------------------------------------------
    def diagnose(self, res: EngineResiduals) -> list[Diagnosis]:
        """One :class:`Diagnosis` per record of ``res`` (residuals of eq. 12)."""
        self._check_fitted()
        if not isinstance(res, EngineResiduals):
            raise ConfigError(f"res must be EngineResiduals; got {describe(res)}")
        return self.diagnose_evidence(gather_evidence(res, self.front_end_, self.linked_))

    def diagnose_evidence(self, ev: Evidence) -> list[Diagnosis]:
        """One :class:`Diagnosis` per record behind the evidence ``ev``."""
        self._check_fitted()
        sel = ev.selection
        n = sel.alarm.size
        out: list[Diagnosis | None] = [None] * n
        for i in range(n):
            if not sel.complete[i]:
                label = "pending" if sel.alarm[i] >= 0 else "none"
                out[i] = Diagnosis(
                    label, None, {}, (), None, None, "", False,
                    int(sel.alarm[i]), int(sel.onset[i]), float("nan"),
                )  # fmt: skip
        if len(ev):
            z = self._z(ev.features)
            act = self.network_.evaluate(z)
            known = self.gate_.known(z)
            dist = self.gate_.distance(z)
            win = act.argmax(axis=1)
            sev = {m: e.interval(z, base_estimate(m, ev)) for m, e in self.ensembles_.items()}
            twins = {v: stuck_or_frozen(ev, k) for k, v in enumerate(("opov", "fpov"))}
            for row, i in enumerate(ev.records):
                a = {m: float(act[row, j]) for j, m in enumerate(self.modes_)}
                top = self.modes_[int(win[row])]
                alts = tuple(
                    m for j, m in enumerate(self.modes_)
                    if m != top and act[row, j] >= 0.5 * act[row, win[row]]
                )  # fmt: skip
                twin = _twin(top)
                if twin in self.modes_ and twin not in alts and twins[top[:4]][row]:
                    alts = (*alts, twin)  # observationally the same (stuck_or_frozen)
                label = top if known[row] else "unknown"
                s = lohi = None
                extra = label == "unknown"
                if top in sev:
                    mean, lo, hi = (float(v[row]) for v in sev[top])
                    s, lohi = mean, (lo, hi)
                    r0, r1 = self.ranges_[top]
                    size = abs(mean) if top in self.signed_ else mean
                    extra = extra or not r0 <= size <= r1
                out[i] = Diagnosis(
                    label,
                    component_of(label) if label != "unknown" else None,
                    a,
                    alts,
                    s,
                    lohi,
                    self.units_.get(top, ""),
                    extra,
                    int(sel.alarm[i]),
                    int(sel.onset[i]),
                    float(dist[row]),
                    top,
                )
        return [d for d in out if d is not None]

    def severity_of(self, ev: Evidence, mode: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Magnitude of ``mode`` in every window of ``ev``, whatever the diagnosis said.

        The paper's severity level is conditioned on the valve the classifier level
        named; this is that reading for any trained mode with a magnitude, e.g. the
        stuck angle of the diagnosed valve when the mode network could not tell
        stuck from frozen. Returns ``(estimate, lo, hi)`` per row of ``ev``.
        """
        self._check_fitted()
        if mode not in self.ensembles_:
            raise ConfigError(
                f"mode must be a trained mode with a magnitude, one of "
                f"{sorted(self.ensembles_)}; got {describe(mode)}"
            )
        return self.ensembles_[mode].interval(self._z(ev.features), base_estimate(mode, ev))

    # -- helpers ---------------------------------------------------------------------
    def _z(self, x: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.arcsinh((x - self.feature_mean_) / self.feature_sd_)
        return out

    def _check_fitted(self) -> None:
        if not hasattr(self, "network_"):
            raise ConfigError("this FaultDiagnoser is not fitted yet: call fit first")


def _twin(mode: str) -> str | None:
    """The stuck mode of a frozen valve and the frozen mode of a stuck one, else None."""
    for v in ("opov", "fpov"):
        if mode == f"{v}-stuck":
            return f"{v}-frozen"
        if mode == f"{v}-frozen":
            return f"{v}-stuck"
    return None


def _aligned(
    name_l: str, labels: Sequence[str], name_m: str, mags: Sequence[float] | np.ndarray, n: int
) -> tuple[list[str], np.ndarray]:
    lab = [str(x) for x in labels]
    mag = np.asarray(mags, dtype=np.float64)
    if len(lab) != n or mag.shape != (n,):
        raise DataError(
            f"{name_l} and {name_m} must hold one entry per window ({n}); got "
            f"{len(lab)} and {describe(mags)}"
        )
    return lab, mag
