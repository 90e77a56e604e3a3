r"""Simulating the campaign's runs: fault-free sets cheaply, fault runs in full.

The engine model is deterministic and the campaign's controller (:data:`CONTROLLER`)
reads the true outputs, so the noise-free trajectory of a fault-free run depends on the
profile and the loop alone: the noise seed changes only the sensor noise. (The engine's
default controller reads the *sensed* outputs, so its fault-free closed-loop runs differ
from seed to seed and would need one integration each; the campaign keeps the rest of
that controller, its limits, tracking anti-windup and CCV on the requested power.) A
fault-free set of one condition is therefore one noise-free integration plus the sensor
model applied with each seed, which is exactly
what :func:`~ssme_detect.engine.simulate_batch` produces run by run (checked in
``tests/bench/test_campaign_runs.py``); thousands of engine-hours cost seconds.

A fault run is integrated in full. Its *binding* sample is where the fault starts to act:
the onset for most modes, the first sample at which the command in force passes the
stuck angle for a stuck valve (``bind_s`` of the run's metadata), and, for a frozen
valve, the first sample after the onset at which its true position leaves the nominal
run's by :data:`FROZEN_BIND_DEG`; a fault that never binds within the run has bind -1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from ssme_detect.bench.campaign import BenchCase, CampaignSettings, Condition, bench_profile
from ssme_detect.engine import parse_faults
from ssme_detect.engine.plant import PAPER_OUTPUTS
from ssme_detect.engine.sensors import DEFAULT_NOISE, SensorModel
from ssme_detect.engine.simulate import (
    COLUMNS,
    ControllerSettings,
    Mode,
    Scenario,
    simulate_batch,
)
from ssme_detect.ssme.engine_residuals import schedule_of
from ssme_detect.ssme.identification import INPUTS

__all__ = [
    "CONTROLLER",
    "FROZEN_BIND_DEG",
    "POSITIONS",
    "RunArrays",
    "fault_runs",
    "nominal_runs",
    "nominal_truth",
    "sensor_model",
]

#: Valve position columns (measured on the real engine; used by the cmd-vs-pos check).
POSITIONS: tuple[str, ...] = ("opov_pos_deg", "fpov_pos_deg")
#: Departure of a frozen valve from its nominal position that counts as binding [deg].
FROZEN_BIND_DEG = 0.05

_IDX = {c: i for i, c in enumerate(COLUMNS)}
_U = [_IDX[c] for c in INPUTS]
_Y = [_IDX[c] for c in PAPER_OUTPUTS]
_P = [_IDX[c] for c in POSITIONS]


#: The campaign's controller: the engine's default, reading the true outputs.
CONTROLLER = ControllerSettings(sensed=False)


def sensor_model(level: float) -> SensorModel:
    """The default sensor noise scaled by ``level``."""
    return SensorModel(noise={k: v * level for k, v in DEFAULT_NOISE.items()})


@dataclass(frozen=True, eq=False)
class RunArrays:
    """Runs of one condition, time-first.

    Attributes
    ----------
    u, y, pos
        Valve commands ``(R, N, 2)``, measured outputs ``(R, N, 4)`` and measured valve
        positions ``(R, N, 2)``.
    y_true
        Noise-free measured outputs ``(R, N, 4)``: the process outputs plus any sensor
        fault, without sensor noise.
    y_nominal
        The noise-free outputs of the condition's fault-free run ``(N, 4)``.
    sched
        The schedule (requested power and MR) ``(1, N, 2)``, shared by every run.
    bind
        Binding sample per run (-1: never binds; fault-free runs have -1).
    """

    u: np.ndarray
    y: np.ndarray
    pos: np.ndarray
    y_true: np.ndarray
    y_nominal: np.ndarray
    sched: np.ndarray
    bind: np.ndarray

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.u.shape[0])


def nominal_truth(cond: Condition, settings: CampaignSettings) -> np.ndarray:
    """Noise-free values ``(N, n_columns)`` of the condition's fault-free run."""
    prof = bench_profile(cond.profile, settings.duration_s)
    batch = simulate_batch(
        [Scenario(prof, seed=None, mode=cast(Mode, cond.mode))],
        duration=settings.duration_s,
        dt=settings.dt,
        noise="none",
        controller=CONTROLLER,
    )
    return np.asarray(batch.noise_free()[0])


def _schedule(cond: Condition, settings: CampaignSettings) -> np.ndarray:
    prof = bench_profile(cond.profile, settings.duration_s)
    n = round(settings.duration_s / settings.dt)
    return schedule_of(prof, np.arange(n) * settings.dt)[None]


def nominal_runs(
    cond: Condition,
    settings: CampaignSettings,
    seeds: Sequence[int] | np.ndarray,
    truth: np.ndarray,
) -> RunArrays:
    """Fault-free runs of ``cond`` with the given noise seeds (see the module notes)."""
    sensors = sensor_model(cond.noise)
    t = np.arange(truth.shape[0]) * settings.dt
    vals = np.stack(
        [sensors.apply(t, truth, COLUMNS, (), np.random.default_rng(int(s))) for s in seeds]
    )
    n = len(seeds)
    return RunArrays(
        u=vals[:, :, _U],
        y=vals[:, :, _Y],
        pos=vals[:, :, _P],
        y_true=np.broadcast_to(truth[:, _Y], (n, *truth[:, _Y].shape)),
        y_nominal=truth[:, _Y],
        sched=_schedule(cond, settings),
        bind=np.full(n, -1, dtype=np.intp),
    )


def fault_runs(
    cond: Condition,
    cases: Sequence[BenchCase],
    settings: CampaignSettings,
    truth: np.ndarray,
) -> RunArrays:
    """The fault runs ``cases`` (all of condition ``cond``), integrated in full."""
    prof = bench_profile(cond.profile, settings.duration_s)
    dt = settings.dt
    scen = []
    for c in cases:
        k = round(c.onset_s / dt)
        col = _IDX["opov_cmd_deg"] if c.label.startswith("opov") else _IDX["fpov_cmd_deg"]
        spec = c.spec(float(truth[k, col]) if c.is_stuck else None)
        scen.append(
            Scenario(prof, faults=parse_faults(spec), seed=c.seed, mode=cast(Mode, cond.mode))
        )
    batch = simulate_batch(
        scen,
        duration=settings.duration_s,
        dt=dt,
        noise=sensor_model(cond.noise),
        controller=CONTROLLER,
    )
    truth_all = batch.noise_free()
    binds = np.empty(len(cases), dtype=np.intp)
    for i, (c, meta) in enumerate(zip(cases, batch.metas, strict=True)):
        k0 = round(c.onset_s / dt)
        if c.label.endswith("-frozen"):
            j = _IDX["opov_pos_deg"] if c.label.startswith("opov") else _IDX["fpov_pos_deg"]
            gap = np.abs(truth_all[i, k0:, j] - truth[k0:, j])
            hit = np.nonzero(gap >= FROZEN_BIND_DEG)[0]
            binds[i] = k0 + int(hit[0]) if hit.size else -1
        else:
            b = meta["faults"][0]["bind_s"]
            binds[i] = -1 if b is None else math.ceil(float(b) / dt - 1e-9)
    vals = batch.values
    # what the sensors would read without noise: the process outputs plus any sensor fault
    t = np.arange(vals.shape[1]) * dt
    clean = np.stack(
        [SensorModel.none().apply(t, truth_all[i], COLUMNS, sc.faults) for i, sc in enumerate(scen)]
    )
    return RunArrays(
        u=vals[:, :, _U],
        y=vals[:, :, _Y],
        pos=vals[:, :, _P],
        y_true=clean[:, :, _Y],
        y_nominal=truth[:, _Y],
        sched=_schedule(cond, settings),
        bind=binds,
    )
