"""Steady states of the engine: for given valve angles, and for a requested Pc and MR.

A steady state zeroes every state derivative with the actuators at rest (the valve
positions equal their commands). :func:`steady_state` solves for the seven states that
are not valve positions given the OPOV and FPOV angles; :func:`trim` solves the same
equations together with ``Pc = power/100 * Pc_RPL`` and ``MR = mr`` for the two valve
angles too. Both use Powell's hybrid method (``scipy.optimize.root``) on equations
scaled by each state's design magnitude, and continue from the design point in small
steps when a direct solve fails.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import root

from ssme_detect.core.errors import SimulationError
from ssme_detect.core.validate import check_in_range
from ssme_detect.engine import layout as L
from ssme_detect.engine.model import EngineModel

__all__ = [
    "MR_RANGE",
    "POWER_RANGE",
    "TrimMap",
    "TrimPoint",
    "steady_state",
    "trim",
    "trim_map",
]

POWER_RANGE = (65.0, 111.0)  # % RPL: the SSME envelope 67-109% with a small margin
MR_RANGE = (5.0, 7.0)
_FREE = np.array([L.X_WF, L.X_WO, L.X_PFPB, L.X_POPB, L.X_PHGM, L.X_PC, L.X_CCV])
_TOL = 1e-10


@dataclass(frozen=True)
class TrimPoint:
    """A steady operating point.

    Attributes
    ----------
    power_pct, mr
        The operating condition (chamber pressure in % of rated power level, mixture ratio).
    opov_deg, fpov_deg
        Valve angles that hold it.
    state
        Steady state vector (``layout`` order).
    outputs
        Named outputs at the steady state (``layout.AUX_NAMES``).
    """

    power_pct: float
    mr: float
    opov_deg: float
    fpov_deg: float
    state: np.ndarray
    outputs: dict[str, float]


def _residual_steady(model: EngineModel, z: np.ndarray, base: np.ndarray) -> np.ndarray:
    x = base.copy()
    x[_FREE] = z * model.state_scale[_FREE]
    xd, _ = model.evaluate(x)
    return xd[_FREE] / model.state_scale[_FREE]


def steady_state(
    model: EngineModel, opov_deg: float, fpov_deg: float, guess: np.ndarray | None = None
) -> np.ndarray:
    """Steady state with the OPOV and FPOV held at the given angles.

    Raises
    ------
    SimulationError
        If no steady state is found (the valves starve the engine, for instance).
    """
    check_in_range("opov_deg", opov_deg, 0.0, model.params.valve_max_deg, "deg")
    check_in_range("fpov_deg", fpov_deg, 0.0, model.params.valve_max_deg, "deg")
    base = (model.calibration.design_state if guess is None else np.asarray(guess)).copy()
    base[L.X_OPOV], base[L.X_FPOV] = opov_deg, fpov_deg
    sol = _solve(lambda z: _residual_steady(model, z, base), base[_FREE] / model.state_scale[_FREE])
    if sol is None and guess is None:
        # continue from the design angles in steps
        x = model.calibration.design_state.copy()
        o0, f0 = x[L.X_OPOV], x[L.X_FPOV]
        for a in np.linspace(0.0, 1.0, 11)[1:]:
            x = steady_state(model, o0 + a * (opov_deg - o0), f0 + a * (fpov_deg - f0), x)
        return x
    if sol is None:
        raise SimulationError(
            f"no steady state found with OPOV at {opov_deg:g} deg and FPOV at {fpov_deg:g} deg"
        )
    base[_FREE] = sol * model.state_scale[_FREE]
    return base


def _solve(fun, z0: np.ndarray) -> np.ndarray | None:  # type: ignore[no-untyped-def]
    try:
        res = root(fun, z0, method="hybr", options={"xtol": 1e-13, "maxfev": 4000})
    except SimulationError:
        return None
    if not np.all(np.isfinite(res.x)):
        return None
    try:
        r = fun(res.x)
    except SimulationError:
        return None
    if np.max(np.abs(r)) > _TOL:
        return None
    return np.asarray(res.x)


def _residual_trim(model: EngineModel, z: np.ndarray, pc: float, mr: float) -> np.ndarray:
    x = model.calibration.design_state.copy()
    x[_FREE] = z[:-2] * model.state_scale[_FREE]
    x[L.X_OPOV], x[L.X_FPOV] = z[-2] * 100.0, z[-1] * 100.0
    xd, aux = model.evaluate(x)
    out = np.empty(len(z))
    out[:-2] = xd[_FREE] / model.state_scale[_FREE]
    out[-2] = aux[L.A_PC] * L.PSI / pc - 1.0
    out[-1] = aux[L.A_MR] / mr - 1.0
    return out


def _trim_from(
    model: EngineModel, power_pct: float, mr: float, x0: np.ndarray
) -> np.ndarray | None:
    pc = power_pct / 100.0 * model.pc_rpl_pa
    z0 = np.concatenate(
        [x0[_FREE] / model.state_scale[_FREE], [x0[L.X_OPOV] / 100.0, x0[L.X_FPOV] / 100.0]]
    )
    z = _solve(lambda z: _residual_trim(model, z, pc, mr), z0)
    if z is None:
        return None
    x = x0.copy()
    x[_FREE] = z[:-2] * model.state_scale[_FREE]
    x[L.X_OPOV], x[L.X_FPOV] = z[-2] * 100.0, z[-1] * 100.0
    return x


def trim(
    model: EngineModel, power_pct: float, mr: float, guess: np.ndarray | None = None
) -> TrimPoint:
    """Find the OPOV and FPOV angles that hold ``Pc = power_pct % RPL`` and ``MR = mr``.

    Parameters
    ----------
    model
        The engine.
    power_pct
        Chamber pressure in percent of rated power level, within ``POWER_RANGE``.
    mr
        Engine mixture ratio (O/F), within ``MR_RANGE``.
    guess
        A nearby steady state to start from; by default the design point, with
        continuation in steps of power and MR if a direct solve fails.
    """
    power_pct = check_in_range("power_pct", power_pct, *POWER_RANGE, unit="% RPL")
    mr = check_in_range("mr", mr, *MR_RANGE)
    x0 = model.calibration.design_state if guess is None else np.asarray(guess, dtype=float)
    x = _trim_from(model, power_pct, mr, x0)
    if x is None:
        p0 = model.params.power_design_pct
        m0 = model.params.mr_design
        x = model.calibration.design_state.copy()
        for a in np.linspace(0.0, 1.0, 9)[1:]:
            nxt = _trim_from(model, p0 + a * (power_pct - p0), m0 + a * (mr - m0), x)
            if nxt is None:
                raise SimulationError(
                    f"trim failed: no steady state with Pc at {power_pct:g}% RPL and MR {mr:g}"
                )
            x = nxt
    if not (
        0.0 < x[L.X_OPOV] < model.params.valve_max_deg
        and 0.0 < x[L.X_FPOV] < model.params.valve_max_deg
    ):
        raise SimulationError(
            f"trim at {power_pct:g}% RPL, MR {mr:g} needs valve angles outside their travel: "
            f"OPOV {x[L.X_OPOV]:.2f} deg, FPOV {x[L.X_FPOV]:.2f} deg"
        )
    return TrimPoint(power_pct, mr, float(x[L.X_OPOV]), float(x[L.X_FPOV]), x, model.outputs(x))


@dataclass(frozen=True)
class TrimMap:
    """Trim valve angles on a uniform (power, MR) grid, the controller's feed-forward."""

    power_pct: np.ndarray
    mr: np.ndarray
    opov_deg: np.ndarray  # (n_power, n_mr)
    fpov_deg: np.ndarray
    states: np.ndarray  # (n_power, n_mr, N_STATE)


@lru_cache(maxsize=8)
def trim_map(model: EngineModel, n_power: int = 11, n_mr: int = 5) -> TrimMap:
    """Trim the engine on a grid over ``POWER_RANGE`` x ``MR_RANGE`` (by continuation)."""
    pw = np.linspace(*POWER_RANGE, n_power)
    mrs = np.linspace(*MR_RANGE, n_mr)
    states = np.empty((n_power, n_mr, L.N_STATE))
    start = trim(model, float(pw[-1]), float(mrs[n_mr // 2])).state
    for i in range(n_power - 1, -1, -1):
        row = start
        for j in range(n_mr // 2, n_mr):
            row = trim(model, float(pw[i]), float(mrs[j]), row).state
            states[i, j] = row
        row = states[i, n_mr // 2]
        for j in range(n_mr // 2 - 1, -1, -1):
            row = trim(model, float(pw[i]), float(mrs[j]), row).state
            states[i, j] = row
        start = states[i, n_mr // 2]
    return TrimMap(pw, mrs, states[..., L.X_OPOV].copy(), states[..., L.X_FPOV].copy(), states)
