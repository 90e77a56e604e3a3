r"""Simulators the gap tool can re-run: the engine model, a linked model, any callable.

A simulator maps inputs ``(R, N, m)`` on the model's grid to outputs ``(R, N, p)``.

``engine``
    The nonlinear engine model, open loop, driven by the runs' valve commands (zero-order
    hold on the grid), from the steady state of each run's first command; no sensor
    noise. Its outputs are any engine columns (the SSME's by default). The process
    effects ``turbine-efficiency`` and ``inlet-pressure`` run it off its design
    (:func:`off_design_engine`).
``plant:PATH``
    A saved model of any plant (:class:`~ssme_detect.workflow.model.PlantModel`, written by
    ``ssme-detect identify --data``), run from the steady state of each run's first input;
    any object of the :class:`~ssme_detect.core.plant.Plant` protocol is re-run the same
    way from Python (:func:`plant_simulator`).
``linked:PATH``
    A saved linked model (:class:`~ssme_detect.ident.linked.LinkedModel`), its state-space
    model of eq. (12) driven by the inputs. Real data carry no requested power, so the
    schedule is the operating point (67-109 %, MR 5.5-6.5) whose trim commands
    :math:`u_0(r)` are nearest the inputs low-passed over ``schedule_tau_s``: a function
    of the inputs alone, as a simulator must be.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.intake import RealRuns
from ssme_detect.core.plant import Plant
from ssme_detect.gap.feedback import FeedbackTerm, StateSpace, simulate_feedback

if TYPE_CHECKING:
    from ssme_detect.engine import EngineModel
    from ssme_detect.engine.faults import Fault

__all__ = [
    "EngineSimulator",
    "Simulator",
    "engine_faults",
    "engine_simulator",
    "linked_simulator",
    "model_simulator",
    "off_design_engine",
    "plant_simulator",
]

Simulator = Callable[[np.ndarray], np.ndarray]


def off_design_engine(
    *, hpft_efficiency_loss: float = 0.0, inlet_offset_psia: float = 0.0
) -> EngineModel:
    """The default engine calibrated as usual, then run off its design: the HPFT turbine
    efficiency lowered by ``hpft_efficiency_loss`` (a fraction) and both pump inlet
    pressures offset by ``inlet_offset_psia``, without recalibrating (so the change shows,
    as it would on a real engine whose model assumed the design values)."""
    from ssme_detect.engine import layout as L
    from ssme_detect.engine.model import default_engine

    model = default_engine()  # calibrated once
    c = model.coef
    return model.off_design(
        {
            L.C_ETAT_F: c[L.C_ETAT_F] * (1.0 - hpft_efficiency_loss),
            L.C_P_OI: c[L.C_P_OI] + inlet_offset_psia * L.PSI,
            L.C_P_FI: c[L.C_P_FI] + inlet_offset_psia * L.PSI,
        }
    )


def engine_faults(specs: Sequence[str]) -> tuple[Fault, ...]:
    """``specs`` parsed, refusing sensor faults: the simulated outputs here are
    noise-free, and a sensor fault belongs to the real side."""
    from ssme_detect.engine.faults import parse_faults

    parsed = parse_faults(list(specs))
    sensor = [f.spec for f in parsed if f.is_sensor]
    if sensor:
        raise ConfigError(
            f"faults must be engine faults (the outputs are noise-free); got {sensor}"
        )
    return parsed


class EngineSimulator:
    """The engine model, open loop on the commands (see the module notes), with engine
    ``faults`` if given (e.g. a stuck valve, to simulate training data); process effects
    give a modified copy (:meth:`with_effect`)."""

    def __init__(
        self,
        dt: float,
        outputs: Sequence[str],
        inputs: Sequence[str],
        *,
        hpft_efficiency_loss: float = 0.0,
        inlet_offset_psia: float = 0.0,
        faults: Sequence[str] = (),
    ) -> None:
        from ssme_detect.engine.simulate import COLUMNS

        if tuple(inputs) != ("opov_cmd_deg", "fpov_cmd_deg"):
            raise ConfigError(
                f"the engine model's inputs are opov_cmd_deg, fpov_cmd_deg; got {list(inputs)}"
            )
        bad = [c for c in outputs if c not in COLUMNS]
        if bad:
            raise ConfigError(f"outputs {bad} are not engine columns; they are {list(COLUMNS)}")
        self.dt, self.outputs, self.inputs = dt, tuple(outputs), tuple(inputs)
        self._idx = [COLUMNS.index(c) for c in outputs]
        self.loss, self.offset = float(hpft_efficiency_loss), float(inlet_offset_psia)
        self.faults = tuple(f.spec for f in engine_faults(faults))
        self._model = (
            off_design_engine(hpft_efficiency_loss=self.loss, inlet_offset_psia=self.offset)
            if self.loss or self.offset
            else None
        )

    @property
    def design_inputs(self) -> dict[str, float]:
        """The valves' design positions [deg] (where the model's flow characteristics
        were calibrated)."""
        from ssme_detect.engine import layout as L
        from ssme_detect.engine.model import default_engine

        c = (self._model or default_engine()).coef
        return {"opov_cmd_deg": float(c[L.C_TH_OPOV_D]), "fpov_cmd_deg": float(c[L.C_TH_FPOV_D])}

    def with_effect(self, name: str, theta: float) -> EngineSimulator:
        """This engine with the process effect ``name`` at ``theta`` added."""
        loss, offset = self.loss, self.offset
        if name == "turbine-efficiency":
            loss = theta
        elif name == "inlet-pressure":
            offset = theta
        else:
            raise ConfigError(f"the engine has no process effect {name!r}")
        return EngineSimulator(self.dt, self.outputs, self.inputs, hpft_efficiency_loss=loss,
                               inlet_offset_psia=offset, faults=self.faults)  # fmt: skip

    def __call__(self, u: np.ndarray) -> np.ndarray:
        from ssme_detect.engine.faults import parse_faults
        from ssme_detect.engine.profiles import CommandHistory
        from ssme_detect.engine.simulate import Scenario, simulate_batch

        n = u.shape[1]
        t = np.arange(n) * self.dt
        scen = [
            Scenario(
                CommandHistory(t, u[i, :, 0], u[i, :, 1]),
                faults=parse_faults(list(self.faults)),
                seed=None,
            )
            for i in range(u.shape[0])
        ]
        batch = simulate_batch(scen, duration=n * self.dt, dt=self.dt, noise="none",
                               model=self._model)  # fmt: skip
        return np.asarray(batch.noise_free()[:, :, self._idx])


def engine_simulator(dt: float, outputs: Sequence[str], inputs: Sequence[str]) -> EngineSimulator:
    """The engine model, open loop on the commands (see the module notes)."""
    return EngineSimulator(dt, outputs, inputs)


def _schedule_from_inputs(lm: Any, u: np.ndarray, dt: float, tau_s: float) -> np.ndarray:
    """The operating point whose trim commands are nearest each sample's (low-passed)."""
    from scipy.spatial import cKDTree

    pw, mr = np.meshgrid(np.linspace(67.0, 109.0, 85), np.linspace(5.5, 6.5, 41), indexing="ij")
    grid = np.stack([pw.ravel(), mr.ravel()], axis=1)
    u0 = np.asarray(lm.scheduled(grid).u0)
    scale = u0.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    tree = cKDTree(u0 / scale)
    a = 1.0 - np.exp(-dt / tau_s)
    smooth = u.copy()
    for k in range(1, u.shape[1]):
        smooth[:, k] = smooth[:, k - 1] + a * (u[:, k] - smooth[:, k - 1])
    _, idx = tree.query(smooth.reshape(-1, u.shape[2]) / scale)
    return grid[idx].reshape(*u.shape[:2], 2)


def linked_simulator(path: str, real: RealRuns, schedule_tau_s: float = 0.5) -> Simulator:
    """A saved linked model driven by the inputs (see the module notes)."""
    import warnings

    from ssme_detect.ident.linked import ExtrapolationWarning, LinkedModel
    from ssme_detect.residuals.generators import StateSpaceModel

    lm = LinkedModel.load(path)
    if abs(lm.dt - real.dt) > 1e-3 * lm.dt:
        raise ConfigError(
            f"the linked model is sampled every {lm.dt:g} s and the runs every {real.dt:g} s; "
            f"resample them onto its interval (--dt {lm.dt:g})"
        )
    if lm.n_inputs != len(real.inputs) or lm.n_outputs != len(real.outputs):
        raise ConfigError(
            f"the linked model has {lm.n_inputs} inputs and {lm.n_outputs} outputs; the runs "
            f"have {len(real.inputs)} and {len(real.outputs)}"
        )

    def run(u: np.ndarray) -> np.ndarray:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            sched = _schedule_from_inputs(lm, u, real.dt, schedule_tau_s)
            zeros = np.zeros((*u.shape[:2], lm.n_outputs))
            return StateSpaceModel(lm).run(u, zeros, sched).prediction

    return run


def plant_simulator(
    plant: Plant, real: RealRuns, *, name: str = "simulator", seed: int = 0
) -> Simulator:
    """``plant.simulate`` as the gap tool's simulator of ``real``'s runs.

    The gap tool re-runs its simulator many times (each candidate effect, the held-out
    runs) and needs the same answer for the same inputs: a plant with randomness of its own
    (sensor noise) draws it from ``seed`` afresh on every call, so the calls agree; a
    noise-free plant (an identified model) is unaffected.

    Raises
    ------
    ConfigError
        When the plant's inputs or outputs are not the runs' (names and order), or its
        sample interval differs from theirs by more than 0.1 %.
    """
    if not isinstance(plant, Plant):
        raise ConfigError(f"{name} must be a Plant or a callable u -> y; got {describe(plant)}")
    for side, have, want in (
        ("inputs", tuple(plant.input_names), real.inputs),
        ("outputs", tuple(plant.output_names), real.outputs),
    ):
        if have != tuple(want):
            raise ConfigError(
                f"{name}: the plant's {side} {list(have)} must be the runs' {list(want)} "
                "(same names, same order; rename the columns or choose them)"
            )
    if abs(float(plant.dt) - real.dt) > 1e-3 * real.dt:
        raise ConfigError(
            f"{name}: the plant is sampled every {float(plant.dt):g} s and the runs every "
            f"{real.dt:g} s; resample the runs onto the plant's interval (--dt)"
        )

    return _PlantRun(plant, seed)


class _PlantRun:
    """``plant.simulate`` with a fixed seed; ``feedback`` where the plant gives its
    state-space form (``state_space()``: the feedback effects,
    :mod:`~ssme_detect.gap.feedback`)."""

    def __init__(self, plant: Plant, seed: int) -> None:
        self.plant = plant
        self.seed = seed
        form = getattr(plant, "state_space", None)
        self.state_space: StateSpace | None = None
        if callable(form):
            self.state_space = StateSpace(*form())

    def __call__(self, u: np.ndarray) -> np.ndarray:
        out = self.plant.simulate(u, rng=np.random.default_rng(self.seed))
        return np.asarray(out, dtype=np.float64)

    def feedback(self, u: np.ndarray, terms: Sequence[FeedbackTerm]) -> np.ndarray:
        """The plant's outputs with the forces ``terms`` fed back to its inputs."""
        if self.state_space is None:
            raise ConfigError("this plant gives no state-space form: feedback cannot be run")
        return simulate_feedback(self.state_space, np.asarray(u, dtype=np.float64), terms)


def model_simulator(spec: str, real: RealRuns) -> tuple[Simulator, bool]:
    """The simulator of ``--model`` ``spec``, and whether it is the engine model."""
    if spec == "engine":
        return engine_simulator(real.dt, real.outputs, real.inputs), True
    if spec.startswith("linked:"):
        return linked_simulator(spec.split(":", 1)[1], real), False
    if spec.startswith("plant:"):
        from ssme_detect.workflow.model import load_plant_model

        return plant_simulator(load_plant_model(spec.split(":", 1)[1]), real, name="--model"), False
    raise ConfigError(
        f"--model must be 'engine', 'plant:PATH' or 'linked:PATH'; got {describe(spec)}"
    )
