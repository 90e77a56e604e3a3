r"""The SSME on the monitor: the diagnosis level as a window diagnoser, and its detectors.

:func:`ssme_chain` builds the :class:`~ssme_detect.monitor.Chain` of a saved
:class:`~ssme_detect.ssme.diagnoser.FaultDiagnoser`: the state-space model of its linked
model (residual (12), driven by the valve commands and scheduled on the requested power
and MR), a detector, and :class:`DiagnoserWindows`, the diagnoser on the window an alarm
selects. With no detector given it is the diagnoser's own front end (its GLR and
threshold), and then the monitor's alarm sample and diagnosis are those of the batch
pipeline ``FaultDiagnoser.diagnose(engine_residuals(...))`` on the same record.

The front end's threshold bounds the probability that a fault-free run of the training
length alarms; a monitor wants a rate per hour. :func:`calibrate_monitor_detector`
calibrates the same GLR to a rate per hour on fault-free runs of random profiles
(:func:`~ssme_detect.detect.calibrate.calibrate_rate`) and returns it as a
:class:`~ssme_detect.workflow.PlantDetector` tied to the linked model, saved with its
calibration (target, alarms counted, hours).

The schedule comes from two request columns of each sample (a test stand records the
controller's requests), or from a known request profile by time (``profile``).
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from ssme_detect.classify.windows import WindowSelection
from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.detect.glr import GLR
from ssme_detect.engine.channels import COMMAND_INPUTS, PAPER_OUTPUTS
from ssme_detect.engine.profiles import RequestProfile
from ssme_detect.ident.linked import ExtrapolationWarning, LinkedModel
from ssme_detect.monitor.chain import Chain
from ssme_detect.monitor.windows import GLRWindows, Window
from ssme_detect.residuals.generators import StateSpaceModel
from ssme_detect.ssme.diagnoser import FaultDiagnoser
from ssme_detect.ssme.evidence import window_evidence
from ssme_detect.workflow.detection import PlantDetector

__all__ = [
    "DiagnoserWindows",
    "calibrate_monitor_detector",
    "linked_fingerprint",
    "ssme_chain",
]


def linked_fingerprint(linked: LinkedModel) -> str:
    """SHA-256 (16 hex) of the linked model's artefact: what a monitor detector is tied to."""
    return hashlib.sha256(linked.to_bytes()).hexdigest()[:16]


class DiagnoserWindows(GLRWindows):
    """A :class:`~ssme_detect.ssme.diagnoser.FaultDiagnoser` on the monitor's windows.

    The onset is its front end's GLR estimate; the answer is
    :meth:`~ssme_detect.ssme.diagnoser.FaultDiagnoser.diagnose_evidence` of the window's
    evidence (:func:`~ssme_detect.ssme.evidence.window_evidence`), as JSON.
    """

    def __init__(self, diagnoser: FaultDiagnoser) -> None:
        if not isinstance(diagnoser, FaultDiagnoser) or not hasattr(diagnoser, "network_"):
            raise ConfigError(
                f"diagnoser must be a fitted FaultDiagnoser; got {describe(diagnoser)}"
            )
        fe = diagnoser.front_end_
        super().__init__(fe.glr, length=fe.length, lead=fe.lead, delay=fe.delay)
        self.diagnoser = diagnoser

    def diagnose(self, window: Window) -> dict[str, Any]:
        """The diagnosis of one complete window (the batch pipeline's fields)."""
        d = self.diagnoser
        res = window.residual
        gaps = int(np.isnan(res).any(axis=1).sum())
        if gaps:
            res = _interpolated(res)
        one = np.ones(1, dtype=bool)
        sel = WindowSelection(
            np.array([window.alarm]), np.array([window.onset]), np.array([window.start]), one
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            ev = window_evidence(
                sel,
                res[None],
                window.u[None],
                window.schedule[None],
                d.front_end_,
                d.linked_,
                window.dt,
            )
            (a,) = d.diagnose_evidence(ev)
        return {
            "label": a.label,
            "component": a.component,
            "alternatives": list(a.alternatives),
            "severity": a.severity,
            "interval": None if a.interval is None else list(a.interval),
            "unit": a.unit,
            "extrapolation": a.extrapolation,
            "nearest": a.nearest,
            "distance": a.distance,
            "missing_samples": gaps,
        }


def _interpolated(res: np.ndarray) -> np.ndarray:
    """Missing rows of a window filled by linear interpolation along time."""
    out = res.copy()
    k = np.arange(res.shape[0])
    for j in range(res.shape[1]):
        ok = np.isfinite(res[:, j])
        if ok.any():
            out[:, j] = np.interp(k, k[ok], res[ok, j])
        else:
            out[:, j] = 0.0
    return out


def _profile_schedule(profile: RequestProfile) -> Callable[[np.ndarray], np.ndarray]:
    def schedule(t: np.ndarray) -> np.ndarray:
        power, mr = profile.at(np.asarray(t, dtype=np.float64))
        return np.stack([power, mr], axis=-1)

    return schedule


def _profile_key(profile: RequestProfile | None) -> str:
    if profile is None:
        return ""
    t, p, m = (
        np.asarray(a, dtype=np.float64) for a in (profile.t_s, profile.power_pct, profile.mr)
    )
    return hashlib.sha256(t.tobytes() + p.tobytes() + m.tobytes()).hexdigest()[:16]


def ssme_chain(
    diagnoser: FaultDiagnoser,
    *,
    detector: PlantDetector | None = None,
    schedule: tuple[str, str] | None = None,
    profile: RequestProfile | None = None,
) -> Chain:
    """The SSME chain of ``diagnoser`` (module docstring).

    Parameters
    ----------
    diagnoser
        A fitted diagnosis level (``load_diagnoser`` or ``default_diagnoser``).
    detector
        A detector calibrated on its linked model (:func:`calibrate_monitor_detector`);
        None: the diagnoser's front end.
    schedule
        The two columns of the requested power [% RPL] and MR, or
    profile
        the request profile the runs fly (the schedule by time).
    """
    dw = DiagnoserWindows(diagnoser)
    linked = diagnoser.linked_
    fp = linked_fingerprint(linked)
    if (schedule is None) == (profile is None):
        raise ConfigError(
            "give the request's columns (--schedule) or its profile (--profile), one of the two"
        )
    if schedule is not None and (
        len(schedule) != 2 or not all(isinstance(c, str) for c in schedule)
    ):
        raise ConfigError(
            "--schedule must name two columns (power request, MR request); got "
            f"{describe(schedule)}"
        )
    if detector is None:
        fe = diagnoser.front_end_
        det: SequentialDetector = GLR(fe.cov, fe.threshold, window=fe.glr.window)
        what = f"front-end:{fe.threshold!r}"
    else:
        if not isinstance(detector, PlantDetector):
            raise ConfigError(f"detector must be a PlantDetector; got {describe(detector)}")
        if detector.model_fingerprint != fp:
            raise DataError(
                f"--detector was calibrated for another linked model (fingerprint "
                f"{detector.model_fingerprint}; the diagnoser's is {fp}); calibrate it with "
                "`ssme-detect monitor-calibrate` on this diagnoser"
            )
        if detector.residual != "model":
            raise DataError(
                f"--detector reads the {detector.residual!r} residual; the SSME chain's is 'model'"
            )
        det = detector.detector
        det.reset()
        what = f"detector:{detector.kind}:{detector.calibration.get('threshold')!r}"
    if profile is not None and not isinstance(profile, RequestProfile):
        raise ConfigError(f"profile must be a RequestProfile; got {describe(profile)}")
    diag_key = hashlib.sha256(repr((dw.length, dw.lead, dw.delay, diagnoser.modes_)).encode())
    return Chain(
        StateSpaceModel(linked),
        det,
        COMMAND_INPUTS,
        PAPER_OUTPUTS,
        float(linked.dt),
        schedule=tuple(schedule) if schedule is not None else (),
        schedule_of=None if profile is None else _profile_schedule(profile),
        diagnoser=dw,
        fingerprint=f"ssme:{fp}:{what}:{diag_key.hexdigest()[:16]}:{_profile_key(profile)}",
    )


def calibrate_monitor_detector(
    diagnoser: FaultDiagnoser,
    *,
    rate: float,
    hours: float,
    seed: int = 0,
    duration: float = 18.0,
    progress: Callable[[str], None] | None = None,
) -> PlantDetector:
    """The diagnoser's GLR at ``rate`` false alarms per hour, on ``hours`` of fault-free
    runs of random profiles (``duration`` s each, noise seeds from ``seed``)."""
    from ssme_detect.detect.calibrate import calibrate_rate
    from ssme_detect.ssme.scenarios import draw_cases, simulate_cases

    if not (isinstance(rate, int | float) and rate > 0):
        raise ConfigError(f"--rate must be a number > 0 (alarms per hour); got {describe(rate)}")
    if not (isinstance(hours, int | float) and hours > 0):
        raise ConfigError(f"--hours must be a number > 0; got {describe(hours)}")
    n = max(1, int(np.ceil(hours * 3600.0 / duration)))
    say = progress or (lambda _m: None)
    say(f"simulating {n} fault-free runs of {duration:g} s ({n * duration / 3600:.3g} h)")
    cases = draw_cases(["none"], n, seed=seed, duration=duration)
    linked = diagnoser.linked_
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        _, res = simulate_cases(cases, linked, duration=duration)
    fe = diagnoser.front_end_
    say("calibrating the threshold")
    cal = calibrate_rate(
        lambda h: GLR(fe.cov, h, window=fe.glr.window),
        res.dy2,
        float(linked.dt),
        rate,
        per="hour",
    )
    info = {
        "target": rate,
        "per": "hour",
        "allowed": cal.allowed,
        "alarms": cal.n_alarms,
        "exposure": cal.exposure,
        "threshold": cal.threshold,
        "runs": n,
        "duration_s": duration,
        "seed": seed,
        "window": fe.glr.window,
    }
    return PlantDetector(cal.detector, "glr", "model", linked_fingerprint(linked), info)
