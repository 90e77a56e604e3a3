r"""The benchmark's scenario campaign: which faults, on which profiles, with which seeds.

A campaign crosses

* the operating profile: the paper's, steady holds at several power levels, and a window
  of the flight profile that holds its throttle-down (104 % to 67 %);
* the loop: open-loop ``replay`` of the nominal commands (the paper's setting) and
  ``closed`` loop, where the controller reacts to the fault and partly masks it;
* the sensor noise level, as a multiple of the default sensor noise;
* the fault: a stuck OPOV or FPOV, and every other fault mode of the engine model,
  with onsets drawn uniformly in ``onset_range_s``.

A stuck valve's severity is its *deficit* :math:`\delta` [deg]: the valve sticks
:math:`\delta` below its nominal command at the onset, so it binds at once on every
profile and the delay is comparable across profiles (an absolute stuck angle binds only
where the command passes it). The other modes draw their magnitude from the ranges of
:data:`~ssme_detect.ssme.scenarios.DIAGNOSIS_MODES`.

Fault-free runs come in three disjoint sets of noise seeds: the *pilot* runs
(:data:`PILOT_RUNS` per condition), on which the detectors are designed; the *calibration*
set, on which every threshold is set for the target false-alarm rate, spanning
``calibration_hours``; and the *counting* set, on which the false alarms are counted,
spanning ``nominal_hours``, over the profiles, loops and noise levels. All seeds derive
from one campaign ``seed``.

A threshold set where at most :math:`k = \lfloor\lambda T_c\rfloor` calibration alarms
fire sits at an order statistic of the runs' maxima, so the rate it gives on fresh runs
scatters by about :math:`1/\sqrt{k+1}` of the target (30 % at :math:`k = 10`), on top of
the counting set's own Poisson scatter. The calibration set is therefore four times the
counting set by default: with 10 h counted, the Garwood 95 % interval of the count
excludes the target for about 4 % of the detectors at :math:`k = 40`, against 12 % at
:math:`k = 10` (and 2 % for a Poisson count at the exact rate; the Monte Carlo of
``tests/bench/test_thresholds_oracle.py``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.validate import check_positive
from ssme_detect.engine.channels import SAMPLE_INTERVAL_S
from ssme_detect.engine.profiles import (
    RequestProfile,
    flight_profile,
    paper_profile,
    steady_profile,
)
from ssme_detect.ssme.scenarios import DIAGNOSIS_MODES, mode_draw

__all__ = [
    "FALSE_ALARM_COUNTS",
    "OTHER_MODES",
    "PILOT_RUNS",
    "BenchCase",
    "CampaignSettings",
    "Condition",
    "bench_profile",
    "fault_cases",
    "nominal_seeds",
]

#: The fault modes besides the stuck valves (labels of ``DIAGNOSIS_MODES``).
OTHER_MODES: tuple[str, ...] = tuple(
    m.label for m in DIAGNOSIS_MODES if not m.label.endswith("-stuck")
)

#: Fault-free runs per condition on which the detectors are designed.
PILOT_RUNS = 12
#: How a campaign counts false alarms (``CampaignSettings.false_alarms``).
FALSE_ALARM_COUNTS: tuple[str, ...] = ("firing", "restart")


def bench_profile(name: str, duration: float) -> RequestProfile:
    """The profile called ``name``, ``duration`` seconds long.

    ``"paper"`` (held at its end value after 8 s); ``"steady:<power>"`` (MR 6.0);
    ``"flight:<start>"``: the flight profile from ``start`` seconds on.
    """
    d = check_positive("duration", duration)
    if name == "paper":
        p = paper_profile()
        t = np.r_[p.t_s[p.t_s < d], d]
        pw, mr = p.at(t)
        return RequestProfile(t, pw, mr, name="paper")
    kind, _, arg = name.partition(":")
    try:
        value = float(arg)
    except ValueError:
        value = math.nan
    if kind == "steady" and math.isfinite(value):
        return replace(steady_profile(value, 6.0, d), name=name)
    if kind == "flight" and math.isfinite(value) and value >= 0.0:
        f = flight_profile()
        inner = f.t_s[(f.t_s > value) & (f.t_s < value + d)] - value
        t = np.r_[0.0, inner, d]
        pw, mr = f.at(t + value)
        return RequestProfile(t, pw, mr, name=name)
    raise ConfigError(
        f"profile must be 'paper', 'steady:<power %>' or 'flight:<start s>'; got {describe(name)}"
    )


@dataclass(frozen=True)
class Condition:
    """One operating condition: profile, loop, noise level."""

    profile: str
    mode: str
    noise: float

    @property
    def key(self) -> str:
        """A readable identity, e.g. ``paper/replay/x1``."""
        return f"{self.profile}/{self.mode}/x{self.noise:g}"


@dataclass(frozen=True)
class BenchCase:
    """One fault run of the campaign.

    Attributes
    ----------
    index
        Position in the campaign.
    condition
        Profile, loop and noise level.
    label
        The fault mode (a ``DIAGNOSIS_MODES`` label).
    severity
        Stuck valves: the deficit [deg]; other modes: the magnitude in ``unit``.
    unit
        Unit of ``severity``.
    onset_s
        Onset [s].
    seed
        Sensor-noise seed.
    """

    index: int
    condition: Condition
    label: str
    severity: float
    unit: str
    onset_s: float
    seed: int

    @property
    def is_stuck(self) -> bool:
        """Whether this is a stuck-valve case (severity is a deficit)."""
        return self.label.endswith("-stuck")

    def spec(self, nominal_cmd_deg: float | None = None) -> str:
        """The fault specification; a stuck valve needs its nominal command at the onset."""
        if self.is_stuck:
            if nominal_cmd_deg is None:
                raise ConfigError("a stuck-valve case needs nominal_cmd_deg (its deficit base)")
            angle = nominal_cmd_deg - self.severity
            return f"{self.label}:{angle:.6g}@{self.onset_s:.6g}"
        return mode_draw(self.label).spec(self.severity, self.onset_s)


@dataclass(frozen=True)
class CampaignSettings:
    """What a benchmark campaign runs (:meth:`quick` and :meth:`full` are the presets).

    Attributes
    ----------
    name
        A label for the report.
    profiles
        Profile names (:func:`bench_profile`).
    modes
        Loops: ``"replay"`` and/or ``"closed"``.
    noise_levels
        Multiples of the default sensor noise.
    stuck_deficits_deg
        Deficits of the stuck-valve cases [deg] (each valve, each condition).
    other_modes
        Further fault modes (one case per condition each, magnitude drawn in its range).
    replicates
        Cases per (condition, fault, severity), each with its own onset and seed.
    duration_s, dt
        Run length and sample interval [s].
    onset_range_s
        Onsets are uniform in this range [s].
    horizon_s
        Longest delay that counts as a detection [s].
    burn_in_s
        Samples before this time [s] are left out of every test (filter start-up).
    target_per_hour
        False-alarm rate every threshold is calibrated for.
    nominal_hours
        Engine-hours of fault-free running on which the false alarms are counted.
    calibration_hours
        Engine-hours of fault-free running on which the thresholds are set (module notes).
    false_alarms
        How the fault-free runs count false alarms, in calibration and counting alike.
        ``"firing"`` (the default): a false alarm ends the firing, as a cutoff would, so a
        run holds at most one and the rate is the firings cut short per engine-hour of
        scheduled firing; the runs are independent, so the count is a sum of independent
        Bernoulli variables and its Garwood interval holds. ``"restart"``: the detector
        restarts after each alarm and every alarm counts (the ARL convention); a detector
        that re-alarms through one excursion then counts a cluster, which the Garwood
        interval does not allow for (in the quick campaign the two counts differ by at
        most one alarm for every detector; docs/benchmark.md).
    design_deficit_deg
        Valve deficit [deg] the CUSUM and SPRT are designed to detect, or several: the
        banks then hold one member per valve and deficit (a multi-chart CUSUM, whose
        members share the threshold in log-likelihood units). A float is kept as a
        1-tuple. The default spans the campaign's deficits: a CUSUM designed for 1 deg
        has a negative drift on a 0.05-0.2 deg deficit and never finds it (quick
        campaign, seed 0: 54 % of the replayed stuck valves missed by ``cusum/dy2`` with
        1 deg alone, 26 % with these three; docs/benchmark.md).
    glr_window
        Candidate onsets of the GLR.
    n_isolation
        Test faults for the classifier's isolation and severity.
    seed
        Campaign seed: onsets, magnitudes and every noise seed derive from it.
    """

    name: str = "quick"
    profiles: tuple[str, ...] = ("paper", "steady:72", "steady:90", "steady:104", "flight:20")
    modes: tuple[str, ...] = ("replay", "closed")
    noise_levels: tuple[float, ...] = (1.0,)
    stuck_deficits_deg: tuple[float, ...] = (0.05, 0.1, 0.2, 0.5, 1.0)
    other_modes: tuple[str, ...] = OTHER_MODES
    replicates: int = 1
    duration_s: float = 16.0
    dt: float = SAMPLE_INTERVAL_S
    onset_range_s: tuple[float, float] = (2.0, 6.0)
    horizon_s: float = 8.0
    burn_in_s: float = 0.4
    target_per_hour: float = 1.0
    nominal_hours: float = 10.0
    calibration_hours: float = 40.0
    false_alarms: str = "firing"
    design_deficit_deg: float | tuple[float, ...] = (0.05, 0.2, 1.0)
    glr_window: int = 25
    n_isolation: int = 40
    seed: int = 0

    def __post_init__(self) -> None:
        for p in self.profiles:
            bench_profile(p, self.duration_s)
        bad = [m for m in self.modes if m not in ("replay", "closed")]
        if not self.modes or bad:
            raise ConfigError(f"modes must be 'replay' and/or 'closed'; got {list(self.modes)}")
        for name in ("noise_levels", "stuck_deficits_deg"):
            vals = getattr(self, name)
            if not vals or not all(isinstance(v, int | float) and v > 0 for v in vals):
                raise ConfigError(f"{name} must be positive numbers; got {describe(vals)}")
        for label in self.other_modes:
            if label not in OTHER_MODES:
                raise ConfigError(
                    f"other_modes must be among {list(OTHER_MODES)}; got {describe(label)}"
                )
        for name in ("replicates", "glr_window", "n_isolation"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ConfigError(f"{name} must be an integer >= 1; got {describe(v)}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0; got {describe(self.seed)}")
        if not self.profiles:
            raise ConfigError("profiles must name at least one profile; got none")
        if self.false_alarms not in FALSE_ALARM_COUNTS:
            raise ConfigError(
                f"false_alarms must be one of {list(FALSE_ALARM_COUNTS)}; got "
                f"{describe(self.false_alarms)}"
            )
        for name in ("profiles", "modes", "noise_levels"):
            vals = getattr(self, name)
            if len(set(vals)) != len(vals):
                raise ConfigError(f"{name} must not repeat an entry; got {list(vals)}")
        for name in ("noise_levels", "stuck_deficits_deg"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise ConfigError(f"{name} must be finite; got {list(getattr(self, name))}")
        if not (math.isfinite(self.burn_in_s) and self.burn_in_s >= 0.0):
            raise ConfigError(
                f"burn_in_s must be a finite number >= 0; got {describe(self.burn_in_s)}"
            )
        if len(self.onset_range_s) != 2:
            raise ConfigError(f"onset_range_s must be (lo, hi); got {describe(self.onset_range_s)}")
        lo, hi = self.onset_range_s
        if not (self.burn_in_s < lo <= hi < self.duration_s):
            raise ConfigError(
                f"onset_range_s must lie in (burn_in_s, duration_s) = ({self.burn_in_s:g}, "
                f"{self.duration_s:g}); got {self.onset_range_s}"
            )
        for name in ("dt", "horizon_s", "target_per_hour", "nominal_hours", "calibration_hours"):
            check_positive(name, getattr(self, name))
        object.__setattr__(self, "design_deficit_deg", _deficits(self.design_deficit_deg))
        for name in ("nominal_hours", "calibration_hours"):
            hours = getattr(self, name)
            if hours * self.target_per_hour < 3:
                raise ConfigError(
                    f"{name} * target_per_hour must be >= 3 (expected false alarms in the "
                    f"set); got {hours:g} h at {self.target_per_hour:g}/h"
                )

    @property
    def design_deficits(self) -> tuple[float, ...]:
        """``design_deficit_deg`` as a tuple."""
        return _deficits(self.design_deficit_deg)

    @classmethod
    def quick(cls, seed: int = 0) -> CampaignSettings:
        """The quick campaign: 1 false alarm per engine-hour over 10 engine-hours."""
        return cls(seed=seed)

    @classmethod
    def full(cls, seed: int = 0) -> CampaignSettings:
        """The full campaign: 0.1 per engine-hour over 100 engine-hours, two noise levels,
        more severities and three replicates."""
        return cls(
            name="full",
            noise_levels=(1.0, 2.0),
            stuck_deficits_deg=(0.025, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0),
            replicates=3,
            target_per_hour=0.1,
            nominal_hours=100.0,
            calibration_hours=400.0,
            n_isolation=200,
            seed=seed,
        )

    def conditions(self) -> list[Condition]:
        """Every (profile, loop, noise level)."""
        return [
            Condition(p, m, float(n))
            for p in self.profiles
            for m in self.modes
            for n in self.noise_levels
        ]

    def runs_per_condition(self, which: str = "counting") -> int:
        """Fault-free runs per condition in the ``"counting"`` or ``"calibration"`` set
        (enough that the valid samples, after the burn-in, span ``nominal_hours`` or
        ``calibration_hours``)."""
        if which not in ("calibration", "counting"):
            raise ConfigError(f"which must be 'calibration' or 'counting'; got {describe(which)}")
        hours = self.calibration_hours if which == "calibration" else self.nominal_hours
        n_valid = round(self.duration_s / self.dt) - round(self.burn_in_s / self.dt)
        total = hours * 3600.0 / (n_valid * self.dt)
        return math.ceil(total / len(self.conditions()))

    def to_dict(self) -> dict[str, Any]:
        """Plain form (for the report)."""
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def fault_cases(settings: CampaignSettings) -> list[BenchCase]:
    """The campaign's fault runs, in a fixed order (deterministic for a seed)."""
    rng = np.random.default_rng([settings.seed, 1])
    lo, hi = settings.onset_range_s
    base = _seed_base(settings)
    cases: list[BenchCase] = []
    for cond in settings.conditions():
        todo: list[tuple[str, float, str]] = []
        for valve in ("opov-stuck", "fpov-stuck"):
            todo += [(valve, float(d), "deg") for d in settings.stuck_deficits_deg]
        for label in settings.other_modes:
            todo.append((label, math.nan, mode_draw(label).unit))
        for label, sev, unit in todo:
            for _ in range(settings.replicates):
                draw = mode_draw(label)
                if math.isnan(sev) and draw.has_magnitude:
                    mag = float(rng.uniform(draw.lo, draw.hi))
                    if draw.signed and rng.random() < 0.5:
                        mag = -mag
                else:
                    mag = 0.0 if math.isnan(sev) else sev
                mag = float(f"{mag:.6g}")  # the precision of the fault specification
                onset = round(float(rng.uniform(lo, hi)) / settings.dt) * settings.dt
                i = len(cases)
                cases.append(BenchCase(i, cond, label, mag, unit, onset, base + 3 * i + 2))
    return cases


def nominal_seeds(settings: CampaignSettings, which: str, condition: int) -> np.ndarray:
    """Noise seeds of the fault-free runs of condition number ``condition`` (its place
    in :meth:`CampaignSettings.conditions`): ``"pilot"``, ``"calibration"`` or
    ``"counting"``.

    Every seed is used once in a campaign: the sets are disjoint from each other (the
    designs are fitted on runs that the thresholds are not set on), from every other
    condition's (a replayed and a closed-loop run of one profile follow nearly the same
    trajectory, so shared seeds would pair their false alarms) and from the fault runs'
    seeds.
    """
    if which not in ("pilot", "calibration", "counting"):
        raise ConfigError(
            f"which must be 'pilot', 'calibration' or 'counting'; got {describe(which)}"
        )
    base, c = _seed_base(settings), int(condition)
    if which == "counting":
        n = settings.runs_per_condition("counting")
        return base + 3 * (np.arange(n) + n * c) + 1
    n = PILOT_RUNS + settings.runs_per_condition("calibration")
    block = base + 3 * (np.arange(n) + n * c)
    return block[:PILOT_RUNS] if which == "pilot" else block[PILOT_RUNS:]


def _seed_base(settings: CampaignSettings) -> int:
    return 1_000_003 * (settings.seed + 1)


def _deficits(v: object) -> tuple[float, ...]:
    vals = v if isinstance(v, tuple | list) else (v,)
    ok = bool(vals) and all(
        isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0
        for x in vals
    )
    if not ok or len(set(vals)) != len(vals):
        raise ConfigError(
            "design_deficit_deg must be a positive number or distinct positive numbers; got "
            f"{describe(v)}"
        )
    return tuple(float(x) for x in vals)
