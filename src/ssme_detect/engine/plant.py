"""The SSME engine model as a :class:`~ssme_detect.core.plant.Plant`.

Inputs are the OPOV and FPOV commands (deg), outputs the paper's four measurements
(chamber pressure, mixture ratio, HPFT and HPOT speeds) or any outputs named.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_positive
from ssme_detect.engine import layout as L
from ssme_detect.engine.channels import COMMAND_INPUTS, PAPER_OUTPUTS, SAMPLE_INTERVAL_S
from ssme_detect.engine.faults import Fault, parse_faults
from ssme_detect.engine.model import EngineModel
from ssme_detect.engine.profiles import CommandHistory
from ssme_detect.engine.sensors import SensorModel
from ssme_detect.engine.simulate import COLUMNS, UNITS, IntegratorSettings, Scenario, simulate_batch
from ssme_detect.engine.trim import steady_state

__all__ = ["PAPER_OUTPUTS", "SSMEPlant"]


@dataclass(frozen=True, eq=False)
class SSMEPlant:
    """The engine model, driven open loop by valve commands.

    Parameters
    ----------
    model
        The engine (defaults to the calibrated SSME).
    dt
        Sample interval [s].
    outputs
        Output channel names (any of ``simulate.COLUMNS`` except the commands).
    sensors
        Sensor layer; noise-free by default, so that a caller adds its own noise.
    faults
        Faults present in every run.
    ccv
        The CCV demand: ``"hold"`` (the default) holds it at the schedule's position for
        the first command's steady state, as the controller does while the power it is
        asked for stays constant (an experiment about an operating point); ``"pc"``
        lets it follow the engine's chamber pressure, as 0.3's engine did.
    """

    model: EngineModel = field(default_factory=EngineModel)
    dt: float = SAMPLE_INTERVAL_S
    outputs: tuple[str, ...] = PAPER_OUTPUTS
    sensors: SensorModel = field(default_factory=SensorModel.none)
    faults: tuple[Fault, ...] = ()
    integrator: IntegratorSettings = field(default_factory=IntegratorSettings)
    ccv: Literal["hold", "pc"] = "hold"

    def __post_init__(self) -> None:
        check_positive("dt", self.dt)
        if self.ccv not in ("hold", "pc"):
            raise ConfigError(f"ccv must be 'hold' or 'pc'; got {describe(self.ccv)}")
        bad = [o for o in self.outputs if o not in COLUMNS or o.endswith("_cmd_deg")]
        if bad or not self.outputs:
            raise ConfigError(
                f"outputs must be non-empty and among {list(COLUMNS[2:])}; got {list(self.outputs)}"
            )
        object.__setattr__(self, "faults", parse_faults(self.faults))

    @property
    def input_names(self) -> tuple[str, ...]:
        """``("opov_cmd_deg", "fpov_cmd_deg")``."""
        return COMMAND_INPUTS

    @property
    def input_units(self) -> tuple[str, ...]:
        """``("deg", "deg")``."""
        return ("deg", "deg")

    @property
    def output_names(self) -> tuple[str, ...]:
        """The output channels."""
        return self.outputs

    @property
    def output_units(self) -> tuple[str, ...]:
        """Units of the output channels."""
        return tuple(UNITS[COLUMNS.index(o)] for o in self.outputs)

    def simulate(
        self, u: np.ndarray, *, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """Outputs for valve commands ``u`` ``(n_samples, 2)`` or ``(n_runs, n_samples, 2)``."""
        arr = np.asarray(u, dtype=np.float64)
        single = arr.ndim == 2
        if single:
            arr = arr[None]
        if arr.ndim != 3 or arr.shape[2] != 2 or arr.shape[1] < 1:
            raise DataError(
                "u must have shape (n_samples, 2) or (n_runs, n_samples, 2) of OPOV and FPOV "
                f"commands; got {describe(u)}"
            )
        if not np.all(np.isfinite(arr)):
            raise DataError("u must be finite (no NaN or inf commands)")
        n = arr.shape[1]
        t = np.arange(n) * self.dt
        seeds: Sequence[int | None]
        if isinstance(rng, np.random.Generator):
            seeds = [int(s) for s in np.asarray(rng.integers(0, 2**63 - 1, size=arr.shape[0]))]
        else:
            base = np.random.SeedSequence(rng)
            seeds = [int(s.generate_state(1)[0]) for s in base.spawn(arr.shape[0])]
        scen = [
            Scenario(
                CommandHistory(t, a[:, 0], a[:, 1], ccv_frac=self._ccv(a, n)),
                self.faults,
                seed=s,
                mode="open",
            )
            for a, s in zip(arr, seeds, strict=True)
        ]
        batch = simulate_batch(
            scen,
            duration=n * self.dt,
            dt=self.dt,
            noise=self.sensors,
            model=self.model,
            integrator=self.integrator,
        )
        y = batch.select(list(self.outputs))
        return y[0] if single else y

    def _ccv(self, u: np.ndarray, n: int) -> np.ndarray | None:
        """The CCV demand held at its steady position for the first command (or None)."""
        if self.ccv == "pc":
            return None
        x0 = steady_state(self.model, float(u[0, 0]), float(u[0, 1]))
        return np.full(n, float(x0[L.X_CCV]))
