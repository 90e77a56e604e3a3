r"""Simulators the gap tool can re-run: the engine model, a linked model, any callable.

A simulator maps inputs ``(R, N, m)`` on the model's grid to outputs ``(R, N, p)``.

``engine``
    The nonlinear engine model, open loop, driven by the runs' valve commands (zero-order
    hold on the grid), from the steady state of each run's first command; no sensor
    noise. Its outputs are any engine columns (the SSME's by default).
``linked:PATH``
    A saved linked model (:class:`~ssme_detect.ident.linked.LinkedModel`), its state-space
    model of eq. (12) driven by the inputs, scheduled on the runs' own chamber pressure
    (in % of rated) and mixture ratio, low-pass filtered over ``schedule_tau_s``: real
    data carry no requested power.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..errors import ConfigError, DataError
from .intake import RealRuns

__all__ = ["Simulator", "engine_simulator", "linked_simulator", "model_simulator"]

Simulator = Callable[[np.ndarray], np.ndarray]


def engine_simulator(
    dt: float, outputs: Sequence[str], inputs: Sequence[str], faults: Sequence[str] = ()
) -> Simulator:
    """The engine model, open loop on the commands (see the module notes)."""
    from ..engine import parse_faults
    from ..engine.profiles import CommandHistory
    from ..engine.simulate import COLUMNS, Scenario, simulate_batch

    if tuple(inputs) != ("opov_cmd_deg", "fpov_cmd_deg"):
        raise ConfigError(
            f"the engine model's inputs are opov_cmd_deg, fpov_cmd_deg; got {list(inputs)}"
        )
    bad = [c for c in outputs if c not in COLUMNS]
    if bad:
        raise ConfigError(f"outputs {bad} are not engine columns; they are {list(COLUMNS)}")
    idx = [COLUMNS.index(c) for c in outputs]

    def run(u: np.ndarray) -> np.ndarray:
        n = u.shape[1]
        t = np.arange(n) * dt
        scen = [
            Scenario(
                CommandHistory(t, u[i, :, 0], u[i, :, 1]), faults=parse_faults(faults), seed=None
            )
            for i in range(u.shape[0])
        ]
        batch = simulate_batch(scen, duration=n * dt, dt=dt, noise="none")
        assert batch.truth is not None
        return np.asarray(batch.truth[:, :, idx])

    return run


def _schedule(real: RealRuns, tau_s: float) -> np.ndarray:
    from ..engine import EngineModel
    from ..engine.layout import PSI

    if "pc_psia" not in real.outputs or "mr" not in real.outputs:
        raise ConfigError(
            "a linked model is scheduled on pc_psia and mr: the outputs must hold both"
        )
    rated = EngineModel().pc_rpl_pa / PSI  # chamber pressure at 100 % RPL [psia]
    pc = real.y[..., real.outputs.index("pc_psia")] / rated * 100.0
    mr = real.y[..., real.outputs.index("mr")]
    r = np.stack([pc, mr], axis=-1)
    a = 1.0 - np.exp(-real.dt / tau_s)
    out = np.empty_like(r)
    for i in range(r.shape[0]):
        x = r[i]
        good = np.isfinite(x).all(axis=1)
        if not good.any():
            raise DataError(f"run {real.names[i]!r} has no valid pc_psia and mr sample")
        prev = x[int(np.argmax(good))]
        for k in range(x.shape[0]):
            if good[k]:
                prev = prev + a * (x[k] - prev)
            out[i, k] = prev
    return out


def linked_simulator(path: str, real: RealRuns, schedule_tau_s: float = 0.5) -> Simulator:
    """A saved linked model driven by the inputs, scheduled on the runs' Pc and MR."""
    from ..ident.linked import LinkedModel
    from ..residuals import StateSpaceModel

    lm = LinkedModel.load(path)
    if lm.n_inputs != len(real.inputs) or lm.n_outputs != len(real.outputs):
        raise ConfigError(
            f"the linked model has {lm.n_inputs} inputs and {lm.n_outputs} outputs; the runs "
            f"have {len(real.inputs)} and {len(real.outputs)}"
        )
    sched = _schedule(real, schedule_tau_s)

    def run(u: np.ndarray) -> np.ndarray:
        zeros = np.zeros((*u.shape[:2], lm.n_outputs))
        return StateSpaceModel(lm).run(u, zeros, sched[: u.shape[0], : u.shape[1]]).prediction

    return run


def model_simulator(spec: str, real: RealRuns) -> tuple[Simulator, bool]:
    """The simulator of ``--model`` ``spec``, and whether it is the engine model."""
    if spec == "engine":
        return engine_simulator(real.dt, real.outputs, real.inputs), True
    if spec.startswith("linked:"):
        return linked_simulator(spec.split(":", 1)[1], real), False
    raise ConfigError(f"--model must be 'engine' or 'linked:PATH'; got {spec!r}")
