"""Simulate the engine: profiles and faults in, sampled :class:`~ssme_detect.core.data.Run` out.

Three modes:

``replay`` (the paper's setting, the default for request profiles)
    The 50 Hz controller flies the profile on the *nominal* engine; its valve commands
    are then replayed open loop on the (possibly faulted) engine, so every run of a
    profile gets the same command history.
``closed``
    The controller flies the faulted engine and reacts to the fault (it partly masks a
    valve fault).
``open``
    A :class:`~ssme_detect.engine.profiles.CommandHistory` is replayed as given.

Each run starts from the steady state of its first command (open loop and replay) or
its first request (closed loop). Sample ``k`` is taken at ``t = k dt`` and records the
state there and the command in force from then on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np

from ssme_detect.core.data import Run, RunBatch
from ssme_detect.core.errors import ConfigError, SimulationError, describe
from ssme_detect.core.validate import (
    check_in_range,
    check_memory,
    check_positive,
    check_sample_grid,
    check_seed,
)
from ssme_detect.engine import layout as L
from ssme_detect.engine.channels import SAMPLE_INTERVAL_S
from ssme_detect.engine.faults import Fault, bind_time, fault_vector, parse_faults
from ssme_detect.engine.integrate import N_CTRL_HEAD, STATUS_NETWORK, feedforward, integrate_batch
from ssme_detect.engine.model import EngineModel, default_engine
from ssme_detect.engine.parameters import EngineParameters
from ssme_detect.engine.profiles import (
    CommandHistory,
    RequestProfile,
    flight_profile,
    paper_profile,
    steady_profile,
)
from ssme_detect.engine.sensors import SensorModel
from ssme_detect.engine.trim import steady_state, trim, trim_map

__all__ = [
    "COLUMNS",
    "ControllerSettings",
    "IntegratorSettings",
    "Scenario",
    "check_run_size",
    "nominal_commands",
    "nominal_demands",
    "resolve_profile",
    "simulate",
    "simulate_batch",
]

Mode = Literal["replay", "closed", "open"]
ProfileLike = str | RequestProfile | CommandHistory

_FIRST = (
    "opov_cmd_deg",
    "fpov_cmd_deg",
    "opov_pos_deg",
    "fpov_pos_deg",
    "pc_psia",
    "mr",
    "s_hpft_rpm",
    "s_hpot_rpm",
)
COLUMNS: tuple[str, ...] = _FIRST + tuple(n for n in L.AUX_NAMES if n not in _FIRST)
UNITS: tuple[str, ...] = tuple("deg" if n.endswith("_cmd_deg") else L.AUX_UNITS[n] for n in COLUMNS)
_AUX_INDEX = np.array([L.AUX_NAMES.index(n) for n in COLUMNS[2:]])


@dataclass(frozen=True)
class ControllerSettings:
    """The 50 Hz thrust and mixture-ratio controller.

    Two PI loops with a feed-forward from the trim map: the thrust loop moves the OPOV
    on the chamber-pressure error (in fractions of rated Pc), the mixture-ratio loop
    moves the FPOV on the MR error (opening the FPOV lowers MR, hence the sign):

    .. math::
        \\theta_o = \\theta_o^{ff} + k_{p,c} e_c + k_{i,c}\\!\\int e_c,\\qquad
        \\theta_f = \\theta_f^{ff} - k_{p,r} e_r - k_{i,r}\\!\\int e_r .

    What a flight controller has, all on by default:

    * **sensed outputs** (``sensed``): the errors are formed from what the Pc and MR
      sensors report, with their lag, bias, faults and noise (the run's
      :class:`~ssme_detect.engine.sensors.SensorModel`), so a Pc sensor bias of
      :math:`b` psia moves the true Pc by :math:`-b`; the run records the same readings;
    * **limits**: each command within the valve travel and within ``authority_deg`` of
      its feed-forward, with conditional integration at either limit;
    * **tracking anti-windup** (``tracking_band_deg``): a command more than the band
      beyond the valve's measured position is held at the band, and the integrator set
      to match (back-calculation on the actuator's position), so a stuck valve cannot
      wind the loop up to the travel stop (the default 2 deg is about twice the largest
      gap between command and position of a nominal flight with sensor noise, so a
      healthy valve never meets it);
    * **CCV on the commanded power** (``ccv="command"``): the CCV's mainstage schedule
      is evaluated at the requested power, not at the engine's chamber pressure, so a
      fault that lowers Pc does not also close the CCV.

    :meth:`legacy` is 0.3's controller (true outputs, travel limits only, CCV on the
    chamber pressure), bit for bit.
    """

    dt_s: float = 0.02
    kp_pc: float = 30.0
    ki_pc: float = 250.0
    kp_mr: float = 8.0
    ki_mr: float = 100.0
    sensed: bool = True
    authority_deg: float = 10.0
    tracking_band_deg: float = 2.0
    ccv: Literal["command", "pc"] = "command"

    def __post_init__(self) -> None:
        check_positive("ControllerSettings.dt_s", self.dt_s)
        for n in ("kp_pc", "ki_pc", "kp_mr", "ki_mr"):
            v = check_in_range(f"ControllerSettings.{n}", getattr(self, n), 0.0, 1e6)
            object.__setattr__(self, n, v)
        for n in ("authority_deg", "tracking_band_deg"):
            v = getattr(self, n)
            if not isinstance(v, int | float) or isinstance(v, bool) or not v > 0:
                raise ConfigError(
                    f"ControllerSettings.{n} must be a number > 0 (inf for no limit) [deg]; "
                    f"got {describe(v)}"
                )
            object.__setattr__(self, n, float(v))
        if not isinstance(self.sensed, bool):
            raise ConfigError(f"ControllerSettings.sensed must be True or False; got "
                              f"{describe(self.sensed)}")  # fmt: skip
        if self.ccv not in ("command", "pc"):
            raise ConfigError(
                f"ControllerSettings.ccv must be 'command' or 'pc'; got {describe(self.ccv)}"
            )

    @classmethod
    def legacy(cls) -> ControllerSettings:
        """0.3's controller: true outputs, travel limits only, the CCV on the chamber pressure."""
        return cls(sensed=False, authority_deg=math.inf, tracking_band_deg=math.inf, ccv="pc")


@dataclass(frozen=True)
class IntegratorSettings:
    """Step settings of the Rosenbrock integrator (see ``integrate``).

    ``max_step_s`` is the largest integration step (each control tick is split into
    equal steps no longer than it); ``jac_every`` the number of steps between Jacobian
    updates.
    """

    max_step_s: float = 0.005
    jac_every: int = 4

    def __post_init__(self) -> None:
        check_positive("IntegratorSettings.max_step_s", self.max_step_s)
        if not isinstance(self.jac_every, int) or self.jac_every < 1:
            raise ConfigError(
                f"IntegratorSettings.jac_every must be an integer >= 1; got "
                f"{describe(self.jac_every)}"
            )


@dataclass(frozen=True)
class Scenario:
    """One run to simulate: profile, faults, noise seed and mode."""

    profile: ProfileLike = "paper"
    faults: tuple[Fault, ...] = ()
    seed: int | None = 0
    mode: Mode | None = None
    power: float | None = None
    mr: float | None = None
    label: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "faults", parse_faults(self.faults))
        if self.seed is not None:
            object.__setattr__(self, "seed", check_seed("seed", self.seed))
        if self.mode is not None and self.mode not in ("replay", "closed", "open"):
            raise ConfigError(
                f"mode must be 'replay', 'closed' or 'open'; got {describe(self.mode)}"
            )


def resolve_profile(
    profile: ProfileLike,
    power: float | None = None,
    mr: float | None = None,
    duration: float | None = None,
) -> RequestProfile | CommandHistory:
    """Turn a profile name (``paper``, ``flight``, ``steady``) into a profile object."""
    if isinstance(profile, RequestProfile | CommandHistory):
        return profile
    if profile == "paper":
        return paper_profile()
    if profile == "flight":
        return flight_profile()
    if profile == "steady":
        if power is None or mr is None:
            raise ConfigError("the steady profile needs power (% RPL) and mr")
        return steady_profile(power, mr, duration if duration is not None else 8.0)
    raise ConfigError(
        f"profile must be 'paper', 'flight', 'steady', a RequestProfile or a CommandHistory; "
        f"got {describe(profile)}"
    )


def _ctrl_vector(model: EngineModel, settings: ControllerSettings) -> np.ndarray:
    tm = trim_map(model)
    head = np.array(
        [
            settings.kp_pc,
            settings.ki_pc,
            settings.kp_mr,
            settings.ki_mr,
            settings.dt_s,
            tm.power_pct[0] / 100.0,
            (tm.power_pct[1] - tm.power_pct[0]) / 100.0,
            tm.power_pct.size,
            tm.mr[0],
            tm.mr[1] - tm.mr[0],
            tm.mr.size,
            settings.tracking_band_deg,
            settings.authority_deg,
            1.0 if settings.ccv == "command" else 0.0,
        ]
    )
    if head.size != N_CTRL_HEAD:  # the kernel reads the map after N_CTRL_HEAD entries
        raise SimulationError(f"controller header has {head.size} entries, not {N_CTRL_HEAD}")
    return np.concatenate([head, tm.opov_deg.ravel(), tm.fpov_deg.ravel()])


def _ticks(
    dt: float, n_samples: int, settings: ControllerSettings, need_controller: bool
) -> tuple[float, int]:
    ratio = dt / settings.dt_s
    k = round(ratio)
    if k >= 1 and abs(ratio - k) < 1e-9:
        return settings.dt_s, k
    if need_controller:
        raise ConfigError(
            f"dt must be a whole multiple of the controller period {settings.dt_s:g} s for a "
            f"request profile; got dt={dt:g} s"
        )
    return dt, 1


def _run_kernel(
    model: EngineModel,
    x0: np.ndarray,
    cmds: np.ndarray,
    refs: np.ndarray,
    closed: bool,
    faults: np.ndarray,
    dt_tick: float,
    ticks_per_sample: int,
    n_samples: int,
    controller: ControllerSettings,
    integrator: IntegratorSettings,
    sense: np.ndarray | None = None,
    lag_a: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n_sub = max(1, math.ceil(dt_tick / integrator.max_step_s - 1e-9))
    h = dt_tick / n_sub
    r = x0.shape[0]
    out_x = np.empty((r, n_samples, L.N_STATE))
    out_aux = np.empty((r, n_samples, L.N_AUX))
    out_sense = np.full((r, n_samples, 2), np.nan)
    status = np.zeros((r, 2), dtype=np.int64)
    cmds = np.ascontiguousarray(cmds, dtype=np.float64).copy()
    if sense is None:  # the true outputs (the nominal flight of a replay)
        sense = np.zeros((r, cmds.shape[1], 2))
    if lag_a is None:
        lag_a = np.ones(2)
    # only the closed loop reads the gains and the trim map: an open-loop run of an
    # off-design engine (every candidate and hidden effect of the gap tools makes one)
    # need not trim it on the whole grid first
    ctrl = _ctrl_vector(model, controller) if closed else np.zeros(N_CTRL_HEAD)
    integ0 = np.zeros((r, 2))
    if closed:
        # bumpless start: the PI integrators begin where the commands equal the initial
        # valve positions (the trim angles of the first request)
        for i in range(r):
            ff_o, ff_f = feedforward(ctrl, float(refs[i, 0, 0]), float(refs[i, 0, 1]))
            if controller.ki_pc > 0:
                integ0[i, 0] = (x0[i, L.X_OPOV] - ff_o) / controller.ki_pc
            if controller.ki_mr > 0:
                integ0[i, 1] = (ff_f - x0[i, L.X_FPOV]) / controller.ki_mr
    integrate_batch(
        np.ascontiguousarray(x0),
        cmds,
        np.ascontiguousarray(refs),
        integ0,
        closed,
        ctrl,
        np.ascontiguousarray(sense, dtype=np.float64),
        np.ascontiguousarray(lag_a, dtype=np.float64),
        model.coef,
        np.ascontiguousarray(faults),
        model.table.props,
        model.thermo_grid,
        h,
        n_sub,
        ticks_per_sample,
        integrator.jac_every,
        model.state_scale,
        out_x,
        out_aux,
        out_sense,
        status,
    )
    bad = np.nonzero(status[:, 0])[0]
    if bad.size:
        i = int(bad[0])
        what = (
            "the liquid network did not converge"
            if status[i, 0] == STATUS_NETWORK
            else "the state became non-finite"
        )
        raise SimulationError(
            f"run {i} failed at t = {status[i, 1] * dt_tick:g} s: {what} (the engine left "
            "its operating envelope; check the fault severities and commands)"
        )
    return out_x, out_aux, cmds, out_sense


@lru_cache(maxsize=32)
def _nominal_cached(
    model: EngineModel,
    profile: RequestProfile,
    dt_tick: float,
    n_ticks: int,
    controller: ControllerSettings,
    integrator: IntegratorSettings,
) -> np.ndarray:
    t = np.arange(n_ticks) * dt_tick
    pw, mr = profile.at(t)
    refs = np.stack([pw / 100.0, mr], axis=1)[None]
    x0 = trim(model, float(pw[0]), float(mr[0])).state[None]
    _, _, cmds, _ = _run_kernel(
        model,
        x0,
        np.zeros((1, n_ticks, 3)),
        refs,
        True,
        fault_vector(())[None],
        dt_tick,
        n_ticks,
        1,
        controller,
        integrator,
    )
    out = cmds[0]
    out.setflags(write=False)
    return out


def nominal_commands(
    model: EngineModel,
    profile: RequestProfile,
    dt_tick: float,
    n_ticks: int,
    controller: ControllerSettings | None = None,
    integrator: IntegratorSettings | None = None,
) -> np.ndarray:
    """Valve commands ``(n_ticks, 2)`` the controller gives flying ``profile`` nominally.

    The nominal flight reads the true outputs (it is the noise-free reference every run
    of a replay shares); :func:`nominal_demands` adds the CCV demand as a third column.
    """
    return nominal_demands(model, profile, dt_tick, n_ticks, controller, integrator)[:, :2]


def nominal_demands(
    model: EngineModel,
    profile: RequestProfile,
    dt_tick: float,
    n_ticks: int,
    controller: ControllerSettings | None = None,
    integrator: IntegratorSettings | None = None,
) -> np.ndarray:
    """OPOV and FPOV commands [deg] and CCV demand [fraction; NaN: on Pc] ``(n_ticks, 3)``."""
    return _nominal_cached(
        model,
        profile,
        dt_tick,
        n_ticks,
        controller or ControllerSettings(),
        integrator or IntegratorSettings(),
    )


def _noise_model(noise: str | SensorModel | None) -> SensorModel:
    if isinstance(noise, SensorModel):
        return noise
    if noise is None or noise == "none":
        return SensorModel.none()
    if noise == "default":
        return SensorModel.default()
    raise ConfigError(f"noise must be 'default', 'none' or a SensorModel; got {describe(noise)}")


def _bytes_per_run(n_samples: int, n_ticks: int) -> float:
    """What one run allocates, roughly: commands and references per controller tick, the
    kernel's states and auxiliaries and the measured and true columns per sample."""
    per_sample = 2 * (L.N_STATE + L.N_AUX) + 2 * len(COLUMNS)
    return 8.0 * (4 * n_ticks + per_sample * n_samples)


def _check_request(
    n_runs: int, n_samples: int, n_ticks: int, duration: float, dt: float,
    faults: Sequence[tuple[str, Sequence[Fault]]], names: dict[str, str],
    labels: Sequence[str] | None = None,
) -> None:  # fmt: skip
    k = 0
    for where, fs in faults:
        for f in fs:
            label = labels[k] if labels is not None and k < len(labels) else f.spec
            k += 1
            if not 0.0 <= f.onset_s < duration:
                raise ConfigError(
                    f"{where} {label!r}: onset {f.onset_s:g} s is outside the run (0 to "
                    f"{duration:g} s)"
                )
    runs = "" if n_runs == 1 else f"{n_runs} runs of "
    check_memory(
        n_runs * _bytes_per_run(n_samples, n_ticks),
        f"{runs}{names.get('duration', 'duration')} {duration:g} s at "
        f"{names.get('dt', 'dt')} {dt:g} s ({n_samples:,} samples a run)",
    )


def check_run_size(
    profile: ProfileLike,
    *,
    power: float | None = None,
    mr: float | None = None,
    duration: float | None = None,
    dt: float = SAMPLE_INTERVAL_S,
    faults: Sequence[Fault] = (),
    names: dict[str, str] | None = None,
    labels: Sequence[str] | None = None,
) -> None:
    """Check a run's length, interval and fault onsets before anything is allocated.

    :func:`simulate_batch` makes the same checks; this lets a caller name its own options
    (``names={"duration": "--duration", "dt": "--dt", "faults": "--fault"}``) and its
    faults as the user wrote them (``labels``) in the messages.

    Raises
    ------
    ConfigError
        When ``dt`` does not divide ``duration``, an onset lies outside the run, or the run
        would need more memory than :func:`~ssme_detect.core.validate.memory_budget`.
    """
    nm = names or {}
    dt = check_positive(nm.get("dt", "dt"), dt)
    if duration is not None:
        check_positive(nm.get("duration", "duration"), duration)
    p = resolve_profile(profile, power, mr, duration)
    length = duration if duration is not None else _default_length(p)
    n_samples = check_sample_grid(
        length, dt, name=nm.get("duration", "duration"), dt_name=nm.get("dt", "dt")
    )
    need_ctl = not isinstance(p, CommandHistory)
    ctl = ControllerSettings()
    ratio = dt / ctl.dt_s
    tps = round(ratio) if need_ctl and round(ratio) >= 1 else 1
    _check_request(1, n_samples, n_samples * tps, length, dt,
                   [(nm.get("faults", "fault"), parse_faults(faults))], nm, labels)  # fmt: skip


def simulate_batch(
    scenarios: Sequence[Scenario],
    *,
    duration: float | None = None,
    dt: float = SAMPLE_INTERVAL_S,
    noise: str | SensorModel | None = "default",
    model: EngineModel | None = None,
    controller: ControllerSettings | None = None,
    integrator: IntegratorSettings | None = None,
) -> RunBatch:
    """Simulate several scenarios of equal length in one batched, parallel integration.

    Parameters
    ----------
    scenarios
        The runs. Request profiles default to ``replay`` mode, command histories to
        ``open``.
    duration
        Length [s]; by default the (common) length of the scenarios' profiles.
    dt
        Sample interval [s]; must divide ``duration`` (and, for request profiles, be a
        multiple of the 0.02 s controller period).
    noise
        ``"default"``, ``"none"`` or a :class:`SensorModel`.
    model, controller, integrator
        Engine and settings; defaults if omitted.

    Returns
    -------
    RunBatch
        Measured values, noise-free ``truth`` and per-run metadata.
    """
    if isinstance(scenarios, Scenario | str) or not isinstance(scenarios, Sequence):
        raise ConfigError(
            f"scenarios must be a sequence of Scenario objects; got {describe(scenarios)}"
        )
    if not scenarios:
        raise ConfigError("scenarios must hold at least one Scenario; got none")
    for i, sc in enumerate(scenarios):
        if not isinstance(sc, Scenario):
            raise ConfigError(
                f"scenarios[{i}] must be a Scenario (e.g. Scenario('paper', faults)); got "
                f"{describe(sc)}"
            )
    eng = model if model is not None else _default_model()
    ctl = controller or ControllerSettings()
    itg = integrator or IntegratorSettings()
    sensors = _noise_model(noise)
    dt = check_positive("dt", dt)
    profiles = [resolve_profile(s.profile, s.power, s.mr, duration) for s in scenarios]
    if duration is None:
        lengths = {_default_length(p) for p in profiles}
        if len(lengths) != 1:
            raise ConfigError(
                f"scenarios have different profile lengths {sorted(lengths)}; give duration"
            )
        duration = lengths.pop()
    n_samples = check_sample_grid(duration, dt)
    modes: list[Mode] = []
    for s, p in zip(scenarios, profiles, strict=True):
        m = s.mode or ("open" if isinstance(p, CommandHistory) else "replay")
        if (m == "open") != isinstance(p, CommandHistory):
            raise ConfigError(
                f"mode {m!r} does not fit a {type(p).__name__}: command histories run 'open', "
                "request profiles 'replay' or 'closed'"
            )
        modes.append(m)
    need_ctl = any(m != "open" for m in modes)
    dt_tick, tps = _ticks(dt, n_samples, ctl, need_ctl)
    n_ticks = n_samples * tps
    _check_request(len(scenarios), n_samples, n_ticks, float(duration), dt,
                   [(f"scenarios[{i}] fault", sc.faults) for i, sc in enumerate(scenarios)],
                   {})  # fmt: skip
    t_tick = np.arange(n_ticks) * dt_tick

    r = len(scenarios)
    cmds = np.zeros((r, n_ticks, 3))
    refs = np.zeros((r, n_ticks, 2))
    x0 = np.empty((r, L.N_STATE))
    fv = np.stack([fault_vector(s.faults) for s in scenarios])
    for i, (p, m) in enumerate(zip(profiles, modes, strict=True)):
        if isinstance(p, CommandHistory):
            cmds[i, :, :2] = p.on_grid(dt_tick, n_ticks)
            cmds[i, :, 2] = p.ccv_on_grid(dt_tick, n_ticks)
        elif m == "replay":
            cmds[i] = nominal_demands(eng, p, dt_tick, n_ticks, ctl, itg)
        else:
            pw, mr = p.at(t_tick)
            refs[i] = np.stack([pw / 100.0, mr], axis=1)
            x0[i] = trim(eng, float(pw[0]), float(mr[0])).state
            continue
        x0[i] = _steady_cached(eng, float(cmds[i, 0, 0]), float(cmds[i, 0, 1]))

    closed_runs = [i for i, m in enumerate(modes) if m == "closed"]
    sense = _sensed_offsets(scenarios, closed_runs, sensors, ctl, t_tick)
    lag_a = np.array([sensors.lag_coefficient(c, dt_tick) for c in _SENSED]) if ctl.sensed \
        else np.ones(2)  # fmt: skip
    out_x = np.empty((r, n_samples, L.N_STATE))
    out_aux = np.empty((r, n_samples, L.N_AUX))
    out_sense = np.full((r, n_samples, 2), np.nan)
    for closed in (False, True):
        sel = np.array([(m == "closed") == closed for m in modes])
        if not sel.any():
            continue
        args = (x0[sel], cmds[sel], refs[sel], closed, fv[sel], dt_tick, tps, n_samples)
        ox, oa, oc, os_ = _run_kernel(eng, *args, ctl, itg, sense[sel], lag_a)
        out_x[sel], out_aux[sel], cmds[sel], out_sense[sel] = ox, oa, oc, os_

    t_s = np.arange(n_samples) * dt
    truth = np.empty((r, n_samples, len(COLUMNS)))
    truth[:, :, :2] = cmds[:, ::tps, :2]
    truth[:, :, 2:] = out_aux[:, :, _AUX_INDEX]
    values = np.empty_like(truth)
    metas = []
    sensed_cols = [COLUMNS.index(c) for c in _SENSED]
    for i, s in enumerate(scenarios):
        rng = np.random.default_rng(s.seed)
        values[i] = sensors.apply(t_s, truth[i], COLUMNS, s.faults, rng)
        if modes[i] == "closed" and ctl.sensed:
            # the run records what the controller read (the same lag, bias, faults, noise)
            values[i][:, sensed_cols] = out_sense[i]
        metas.append(
            _meta(s, profiles[i], modes[i], t_tick, cmds[i], dt, duration, sensors, eng, itg)
        )
    return RunBatch(t_s, values, COLUMNS, UNITS, tuple(metas), truth)


#: The outputs the controller's loops read.
_SENSED = ("pc_psia", "mr")


def _sensed_offsets(
    scenarios: Sequence[Scenario],
    closed_runs: Sequence[int],
    sensors: SensorModel,
    ctl: ControllerSettings,
    t_tick: np.ndarray,
) -> np.ndarray:
    """What the Pc and MR sensors add at each control tick of each closed-loop run.

    Bias and sensor faults (:meth:`SensorModel.offset`), plus white noise drawn per tick
    from a stream of its own, a child of the scenario's seed (:class:`numpy.random.
    SeedSequence`), so the other channels' noise is the same as in a replay of the run.
    Zero for every run when the loops read the true outputs.
    """
    out = np.zeros((len(scenarios), t_tick.size, 2))
    if not ctl.sensed:
        return out
    for i in closed_runs:
        s = scenarios[i]
        gen = np.random.default_rng(np.random.SeedSequence(s.seed).spawn(1)[0])
        for j, ch in enumerate(_SENSED):
            out[i, :, j] = sensors.offset(t_tick, ch, s.faults)
            sigma = sensors.noise.get(ch, 0.0)
            if sigma > 0:
                out[i, :, j] += gen.normal(0.0, sigma, size=t_tick.size)
    return out


def simulate(
    profile: ProfileLike = "paper",
    faults: Sequence[str | Fault] | str | Fault | None = (),
    *,
    mode: Mode | None = None,
    power: float | None = None,
    mr: float | None = None,
    duration: float | None = None,
    dt: float = SAMPLE_INTERVAL_S,
    noise: str | SensorModel | None = "default",
    seed: int | None = 0,
    model: EngineModel | None = None,
    controller: ControllerSettings | None = None,
    integrator: IntegratorSettings | None = None,
) -> Run:
    """Simulate one run.

    Examples
    --------
    >>> from ssme_detect.engine import simulate
    >>> run = simulate("paper", ["opov-stuck:47.5"], noise="none")
    >>> run.n_samples, run.meta["faults"][0]["spec"]
    (200, 'opov-stuck:47.5')
    """
    sc = Scenario(
        profile=profile, faults=parse_faults(faults), seed=seed, mode=mode, power=power, mr=mr
    )
    return simulate_batch(
        [sc],
        duration=duration,
        dt=dt,
        noise=noise,
        model=model,
        controller=controller,
        integrator=integrator,
    )[0]


def _default_length(p: RequestProfile | CommandHistory) -> float:
    if isinstance(p, RequestProfile):
        return p.duration
    if p.t_s.size > 1:
        return float(p.t_s[-1] + (p.t_s[-1] - p.t_s[-2]))
    raise ConfigError("a one-row command history needs an explicit duration")


def _default_model() -> EngineModel:
    return default_engine()


@lru_cache(maxsize=256)
def _steady_cached_inner(model: EngineModel, o: float, f: float) -> np.ndarray:
    x = steady_state(model, o, f)
    x.setflags(write=False)
    return x


def _steady_cached(model: EngineModel, o: float, f: float) -> np.ndarray:
    return _steady_cached_inner(model, round(o, 12), round(f, 12))


def _meta(
    s: Scenario,
    p: RequestProfile | CommandHistory,
    mode: Mode,
    t_tick: np.ndarray,
    cmds: np.ndarray,
    dt: float,
    duration: float,
    sensors: SensorModel,
    model: EngineModel,
    itg: IntegratorSettings,
) -> dict[str, Any]:
    faults = []
    for f in s.faults:
        col = 0 if f.mode.startswith("opov") else 1
        faults.append(
            {
                "spec": f.spec,
                "mode": f.mode,
                "args": list(f.args),
                "channel": f.channel,
                "onset_s": f.onset_s,
                "bind_s": bind_time(f, t_tick, cmds[:, col]),
            }
        )
    return {
        "profile": p.name,
        "mode": mode,
        "label": s.label,
        "faults": faults,
        "seed": s.seed,
        "dt_s": dt,
        "duration_s": duration,
        "sensors": sensors.to_dict(),
        "integrator": {"max_step_s": itg.max_step_s, "jac_every": itg.jac_every},
        "params": "default" if model.params == EngineParameters() else model.params.to_dict(),
    }
