"""Input profiles: requested Pc and MR histories, and open-loop valve command histories.

A :class:`RequestProfile` is what the engine is asked to do (chamber pressure in % of
rated power level and mixture ratio, piecewise linear in time); the 50 Hz controller
turns it into valve commands. A :class:`CommandHistory` is a record of valve commands,
held constant between its entries (zero-order hold, as the controller outputs them),
replayed open loop.

The ``paper`` profile is this project's stand-in for Fig. 1 of Duyar & Merrill, whose
text does not give it: 8 s through t = 0, 1, 2.5, 4, 5, 6, 7, 8 s with power
100, 100, 109, 109, 109, 90, 90, 100 % and MR 6.0, 6.0, 6.0, 6.0, 5.5, 5.5, 6.5, 6.0.
The ``flight`` profile follows a Shuttle ascent (ssme-public-figures.md): 100% at
ignition, 104% by 3 s, down to 67% for max-Q around 30 s, back to 104% by 60 s, and the
3 g throttle-down at the end of the 520 s mainstage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.core.fileio import check_csv_header
from ssme_detect.core.validate import check_in_range, check_positive
from ssme_detect.engine.trim import MR_RANGE, POWER_RANGE

__all__ = [
    "CommandHistory",
    "RequestProfile",
    "flight_profile",
    "paper_profile",
    "steady_profile",
]


def _as_1d(name: str, v: object) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ConfigError(f"{name} must be a non-empty 1-D sequence; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ConfigError(f"{name} must be finite; got {a[i]} at entry {i} of {a.size}")
    return a


@dataclass(frozen=True, eq=False)
class RequestProfile:
    """Piecewise-linear requests of power (% RPL) and mixture ratio.

    Parameters
    ----------
    t_s, power_pct, mr
        Break points: times (strictly increasing, starting at 0) and the requests there.
    name
        A label carried into run metadata.
    """

    t_s: np.ndarray
    power_pct: np.ndarray
    mr: np.ndarray
    name: str = "custom"

    def __post_init__(self) -> None:
        t = _as_1d("t_s", self.t_s)
        pw = _as_1d("power_pct", self.power_pct)
        mr = _as_1d("mr", self.mr)
        if not (t.size == pw.size == mr.size):
            raise ConfigError(
                f"t_s, power_pct and mr must have the same length; got {t.size}, {pw.size}, "
                f"{mr.size}"
            )
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise ConfigError(f"t_s must start at 0 and increase strictly; got {t.tolist()}")
        for name, arr, (lo, hi) in (("power_pct", pw, POWER_RANGE), ("mr", mr, MR_RANGE)):
            bad = (arr < lo) | (arr > hi)
            if np.any(bad):
                raise ConfigError(
                    f"{name} must be within [{lo:g}, {hi:g}]; got {arr[bad][0]:g} at "
                    f"t = {t[bad][0]:g} s"
                )
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "power_pct", pw)
        object.__setattr__(self, "mr", mr)

    @property
    def duration(self) -> float:
        """Time of the last break point [s]."""
        return float(self.t_s[-1])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Power (% RPL) and MR requested at times ``t`` (held after the last point)."""
        t = np.asarray(t, dtype=np.float64)
        return np.interp(t, self.t_s, self.power_pct), np.interp(t, self.t_s, self.mr)

    def key(self) -> tuple[object, ...]:
        """A hashable identity (for caching nominal command histories)."""
        return ("request", self.t_s.tobytes(), self.power_pct.tobytes(), self.mr.tobytes())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RequestProfile) and self.key() == other.key()

    def __hash__(self) -> int:
        return hash(self.key())


def paper_profile() -> RequestProfile:
    """The 8 s ``paper`` profile (this project's stand-in for the paper's Fig. 1)."""
    return RequestProfile(
        t_s=np.array([0.0, 1.0, 2.5, 4.0, 5.0, 6.0, 7.0, 8.0]),
        power_pct=np.array([100.0, 100.0, 109.0, 109.0, 109.0, 90.0, 90.0, 100.0]),
        mr=np.array([6.0, 6.0, 6.0, 6.0, 5.5, 5.5, 6.5, 6.0]),
        name="paper",
    )


def flight_profile() -> RequestProfile:
    """A Shuttle ascent throttle profile, 520 s (104% -> 67% -> 104%, 3 g at the end)."""
    return RequestProfile(
        t_s=np.array([0.0, 3.0, 26.0, 30.0, 56.0, 60.0, 470.0, 500.0, 520.0]),
        power_pct=np.array([100.0, 104.0, 104.0, 67.0, 67.0, 104.0, 104.0, 67.0, 67.0]),
        mr=np.full(9, 6.03),
        name="flight",
    )


def steady_profile(power_pct: float, mr: float, duration: float = 8.0) -> RequestProfile:
    """Constant requests of ``power_pct`` and ``mr`` for ``duration`` seconds."""
    d = check_positive("duration", duration)
    p = check_in_range("power", power_pct, *POWER_RANGE, unit="% RPL")
    m = check_in_range("mr", mr, *MR_RANGE)
    return RequestProfile(
        np.array([0.0, d]), np.array([p, p]), np.array([m, m]), name=f"steady:{p:g}:{m:g}"
    )


@dataclass(frozen=True, eq=False)
class CommandHistory:
    """Valve commands held between entries (zero-order hold).

    Parameters
    ----------
    t_s
        Times the commands take effect, strictly increasing, starting at 0.
    opov_deg, fpov_deg
        OPOV and FPOV commands [deg], within the valve travel (0-90 deg).
    name
        A label for the run's metadata.
    ccv_frac
        The CCV position demanded [fraction open, 0-1], as a controller schedules it on
        the power it is asked for; without it the CCV follows its schedule on the
        engine's own chamber pressure (0.3's engine).
    """

    t_s: np.ndarray
    opov_deg: np.ndarray
    fpov_deg: np.ndarray
    name: str = "commands"
    ccv_frac: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = _as_1d("t_s", self.t_s)
        o = _as_1d("opov_cmd_deg", self.opov_deg)
        f = _as_1d("fpov_cmd_deg", self.fpov_deg)
        if not (t.size == o.size == f.size):
            raise ConfigError(
                f"t_s, opov_cmd_deg and fpov_cmd_deg must have the same length; got {t.size}, "
                f"{o.size}, {f.size}"
            )
        if abs(t[0]) > 1e-9 or np.any(np.diff(t) <= 0):
            raise ConfigError("t_s of a command history must start at 0 and increase strictly")
        for name, arr in (("opov_cmd_deg", o), ("fpov_cmd_deg", f)):
            bad = (arr < 0.0) | (arr > 90.0)
            if np.any(bad):
                raise ConfigError(
                    f"{name} must be within [0, 90] deg; got {arr[bad][0]:g} deg at "
                    f"t = {t[bad][0]:g} s"
                )
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "opov_deg", o)
        object.__setattr__(self, "fpov_deg", f)
        if self.ccv_frac is not None:
            v = _as_1d("ccv_frac", self.ccv_frac)
            if v.size != t.size:
                raise ConfigError(
                    f"ccv_frac must have one entry per time; got {v.size} for {t.size} times"
                )
            bad = (v < 0.0) | (v > 1.0)
            if np.any(bad):
                raise ConfigError(
                    f"ccv_frac must be within [0, 1] (fraction open); got {v[bad][0]:g} at "
                    f"t = {t[bad][0]:g} s"
                )
            object.__setattr__(self, "ccv_frac", v)

    def _index(self, dt: float, n: int) -> np.ndarray:
        t = np.arange(n) * dt
        return np.searchsorted(self.t_s, t + 1e-9, side="right") - 1

    def on_grid(self, dt: float, n: int) -> np.ndarray:
        """Commands at ``t = k dt``, ``k < n``, by zero-order hold: shape ``(n, 2)``."""
        idx = self._index(dt, n)
        return np.stack([self.opov_deg[idx], self.fpov_deg[idx]], axis=1)

    def ccv_on_grid(self, dt: float, n: int) -> np.ndarray:
        """The CCV demand at ``t = k dt`` (NaN throughout when the history gives none)."""
        if self.ccv_frac is None:
            return np.full(n, np.nan)
        return self.ccv_frac[self._index(dt, n)]

    def key(self) -> tuple[object, ...]:
        """A hashable identity."""
        ccv = b"" if self.ccv_frac is None else self.ccv_frac.tobytes()
        return ("commands", self.t_s.tobytes(), self.opov_deg.tobytes(), self.fpov_deg.tobytes(),
                ccv)  # fmt: skip

    def __eq__(self, other: object) -> bool:
        return isinstance(other, CommandHistory) and self.key() == other.key()

    def __hash__(self) -> int:
        return hash(self.key())

    @classmethod
    def from_csv(cls, path: str | Path) -> CommandHistory:
        """Read ``t_s, opov_cmd_deg, fpov_cmd_deg`` columns from a CSV file.

        An optional ``ccv_cmd_frac`` column gives the CCV demand [fraction open] at each
        time, as a controller scheduled it on the requested power; without it the CCV
        follows its schedule on the engine's own chamber pressure (see ``ccv_frac``).

        Raises
        ------
        DataError
            If the file is missing, unreadable, lacks a column, or holds bad values.
        """
        import pandas as pd

        p = Path(path)
        if not p.is_file():
            raise DataError(f"inputs file {str(p)!r} does not exist")
        try:
            df = pd.read_csv(p)
        except Exception as exc:  # pandas raises many types on malformed CSV
            why = " ".join(str(exc).split())  # pandas' message may span lines
            raise DataError(f"inputs file {str(p)!r} is not a readable CSV: {why}") from None
        check_csv_header(p)
        need = ("t_s", "opov_cmd_deg", "fpov_cmd_deg")
        missing = [c for c in need if c not in df.columns]
        if missing:
            raise DataError(
                f"inputs file {str(p)!r} must have columns {list(need)}; missing {missing} "
                f"(found {list(df.columns)})"
            )
        try:
            arrays = [pd.to_numeric(df[c], errors="raise").to_numpy(float) for c in need]
        except (ValueError, TypeError):
            raise DataError(
                f"inputs file {str(p)!r} has non-numeric values in {list(need)}"
            ) from None
        ccv = None
        if "ccv_cmd_frac" in df.columns:
            try:
                ccv = pd.to_numeric(df["ccv_cmd_frac"], errors="raise").to_numpy(float)
            except (ValueError, TypeError):
                raise DataError(
                    f"inputs file {str(p)!r} has non-numeric values in column 'ccv_cmd_frac'"
                ) from None
        try:
            return cls(arrays[0], arrays[1], arrays[2], name=p.name, ccv_frac=ccv)
        except ConfigError as exc:
            raise DataError(f"inputs file {str(p)!r}: {exc}") from None
