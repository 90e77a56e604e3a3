r"""Training the diagnosis level on simulated faults of every mode, across the envelope.

:func:`train_diagnoser` draws, simulates and fits everything the
:class:`~ssme_detect.ssme.diagnoser.FaultDiagnoser` needs, reproducibly from one
seed:

1. ``n_nominal`` fault-free runs on random profiles set the front end's covariance and
   threshold (a fault-free run of ``duration`` alarms with probability
   ``false_alarm``);
2. ``n_train`` runs per mode (random profile, magnitude and onset) train the mode
   network and the severity ensembles;
3. ``n_calibration`` further runs per mode calibrate the "unknown" gate and the
   severity intervals.

Runs whose fault never shows within the run (a stuck angle the profile never commands
past, an alarm too late for a whole window) carry no window and are left out: they are
latent, not misdiagnosed. The magnitude of a frozen valve is the position it holds
(its true position at the onset).

:class:`CaseEvidence` keeps the simulated evidence so that a second diagnoser (e.g.
one with a mode withheld, :meth:`CaseEvidence.without`) is fitted without simulating
again.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ssme_detect.classify.windows import AlarmWindows
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.diagnoser import FaultDiagnoser
from ssme_detect.ssme.evidence import Evidence, gather_evidence
from ssme_detect.ssme.scenarios import DIAGNOSIS_MODES, FaultCase, draw_cases, simulate_cases

__all__ = [
    "CaseEvidence",
    "DiagnoserSettings",
    "case_evidence",
    "default_diagnoser",
    "fit_diagnoser",
    "train_diagnoser",
]

_VALVES = ("opov", "fpov")


@dataclass(frozen=True)
class DiagnoserSettings:
    """What :func:`train_diagnoser` draws (see the module docstring)."""

    labels: tuple[str, ...] = tuple(m.label for m in DIAGNOSIS_MODES)
    n_train: int = 120
    n_calibration: int = 50
    n_nominal: int = 200
    duration: float = 18.0
    false_alarm: float = 0.01
    seed: int = 0
    diagnoser: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("n_train", "n_calibration", "n_nominal", "seed"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (0 if name == "seed" else 1):
                what = "an integer >= 0" if name == "seed" else "a positive integer"
                raise ConfigError(f"{name} must be {what}; got {describe(v)}")
        if not self.duration >= 14.0:
            raise ConfigError(
                "duration must be at least 14 s (onsets up to 4 s, detection, and the 8 s "
                f"window); got {describe(self.duration)}"
            )
        if "seed" in self.diagnoser:
            raise ConfigError("diagnoser must not hold 'seed': the settings' seed is used")


@dataclass(frozen=True, eq=False)
class CaseEvidence:
    """Simulated cases and the evidence of those whose window is complete.

    ``labels[i]`` and ``magnitudes[i]`` belong to row ``i`` of ``evidence``.
    """

    cases: tuple[FaultCase, ...]
    evidence: Evidence
    labels: tuple[str, ...]
    magnitudes: np.ndarray

    def without(self, *labels: str) -> CaseEvidence:
        """The same evidence with the windows of ``labels`` left out."""
        keep = np.flatnonzero([lab not in labels for lab in self.labels])
        return CaseEvidence(
            tuple(self.cases[int(self.evidence.records[k])] for k in keep),
            self.evidence.take(keep),
            tuple(self.labels[k] for k in keep),
            self.magnitudes[keep],
        )


def case_evidence(
    cases: Sequence[FaultCase],
    linked: LinkedModel,
    front_end: AlarmWindows,
    *,
    duration: float,
    noise: str = "default",
) -> CaseEvidence:
    """Simulate ``cases`` and gather the evidence of their windows."""
    runs, res = simulate_cases(cases, linked, duration=duration, noise=noise)
    ev = gather_evidence(res, front_end, linked)
    positions = runs.select(["opov_pos_deg", "fpov_pos_deg"], truth=True)
    labels, mags = [], []
    dt = float(res.t_s[1] - res.t_s[0])
    for i in ev.records:
        c = cases[int(i)]
        mag = c.magnitude
        if c.label.endswith("-frozen"):
            v = _VALVES.index(c.label.split("-")[0])
            mag = float(positions[i, min(round(c.onset_s / dt), res.u.shape[1] - 1), v])
        labels.append(c.label)
        mags.append(mag)
    return CaseEvidence(tuple(cases), ev, tuple(labels), np.asarray(mags, dtype=np.float64))


def train_diagnoser(
    linked: LinkedModel,
    settings: DiagnoserSettings | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> tuple[FaultDiagnoser, CaseEvidence, CaseEvidence]:
    """Simulate, then fit a :class:`FaultDiagnoser`; also return the training and
    calibration evidence (for refits, e.g. with a mode withheld)."""
    s = settings if settings is not None else DiagnoserSettings()
    say = progress or (lambda _m: None)
    say(f"front end: {s.n_nominal} fault-free runs")
    nominal = draw_cases(["none"], s.n_nominal, seed=s.seed, duration=s.duration)
    _, rn = simulate_cases(nominal, linked, duration=s.duration)
    front = AlarmWindows.calibrate(rn.dy2, alpha=s.false_alarm)
    say(f"training cases: {s.n_train} per mode x {len(s.labels)} modes")
    train = case_evidence(
        draw_cases(s.labels, s.n_train, seed=s.seed + 1, duration=s.duration),
        linked, front, duration=s.duration,
    )  # fmt: skip
    say(f"calibration cases: {s.n_calibration} per mode")
    cal = case_evidence(
        draw_cases(s.labels, s.n_calibration, seed=s.seed + 2, duration=s.duration),
        linked, front, duration=s.duration,
    )  # fmt: skip
    diag = fit_diagnoser(train, cal, front, linked, seed=s.seed, **s.diagnoser)
    return diag, train, cal


def fit_diagnoser(
    train: CaseEvidence,
    cal: CaseEvidence,
    front_end: AlarmWindows,
    linked: LinkedModel,
    **params: object,
) -> FaultDiagnoser:
    """Fit a :class:`FaultDiagnoser` (``params`` to its constructor) on gathered evidence."""
    units = {m.label: m.unit for m in DIAGNOSIS_MODES}
    units.update({m.label: "deg" for m in DIAGNOSIS_MODES if m.label.endswith("-frozen")})
    return FaultDiagnoser(**params).fit(  # type: ignore[arg-type]
        train.evidence, train.labels, train.magnitudes,
        cal.evidence, cal.labels, cal.magnitudes,
        front_end=front_end, linked=linked, units=units,
    )  # fmt: skip


def default_diagnoser(
    settings: DiagnoserSettings | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> FaultDiagnoser:
    """The diagnoser of ``settings`` on the default linked model: shipped, cached, or trained.

    Trained once (a few minutes of simulation) and kept in the cache folder
    (:func:`~ssme_detect.core.cache.cached`), keyed by the settings, the identification
    defaults and the code that trains it; the default one ships with the package.
    """
    import dataclasses
    import warnings

    from ssme_detect.core.cache import cached
    from ssme_detect.ident.linked import ExtrapolationWarning
    from ssme_detect.ssme.diagnoser_store import load_diagnoser, save_diagnoser
    from ssme_detect.ssme.engine_residuals import default_linked_model
    from ssme_detect.ssme.identification import IdentificationSettings

    s = settings if settings is not None else DiagnoserSettings()
    if not isinstance(s, DiagnoserSettings):
        raise ConfigError(f"settings must be a DiagnoserSettings; got {describe(settings)}")
    key = {"diagnoser": dataclasses.asdict(s), "ident": IdentificationSettings().to_dict()}

    def build() -> FaultDiagnoser:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            linked = default_linked_model(progress=progress)
            diag, _, _ = train_diagnoser(linked, s, progress=progress)
        return diag

    return cached("diagnoser", key, code=DIAGNOSER_CODE, build=build, load=load_diagnoser,
                  save=save_diagnoser, say=progress)  # fmt: skip


DIAGNOSER_CODE = "ssme_detect.ssme.diagnoser_training"
"""The module whose code (and what it imports) keys the diagnoser's cache entries."""
