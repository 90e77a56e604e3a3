"""The calibrated engine model as one object: coefficients, thermo table and kernels.

:class:`EngineModel` binds :class:`~ssme_detect.engine.parameters.EngineParameters`
to its calibration and the thermo table, and exposes the state equations to Python
(:meth:`EngineModel.derivative`, :meth:`EngineModel.outputs`) for the trim solver,
for linearisation and for reference integrators such as ``scipy.integrate.solve_ivp``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from ssme_detect.core.errors import ConfigError, SimulationError, describe
from ssme_detect.engine import layout as L
from ssme_detect.engine.dynamics import N_WORK, rhs
from ssme_detect.engine.faults import Fault, fault_vector
from ssme_detect.engine.parameters import Calibration, EngineParameters, calibrate
from ssme_detect.engine.thermo import ThermoTable, load_thermo_table

__all__ = ["EngineModel", "default_engine"]


#: Coefficient slots that may be infinite (no slew-rate limit of a valve's own).
_MAY_BE_INF = frozenset({L.C_OPOV_SLEW, L.C_FPOV_SLEW})


@dataclass(frozen=True, eq=False)
class EngineModel:
    """A calibrated engine: parameters, thermo table, coefficients.

    Parameters
    ----------
    params
        Physical parameters; the defaults are the SSME at 104.5% RPL.
    table
        LOX/LH2 equilibrium table; the packaged one by default.
    """

    params: EngineParameters = field(default_factory=EngineParameters)
    table: ThermoTable = field(default_factory=load_thermo_table)

    @cached_property
    def calibration(self) -> Calibration:
        """The calibration of :attr:`params` (coefficients and design state)."""
        return calibrate(self.params, self.table)

    @property
    def coef(self) -> np.ndarray:
        """Coefficient vector of the compiled kernel."""
        return self.calibration.coef

    def off_design(self, changes: Mapping[int, float]) -> EngineModel:
        """A copy of this engine with coefficients ``{layout.C_*: value}`` changed after
        calibration, without recalibrating: the engine runs off the design its
        calibration assumed, as a real engine does when the model's values are wrong
        (a worn turbine, other inlet pressures, a servo's imperfections)."""
        import operator
        from dataclasses import replace

        coef = self.calibration.coef.copy()
        for key, value in changes.items():
            try:
                slot = -1 if isinstance(key, bool) else operator.index(key)
            except TypeError:
                slot = -1
            if not 0 <= slot < L.N_COEF:
                raise ConfigError(f"changes keys must be layout.C_* slots; got {describe(key)}")
            try:
                v = float(value)
            except (TypeError, ValueError):
                v = math.nan
            if math.isnan(v) or (math.isinf(v) and slot not in _MAY_BE_INF):
                raise ConfigError(f"changes[{slot}] must be a finite number; got {describe(value)}")
            coef[slot] = v
        c = coef
        for tau_x in (L.C_OPOV_TAU_X, L.C_FPOV_TAU_X):
            if not c[L.C_ACT_TAU] + c[tau_x] > 0:
                raise ConfigError(
                    f"the servo time constant must stay > 0; got {c[L.C_ACT_TAU] + c[tau_x]!r} s"
                )
        for slot, what in ((L.C_OPOV_SLEW, "slew rate"), (L.C_FPOV_SLEW, "slew rate"),
                           (L.C_OPOV_K_X, "characteristic factor"),
                           (L.C_FPOV_K_X, "characteristic factor")):  # fmt: skip
            if not c[slot] > 0:
                raise ConfigError(f"a valve's {what} must be > 0; got {describe(c[slot])}")
        for slot in (L.C_OPOV_PLAY, L.C_FPOV_PLAY):
            if not c[slot] >= 0:
                raise ConfigError(f"a valve's play must be >= 0 deg; got {describe(c[slot])}")
        model = EngineModel(self.params, self.table)
        model.__dict__["calibration"] = replace(self.calibration, coef=coef)  # the cached value
        return model

    @cached_property
    def thermo_grid(self) -> np.ndarray:
        """The table's grid as the kernel takes it: ``[mr0, dmr, n_mr, p0, dp, n_p]``."""
        t = self.table
        return np.array([t.mr0, t.dmr, t.n_mr, t.p0, t.dp, t.n_p], dtype=np.float64)

    @cached_property
    def state_scale(self) -> np.ndarray:
        """Typical magnitude of each state (design values; valve travel for positions)."""
        s = np.abs(self.calibration.design_state).copy()
        s[L.X_OPOV] = s[L.X_FPOV] = self.params.valve_max_deg
        s[L.X_CCV] = 1.0
        return s

    @property
    def pc_rpl_pa(self) -> float:
        """Chamber pressure at 100% rated power level [Pa]."""
        return float(self.coef[L.C_PC_RPL])

    def new_scratch(self) -> np.ndarray:
        """Warm start of the liquid network at the design point."""
        c = self.coef
        s = np.empty(L.N_SCRATCH)
        s[L.S_POD] = c[L.C_OM_DP] + c[L.C_P_OI]
        s[L.S_PBD] = s[L.S_POD] + c[L.C_OB_DP]
        s[L.S_PFD] = c[L.C_F_DP] + c[L.C_P_FI]
        return s

    def evaluate(
        self,
        x: np.ndarray,
        t: float = 0.0,
        cmd: tuple[float, float] | None = None,
        faults: tuple[Fault, ...] = (),
        *,
        scratch: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """State derivative and outputs at state ``x``, time ``t`` and valve command ``cmd``.

        ``cmd`` defaults to the current valve positions (so the actuators are at rest).
        Raises :class:`~ssme_detect.core.errors.SimulationError` if the liquid network does not
        converge at this state.
        """
        x = np.ascontiguousarray(x, dtype=np.float64)
        if cmd is None:
            cmd = (float(x[L.X_OPOV]), float(x[L.X_FPOV]))
        sc = self.new_scratch() if scratch is None else scratch
        xd = np.empty(L.N_STATE)
        aux = np.empty(L.N_AUX)
        st = rhs(
            x,
            float(t),
            float(t),
            float(cmd[0]),
            float(cmd[1]),
            math.nan,  # the CCV on its chamber-pressure schedule
            self.coef,
            fault_vector(faults),
            self.table.props,
            self.thermo_grid,
            sc,
            np.empty(N_WORK),
            xd,
            aux,
            True,
        )
        if st != 0:
            raise SimulationError(f"engine liquid network did not converge at state {x.tolist()}")
        return xd, aux

    def derivative(
        self,
        x: np.ndarray,
        t: float = 0.0,
        cmd: tuple[float, float] | None = None,
        faults: tuple[Fault, ...] = (),
    ) -> np.ndarray:
        """State derivative ``dx/dt`` (see :meth:`evaluate`)."""
        return self.evaluate(x, t, cmd, faults)[0]

    def outputs(self, x: np.ndarray) -> dict[str, float]:
        """Named outputs (``layout.AUX_NAMES``) at state ``x``."""
        aux = self.evaluate(x)[1]
        return {n: float(v) for n, v in zip(L.AUX_NAMES, aux, strict=True)}


@lru_cache(maxsize=1)
def default_engine() -> EngineModel:
    """The default engine, calibrated once per process (shared: do not mutate it)."""
    return EngineModel()
