"""LOX/LH2 combustion-gas properties from a precomputed equilibrium table.

The table (``data/lox_lh2_equilibrium.json``, written by ``scripts/make_thermo_table.py``
with Cantera and CoolProp) holds, on a uniform grid of mixture ratio :math:`MR` (O/F by
mass) and pressure :math:`p`, the adiabatic equilibrium gas properties of LOX/LH2:

==========  ======================  ==========================================
index       JSON key                quantity
==========  ======================  ==========================================
``T_K``     ``t_k``                 equilibrium temperature [K]
``R``       ``r_j_kgk``             gas constant :math:`R_u/\\bar M` [J/(kg K)]
``GAMMA``   ``gamma``               frozen :math:`\\gamma = c_p/c_v` [-]
``CP``      ``cp_j_kgk``            frozen :math:`c_p` [J/(kg K)]
``CSTAR``   ``cstar_m_s``           equilibrium characteristic velocity [m/s]
==========  ======================  ==========================================

plus CoolProp propellant and pump data (``propellants``) and the reactant states
(``reactants``). Values between nodes are bilinear interpolants; outside the grid the
inputs are **clamped** to its edges (never extrapolated). With

.. math::

    x = \\operatorname{clip}\\left(\\frac{MR - MR_0}{\\Delta MR}, 0, n_{MR} - 1\\right), \\quad
    i = \\min(\\lfloor x \\rfloor, n_{MR} - 2), \\quad a = x - i,

and likewise :math:`y, j, b` for :math:`p`, every property is

.. math::

    f = (1-a)(1-b) f_{i,j} + a(1-b) f_{i+1,j} + (1-a) b f_{i,j+1} + a b f_{i+1,j+1}.

Because the grid is uniform the cell is found in O(1). :func:`lookup` is the compiled
scalar kernel for the engine's right-hand side; :meth:`ThermoTable.gas` is the numpy
version of the same formula. NaN inputs give NaN outputs (the cell index is still kept
inside the array).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from ssme_detect.core.errors import DataError, describe

__all__ = [
    "CP",
    "CSTAR",
    "GAMMA",
    "N_PROPS",
    "PROPERTY_KEYS",
    "SCHEMA",
    "T_K",
    "GasProperties",
    "R",
    "ThermoTable",
    "load_thermo_table",
    "lookup",
    "lookup_scalar",
]

SCHEMA = "ssme-detect/thermo-table/1"
T_K, R, GAMMA, CP, CSTAR = 0, 1, 2, 3, 4
N_PROPS = 5
PROPERTY_KEYS = ("t_k", "r_j_kgk", "gamma", "cp_j_kgk", "cstar_m_s")
_DATA_PACKAGE = "ssme_detect.engine"
_DATA_FILE = ("data", "lox_lh2_equilibrium.json")

FloatArray = npt.NDArray[np.float64]


@njit(cache=True, fastmath=False)
def lookup(
    props: FloatArray,
    mr0: float,
    dmr: float,
    n_mr: int,
    p0: float,
    dp: float,
    n_p: int,
    mr: float,
    p: float,
    out: FloatArray,
) -> None:
    """Bilinearly interpolate all five properties at one ``(mr, p)`` into ``out``.

    Parameters
    ----------
    props : ndarray, shape (5, n_mr, n_p)
        :attr:`ThermoTable.props`.
    mr0, dmr, n_mr : float, float, int
        First node, step and node count of the mixture-ratio axis.
    p0, dp, n_p : float, float, int
        First node [Pa], step [Pa] and node count of the pressure axis.
    mr : float
        Mixture ratio O/F; clamped into ``[mr0, mr0 + (n_mr - 1) dmr]``.
    p : float
        Pressure [Pa]; clamped into ``[p0, p0 + (n_p - 1) dp]``.
    out : ndarray, shape (5,)
        Receives ``(t_k, r, gamma, cp, cstar)`` in the order ``T_K .. CSTAR``.

    Notes
    -----
    The bilinear formula is in the module docstring. Inputs are clamped, not
    extrapolated. No allocation and no data-dependent branches beyond ``min``/``max``.
    """
    x = min(max((mr - mr0) / dmr, 0.0), n_mr - 1.0)
    y = min(max((p - p0) / dp, 0.0), n_p - 1.0)
    i = min(max(int(x), 0), n_mr - 2)
    j = min(max(int(y), 0), n_p - 2)
    a = x - i
    b = y - j
    w00 = (1.0 - a) * (1.0 - b)
    w10 = a * (1.0 - b)
    w01 = (1.0 - a) * b
    w11 = a * b
    for k in range(5):
        out[k] = (
            w00 * props[k, i, j]
            + w10 * props[k, i + 1, j]
            + w01 * props[k, i, j + 1]
            + w11 * props[k, i + 1, j + 1]
        )


@njit(cache=True, fastmath=False)
def lookup_scalar(
    props: FloatArray,
    mr0: float,
    dmr: float,
    n_mr: int,
    p0: float,
    dp: float,
    n_p: int,
    mr: float,
    p: float,
) -> tuple[float, float, float, float, float]:
    """Same as :func:`lookup`, returning ``(t_k, r, gamma, cp, cstar)`` as a tuple."""
    out = np.empty(5)
    lookup(props, mr0, dmr, n_mr, p0, dp, n_p, mr, p, out)
    return out[0], out[1], out[2], out[3], out[4]


def _cell(v: FloatArray, v0: float, dv: float, n: int) -> tuple[npt.NDArray[np.intp], FloatArray]:
    """Cell index and fractional position on a uniform axis (clamped; NaN-safe index)."""
    x = np.clip((v - v0) / dv, 0.0, n - 1.0)
    i = np.minimum(np.where(np.isnan(x), 0.0, x).astype(np.intp), n - 2)
    return i, x - i


@dataclass(frozen=True)
class GasProperties:
    """Interpolated gas properties (arrays of the broadcast input shape).

    Attributes
    ----------
    t_k : ndarray
        Equilibrium temperature [K].
    r : ndarray
        Gas constant :math:`R_u/\\bar M` [J/(kg K)].
    gamma : ndarray
        Frozen ratio of specific heats [-].
    cp : ndarray
        Frozen specific heat at constant pressure [J/(kg K)].
    cstar : ndarray
        Equilibrium characteristic velocity [m/s].
    """

    t_k: FloatArray
    r: FloatArray
    gamma: FloatArray
    cp: FloatArray
    cstar: FloatArray


@dataclass(frozen=True, eq=False)
class ThermoTable:
    """Equilibrium property table on a uniform (MR, p) grid.

    Attributes
    ----------
    mr0, dmr, n_mr : float, float, int
        Mixture-ratio axis: nodes ``mr0 + k dmr``, ``k = 0 .. n_mr - 1``.
    p0, dp, n_p : float, float, int
        Pressure axis [Pa]: nodes ``p0 + k dp``, ``k = 0 .. n_p - 1``.
    props : ndarray, shape (5, n_mr, n_p)
        C-contiguous, read-only float64 values, first index ``T_K, R, GAMMA, CP, CSTAR``.
    propellants : dict
        CoolProp propellant states and pump data (``lox``, ``lh2``, ``pumps``).
    reactants : dict
        Reactant inlet temperatures and enthalpies and the calibration note.
    source : str
        Provenance (tool versions, mechanism, date).
    checks : dict
        Design-point checks written by the generator (``fpb``, ``opb``, ``mcc``).
    """

    mr0: float
    dmr: float
    n_mr: int
    p0: float
    dp: float
    n_p: int
    props: FloatArray
    propellants: dict[str, Any]
    reactants: dict[str, Any]
    source: str
    checks: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("dmr", "dp"):
            step = getattr(self, name)
            if not (math.isfinite(step) and step > 0.0):
                raise DataError(f"thermo table {name} must be finite and > 0; got {step!r}")
        for name in ("n_mr", "n_p"):
            if getattr(self, name) < 2:
                raise DataError(f"thermo table {name} must be >= 2; got {getattr(self, name)}")
        shape = (N_PROPS, self.n_mr, self.n_p)
        p = self.props
        if p.shape != shape or p.dtype != np.float64 or not p.flags.c_contiguous:
            raise DataError(
                f"thermo table props must be a C-contiguous float64 array of shape {shape}; "
                f"got {describe(p)}"
            )
        if not np.all(np.isfinite(p)):
            raise DataError("thermo table props contain non-finite values")

    @property
    def mr_grid(self) -> FloatArray:
        """Mixture-ratio nodes, shape ``(n_mr,)``."""
        return self.mr0 + self.dmr * np.arange(self.n_mr, dtype=np.float64)

    @property
    def p_grid(self) -> FloatArray:
        """Pressure nodes [Pa], shape ``(n_p,)``."""
        return self.p0 + self.dp * np.arange(self.n_p, dtype=np.float64)

    def kernel_args(self) -> tuple[FloatArray, float, float, int, float, float, int]:
        """``(props, mr0, dmr, n_mr, p0, dp, n_p)``, the leading arguments of :func:`lookup`."""
        return self.props, self.mr0, self.dmr, self.n_mr, self.p0, self.dp, self.n_p

    def gas(self, mr: npt.ArrayLike, p_pa: npt.ArrayLike) -> GasProperties:
        """Bilinearly interpolated properties at ``(mr, p_pa)``, clamped at the grid edges.

        Parameters
        ----------
        mr : array_like
            Mixture ratio O/F by mass.
        p_pa : array_like
            Pressure [Pa]; broadcast against ``mr``.

        Returns
        -------
        GasProperties
            Arrays of the broadcast shape (the formula of the module docstring).
        """
        m, p = np.broadcast_arrays(np.asarray(mr, dtype=np.float64), np.asarray(p_pa, np.float64))
        i, a = _cell(m, self.mr0, self.dmr, self.n_mr)
        j, b = _cell(p, self.p0, self.dp, self.n_p)
        t = self.props
        v = (
            (1.0 - a) * (1.0 - b) * t[:, i, j]
            + a * (1.0 - b) * t[:, i + 1, j]
            + (1.0 - a) * b * t[:, i, j + 1]
            + a * b * t[:, i + 1, j + 1]
        )
        return GasProperties(t_k=v[T_K], r=v[R], gamma=v[GAMMA], cp=v[CP], cstar=v[CSTAR])

    @classmethod
    def load(cls, path: str | Path | None = None) -> ThermoTable:
        """Alias of :func:`load_thermo_table`."""
        return load_thermo_table(path)


def _axis(doc: dict[str, Any], key: str, where: str) -> tuple[float, float, int]:
    ax = doc.get(key)
    if not isinstance(ax, dict):
        raise DataError(f"{where}: missing or invalid axis {key!r} (expected start/step/n)")
    try:
        start, step, n = float(ax["start"]), float(ax["step"]), ax["n"]
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{where}: axis {key!r} needs numeric start, step and n") from exc
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise DataError(f"{where}: axis {key!r} n must be an integer >= 2; got {describe(n)}")
    if not (math.isfinite(start) and math.isfinite(step) and step > 0.0):
        raise DataError(f"{where}: axis {key!r} needs finite start and step > 0")
    return start, step, n


def _parse(doc: Any, where: str) -> ThermoTable:
    if not isinstance(doc, dict):
        raise DataError(f"{where}: top level must be a JSON object; got {type(doc).__name__}")
    if doc.get("schema") != SCHEMA:
        raise DataError(f"{where}: schema must be {SCHEMA!r}; got {describe(doc.get('schema'))}")
    mr0, dmr, n_mr = _axis(doc, "mr", where)
    p0, dp, n_p = _axis(doc, "p_pa", where)
    props_doc = doc.get("properties")
    if not isinstance(props_doc, dict):
        raise DataError(f"{where}: missing 'properties' object")
    arrays = []
    for key in PROPERTY_KEYS:
        if key not in props_doc:
            raise DataError(f"{where}: properties lacks {key!r}")
        try:
            arr = np.asarray(props_doc[key], dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise DataError(f"{where}: properties[{key!r}] is not a numeric 2-D array") from exc
        if arr.shape != (n_mr, n_p):
            raise DataError(
                f"{where}: properties[{key!r}] must have shape ({n_mr}, {n_p}) "
                f"(n_mr, n_p); got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise DataError(f"{where}: properties[{key!r}] contains non-finite values")
        arrays.append(arr)
    sections = {}
    for key in ("propellants", "reactants"):
        if not isinstance(doc.get(key), dict):
            raise DataError(f"{where}: missing {key!r} object")
        sections[key] = doc[key]
    props = np.ascontiguousarray(np.stack(arrays), dtype=np.float64)
    props.flags.writeable = False
    return ThermoTable(
        mr0=mr0,
        dmr=dmr,
        n_mr=n_mr,
        p0=p0,
        dp=dp,
        n_p=n_p,
        props=props,
        propellants=sections["propellants"],
        reactants=sections["reactants"],
        source=str(doc.get("source", "")),
        checks=doc["checks"] if isinstance(doc.get("checks"), dict) else {},
    )


def _load_text(text: str, where: str) -> ThermoTable:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(f"{where}: not valid JSON ({exc})") from exc
    return _parse(doc, where)


@functools.lru_cache(maxsize=1)
def _load_default() -> ThermoTable:
    res = resources.files(_DATA_PACKAGE) / _DATA_FILE[0] / _DATA_FILE[1]
    try:
        text = res.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"packaged thermo table {'/'.join(_DATA_FILE)} cannot be read") from exc
    return _load_text(text, f"packaged {'/'.join(_DATA_FILE)}")


def load_thermo_table(path: str | Path | None = None) -> ThermoTable:
    """Read and validate a thermo table.

    Parameters
    ----------
    path : str or Path, optional
        JSON file of schema ``ssme-detect/thermo-table/1``. ``None`` (default) reads the
        table shipped with the package; that one is cached, so repeated calls return the
        same object.

    Returns
    -------
    ThermoTable

    Raises
    ------
    DataError
        If the file cannot be read, is not JSON, has another schema, or has missing,
        mis-shaped or non-finite data.
    """
    if path is None:
        return _load_default()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"thermo table {p} cannot be read ({exc})") from exc
    return _load_text(text, str(p))
