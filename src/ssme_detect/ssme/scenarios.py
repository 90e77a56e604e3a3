r"""Fault-case libraries: random operating profiles and random faults of every mode.

The paper trains and tests on one profile with the faults present from the start. A
diagnoser that must work in flight needs cases drawn across the envelope: the valve
commands a profile produces decide whether (and when) a stuck valve binds, and the
fault can start at any time. This module draws such cases reproducibly:

* :func:`random_profile` -- a piecewise-linear request of power and mixture ratio,
  ``n_segments`` holds joined by ramps, levels uniform in ``power`` and ``mr``;
* :data:`DIAGNOSIS_MODES` -- one :class:`ModeDraw` per diagnosable fault: its label, how
  its specification is written, and the range its magnitude is drawn from;
* :func:`draw_cases` -- :class:`FaultCase` records (label, magnitude, onset, profile,
  noise seed) for given labels;
* :func:`simulate_cases` -- runs them (one batched integration) and returns the runs
  with their residuals of eqs. (11)-(12).

Magnitude ranges of the stuck valves are the paper's training extremes (OPOV 45-50
deg, FPOV 53-59.5 deg); the others are sized to be detectable yet not gross: turbine
efficiency losses of 2-8%, leaks of 1-4% of design flow, a Pc sensor bias of 4-10
sigma of its noise (6 psia) and drifts of 4-10 psia/s or 0.5-2 deg/s of valve command.
Signed magnitudes (biases, drifts) take either sign with equal probability.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.data import RunBatch
from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.engine.faults import parse_faults
from ssme_detect.engine.profiles import RequestProfile
from ssme_detect.engine.simulate import Scenario, simulate_batch
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.engine_residuals import EngineResiduals, engine_residuals

__all__ = [
    "DIAGNOSIS_MODES",
    "FaultCase",
    "ModeDraw",
    "corner_sweeps",
    "draw_cases",
    "mode_draw",
    "random_profile",
    "simulate_cases",
]


@dataclass(frozen=True)
class ModeDraw:
    """How to draw faults of one diagnosable mode.

    Attributes
    ----------
    label
        The diagnosis label (the fault mode, with the channel for sensor faults:
        ``"sensor-bias:pc_psia"``).
    template
        Specification with ``{x}`` for the magnitude (e.g. ``"opov-stuck:{x}"``); no
        ``{x}`` for a mode without one (``"opov-frozen"``).
    lo, hi
        Range of the magnitude's absolute value (ignored without ``{x}``).
    signed
        Whether the magnitude takes either sign.
    unit
        Unit of the magnitude.
    """

    label: str
    template: str
    lo: float = 0.0
    hi: float = 0.0
    signed: bool = False
    unit: str = ""

    @property
    def has_magnitude(self) -> bool:
        """Whether the mode has a magnitude to estimate."""
        return "{x}" in self.template

    def spec(self, magnitude: float, onset_s: float) -> str:
        """The fault specification for ``magnitude`` starting at ``onset_s``."""
        body = self.template.format(x=f"{magnitude:.6g}") if self.has_magnitude else self.template
        return f"{body}@{onset_s:.6g}"


#: Every fault mode of the engine model as a diagnosis label, with its magnitude range.
DIAGNOSIS_MODES: tuple[ModeDraw, ...] = (
    ModeDraw("opov-stuck", "opov-stuck:{x}", 45.0, 50.0, unit="deg"),
    ModeDraw("fpov-stuck", "fpov-stuck:{x}", 53.0, 59.5, unit="deg"),
    ModeDraw("opov-frozen", "opov-frozen"),
    ModeDraw("fpov-frozen", "fpov-frozen"),
    ModeDraw("opov-drift", "opov-drift:{x}", 0.5, 2.0, signed=True, unit="deg/s"),
    ModeDraw("fpov-drift", "fpov-drift:{x}", 0.5, 2.0, signed=True, unit="deg/s"),
    ModeDraw("hpft-efficiency", "hpft-efficiency:{x}", 0.02, 0.08, unit="fraction"),
    ModeDraw("hpot-efficiency", "hpot-efficiency:{x}", 0.02, 0.08, unit="fraction"),
    ModeDraw("fuel-leak", "fuel-leak:{x}", 0.01, 0.04, unit="of design flow"),
    ModeDraw("ox-leak", "ox-leak:{x}", 0.01, 0.04, unit="of design flow"),
    ModeDraw("sensor-bias:pc_psia", "sensor-bias:pc_psia:{x}", 25.0, 60.0, True, "psia"),
    ModeDraw("sensor-drift:pc_psia", "sensor-drift:pc_psia:{x}", 4.0, 10.0, True, "psia/s"),
)


def mode_draw(label: str, modes: Sequence[ModeDraw] = DIAGNOSIS_MODES) -> ModeDraw:
    """The :class:`ModeDraw` of ``label`` in ``modes``."""
    for m in modes:
        if m.label == label:
            return m
    raise ConfigError(f"label must be one of {[m.label for m in modes]}; got {describe(label)}")


@dataclass(frozen=True)
class FaultCase:
    """One drawn fault case.

    Attributes
    ----------
    label
        Diagnosis label (``"none"`` for a fault-free case).
    magnitude
        The fault's magnitude (NaN for a mode without one, or for ``"none"``).
    onset_s
        Fault onset [s] (NaN for ``"none"``).
    profile
        The operating profile.
    seed
        Sensor-noise seed.
    """

    label: str
    magnitude: float
    onset_s: float
    profile: RequestProfile
    seed: int

    def scenario(self, modes: Sequence[ModeDraw] = DIAGNOSIS_MODES) -> Scenario:
        """The :class:`~ssme_detect.engine.simulate.Scenario` that simulates this case."""
        if self.label == "none":
            return Scenario(self.profile, seed=self.seed, label="none")
        spec = mode_draw(self.label, modes).spec(self.magnitude, self.onset_s)
        return Scenario(self.profile, faults=parse_faults(spec), seed=self.seed, label=self.label)


def random_profile(
    rng: np.random.Generator,
    duration: float,
    *,
    power: tuple[float, float] = (100.0, 109.0),
    mr: tuple[float, float] = (5.5, 6.5),
    n_segments: int = 4,
    ramp_s: float = 1.0,
    edge: float = 0.5,
    name: str = "random",
) -> RequestProfile:
    r"""A random piecewise-linear request: ``n_segments`` holds joined by ramps.

    The hold levels are drawn in ``power`` [% RPL] and ``mr`` from
    :math:`\mathrm{Beta}(e, e)` scaled to each range, with ``edge`` :math:`e`: 1 is
    uniform, the default 0.5 (the arcsine law) puts more holds near the edges and
    corners of the box, where stuck valves bind hardest and the linked model is
    least accurate, so that a diagnoser trained on such profiles has seen them; the hold lengths are
    0.25 s plus a flat-Dirichlet share of what the ``n_segments - 1`` ramps of
    ``ramp_s`` seconds leave of ``duration``. The default box is the linked
    model's envelope at its top (100-109 %, MR 5.5-6.5), where the valve commands pass
    both stuck-valve ranges (OPOV above 50 deg near 109 % and MR 6.5, FPOV above 59.5
    deg near MR 5.5).
    """
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(f"rng must be a numpy Generator; got {describe(rng)}")
    if not isinstance(n_segments, int) or n_segments < 1:
        raise ConfigError(f"n_segments must be an integer >= 1; got {describe(n_segments)}")
    need = ramp_s * (n_segments - 1) + 0.25 * n_segments
    if not duration > need:
        raise ConfigError(
            f"duration must exceed (n_segments - 1) * ramp_s + 0.25 * n_segments = {need:g} s; "
            f"got {describe(duration)}"
        )
    if not 0.0 < edge <= 1.0:
        raise ConfigError(f"edge must be in (0, 1]; got {describe(edge)}")
    pw = power[0] + (power[1] - power[0]) * rng.beta(edge, edge, size=n_segments)
    m = mr[0] + (mr[1] - mr[0]) * rng.beta(edge, edge, size=n_segments)
    # hold lengths: 0.25 s each plus a uniform (Dirichlet) share of the rest
    spare = duration - ramp_s * (n_segments - 1) - 0.25 * n_segments
    holds = 0.25 + spare * rng.dirichlet(np.ones(n_segments))
    t = [0.0]
    p_pts = [pw[0]]
    m_pts = [m[0]]
    for i in range(n_segments - 1):
        t += [t[-1] + float(holds[i]), t[-1] + float(holds[i]) + ramp_s]
        p_pts += [pw[i], pw[i + 1]]
        m_pts += [m[i], m[i + 1]]
    t.append(duration)
    p_pts.append(pw[-1])
    m_pts.append(m[-1])
    return RequestProfile(np.array(t), np.array(p_pts), np.array(m_pts), name=name)


def corner_sweeps(duration: float = 18.0) -> tuple[RequestProfile, RequestProfile]:
    """Two fixed profiles that command both valves past their stuck-valve ranges.

    ``corner-sweep-a`` climbs from 100 % / MR 6.0 to 109 % / MR 6.5 (OPOV commanded
    at 51.2 deg) by 2 s, then sweeps to MR 5.5 (FPOV at 64 deg) at 6-7 s;
    ``corner-sweep-b`` starts at 104 % / MR 5.8, reaches 109 % / MR 5.5 by 2 s and
    sweeps to 108 % / MR 6.5 at 7-8 s. Neither is drawn by :func:`random_profile`'s
    piecewise holds, and neither is the paper's profile: they are test profiles.
    """
    if not duration > 8.0:
        raise ConfigError(f"duration must exceed 8 s; got {describe(duration)}")
    a = RequestProfile(
        np.array([0.0, 1.0, 2.0, 6.0, 7.0, duration]),
        np.array([100.0, 100.0, 109.0, 109.0, 109.0, 109.0]),
        np.array([6.0, 6.0, 6.5, 6.5, 5.5, 5.5]),
        name="corner-sweep-a",
    )
    b = RequestProfile(
        np.array([0.0, 1.0, 2.0, 7.0, 8.0, duration]),
        np.array([104.0, 104.0, 109.0, 109.0, 108.0, 108.0]),
        np.array([5.8, 5.8, 5.5, 5.5, 6.5, 6.5]),
        name="corner-sweep-b",
    )
    return a, b


def draw_cases(
    labels: Sequence[str],
    n_per_label: int,
    *,
    seed: int,
    duration: float,
    onset: tuple[float, float] = (1.0, 4.0),
    profiles: Sequence[RequestProfile] | None = None,
    magnitudes: dict[str, Sequence[float]] | None = None,
    modes: Sequence[ModeDraw] = DIAGNOSIS_MODES,
) -> list[FaultCase]:
    """``n_per_label`` cases of each label (``"none"`` allowed), reproducible from ``seed``.

    Parameters
    ----------
    labels
        Diagnosis labels (:data:`DIAGNOSIS_MODES`) or ``"none"``.
    n_per_label
        Cases per label.
    seed
        Seed of every draw (profiles, magnitudes, onsets, noise seeds).
    duration
        Run length [s].
    onset
        Range of the uniform onset time [s].
    profiles
        Profiles to cycle through; by default a :func:`random_profile` per case.
    magnitudes
        Fixed magnitudes per label, cycled (e.g. a grid), instead of random draws.
    modes
        The mode library.
    """
    if not isinstance(n_per_label, int) or n_per_label < 1:
        raise ConfigError(f"n_per_label must be an integer >= 1; got {describe(n_per_label)}")
    for lab in labels:
        if lab != "none":
            mode_draw(lab, modes)
    lo, hi = onset
    if not 0.0 <= lo <= hi < duration:
        raise ConfigError(f"onset must satisfy 0 <= lo <= hi < duration; got {describe(onset)}")
    rng = np.random.default_rng(seed)
    cases = []
    k = 0
    for lab in labels:
        grid = None if magnitudes is None else magnitudes.get(lab)
        for j in range(n_per_label):
            prof = (
                profiles[k % len(profiles)]
                if profiles
                else random_profile(rng, duration, name=f"random:{seed}:{k}")
            )
            t0 = float(rng.uniform(lo, hi))
            mag = float("nan")
            if lab != "none":
                d = mode_draw(lab, modes)
                if d.has_magnitude:
                    if grid is not None:
                        mag = float(grid[j % len(grid)])
                    else:
                        mag = float(rng.uniform(d.lo, d.hi))
                        if d.signed and rng.random() < 0.5:
                            mag = -mag
            else:
                t0 = float("nan")
            cases.append(FaultCase(lab, mag, t0, prof, int(rng.integers(0, 2**31 - 1))))
            k += 1
    return cases


def simulate_cases(
    cases: Sequence[FaultCase],
    linked: LinkedModel,
    *,
    duration: float,
    noise: str = "default",
    modes: Sequence[ModeDraw] = DIAGNOSIS_MODES,
) -> tuple[RunBatch, EngineResiduals]:
    """Simulate ``cases`` in one batch; return the runs and their residuals."""
    if not cases:
        raise ConfigError("cases must hold at least one FaultCase; got none")
    runs = simulate_batch([c.scenario(modes) for c in cases], duration=duration, noise=noise)
    return runs, engine_residuals(runs, linked, profile=[c.profile for c in cases])
