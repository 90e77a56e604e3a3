r"""Intake of real test data: files, column names, units, the model's sample grid, dropouts.

Real runs come as CSV files (one run per file, or a folder of them) or as one Parquet
file with a ``run`` column; each holds a time column (``t_s`` unless ``time_column`` names
another) and the input and output columns. :func:`read_runs` renames columns (``rename``),
converts units (``units``, see :mod:`~ssme_detect.core.units`), and puts every run on the
grid :math:`t_k = k\,\Delta t` from the run's first sample, by linear interpolation between
valid samples. :math:`\Delta t` is the data's own interval (the median step of the time
column; every run's must agree within 0.1 %) unless ``dt`` is given. A ``dt`` that differs
from a run's own interval resamples it, with a :class:`ResampleWarning`; onto a coarser grid
the outputs are first low-passed (an 8th-order Butterworth filter run forwards and
backwards, cut-off at 80 % of the new Nyquist frequency, :math:`0.4/\Delta t`), so that what
the new grid cannot carry does not fold back into it as aliases. The filter also takes most
of the white sensor noise above the cut-off: a noise level given for the raw records is
:func:`anti_alias_noise_factor` times smaller on the grid (``noise_sd_factor`` in the
report), and the noise left is no longer quite white. Inputs are commands held
between samples and are not filtered. A grid point is a *dropout* (NaN) where the nearest
valid samples on either side are more than ``max_gap_s`` apart (by default 2.5 of the run's median
sample interval), or the value there is missing; an input dropout is held at its last
value (the commands keep acting), an output dropout stays NaN and is left out of every
statistic. Runs of different lengths are padded with NaN to the longest.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.fileio import check_csv_header
from ssme_detect.core.units import convert
from ssme_detect.core.validate import check_memory, check_positive

__all__ = [
    "MAX_UPSAMPLE",
    "TIME_UNITS",
    "RealRuns",
    "ResampleWarning",
    "anti_alias",
    "anti_alias_noise_factor",
    "hold_gaps",
    "read_runs",
    "resample",
]

TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0}
"""Units the time column may be in, with their factor to seconds."""

MAX_UPSAMPLE = 10.0
"""Largest ratio of a run's own median sample interval to the model's that is resampled:
beyond it the time column is more likely in another unit than the data that slow."""


class ResampleWarning(UserWarning):
    """The runs were resampled onto an interval other than their own."""


#: Runs whose median intervals differ by more than this share are on different grids.
INTERVAL_RTOL = 1e-3


@dataclass(frozen=True, eq=False)
class RealRuns:
    """Runs on a common grid.

    Attributes
    ----------
    names
        A name per run (file stem, or the ``run`` value).
    t_s
        Grid ``(N,)`` [s], from 0.
    u, y
        Inputs ``(R, N, m)`` and outputs ``(R, N, p)``; NaN marks a missing output sample
        (inputs are held over dropouts) and the padding after a short run.
    inputs, outputs
        Column names.
    report
        Per run: original sample count and median interval, the dropouts, units applied.
    """

    names: tuple[str, ...]
    t_s: np.ndarray
    u: np.ndarray
    y: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    report: list[dict[str, Any]] = field(default_factory=list)

    @property
    def dt(self) -> float:
        """Sample interval [s]."""
        return float(self.t_s[1] - self.t_s[0])

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.u.shape[0])

    def subset(self, idx: Sequence[int]) -> RealRuns:
        """The runs ``idx``."""
        i = list(idx)
        return RealRuns(
            tuple(self.names[j] for j in i),
            self.t_s,
            self.u[i],
            self.y[i],
            self.inputs,
            self.outputs,
            [self.report[j] for j in i] if self.report else [],
        )


def resample(
    t: np.ndarray, x: np.ndarray, dt: float, max_gap_s: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Resample ``x`` ``(n, c)`` sampled at ``t`` onto ``k dt`` from ``t[0]``.

    Returns the grid (from 0) and the values ``(N, c)``, NaN at dropouts (see the module).
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
        raise DataError(f"t_s must hold at least 2 finite times; got {describe(t)}")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise DataError(f"t_s must increase strictly; it does not at row {k + 1} ({t[k + 1]!r})")
    step = float(np.median(np.diff(t)))
    gap = 2.5 * step if max_gap_s is None else check_positive("max_gap_s", max_gap_s)
    span = t[-1] - t[0]
    grid = np.arange(int(np.floor(span / dt + 1e-9)) + 1) * dt
    tt = t - t[0]
    out = np.full((grid.size, x.shape[1]), np.nan)
    for j in range(x.shape[1]):
        ok = np.isfinite(x[:, j])
        if ok.sum() < 2:
            continue
        tv, xv = tt[ok], x[ok, j]
        vals = np.interp(grid, tv, xv)
        # the valid samples around each grid point: a dropout if they are too far apart
        right = np.clip(np.searchsorted(tv, grid, side="left"), 0, tv.size - 1)
        left = np.clip(right - 1, 0, tv.size - 1)
        exact = np.abs(tv[right] - grid) <= 1e-9 * max(1.0, span)
        wide = (tv[right] - tv[left]) > gap + 1e-12
        vals[wide & ~exact] = np.nan
        # before the first or after the last valid sample: missing, not the edge value
        tol = 1e-9 * max(1.0, span)
        vals[(grid < tv[0] - tol) | (grid > tv[-1] + tol)] = np.nan
        out[:, j] = vals
    return grid, out


#: :math:`\int_0^\infty (1 + x^{16})^{-2} dx`: the equivalent noise bandwidth of
#: :func:`anti_alias` over its cut-off (the 8th-order Butterworth run forwards and backwards
#: has the power response :math:`(1 + (f/f_c)^{16})^{-2}`).
ANTI_ALIAS_ENBW = 0.9435511338745911


def anti_alias_noise_factor(step: float, dt: float) -> float:
    r"""What :func:`anti_alias` leaves of white noise's standard deviation,
    :math:`\sqrt{2 f_c B / f_s}` with :math:`f_c = 0.4/\Delta t`, :math:`f_s = 1/\text{step}`
    and :math:`B` = :data:`ANTI_ALIAS_ENBW`: the share of the noise's band the filter passes.
    """
    return float(np.sqrt(min(1.0, 2.0 * (0.4 / dt) * ANTI_ALIAS_ENBW * step)))


def anti_alias(x: np.ndarray, step: float, dt: float) -> tuple[np.ndarray, float]:
    r"""``x`` ``(n, c)`` sampled every ``step`` low-passed for a grid of ``dt > step``.

    An 8th-order Butterworth low-pass at :math:`0.4/\Delta t` (80 % of the new Nyquist
    frequency), run forwards and backwards (zero phase, :func:`scipy.signal.sosfiltfilt`).
    Gaps (NaN) are bridged by linear interpolation for the filter and stay NaN. Returns the
    filtered values and the cut-off [Hz].
    """
    from scipy.signal import butter, sosfiltfilt

    cutoff = 0.4 / dt
    sos = butter(8, cutoff, fs=1.0 / step, output="sos")
    out = np.array(x, dtype=np.float64, copy=True)
    k = np.arange(out.shape[0])
    for j in range(out.shape[1]):
        ok = np.isfinite(out[:, j])
        if ok.sum() < 2:
            continue
        filled = np.interp(k, k[ok], out[ok, j])
        pad = min(3 * (2 * sos.shape[0] + 1), filled.size - 1)
        out[:, j] = np.where(ok, sosfiltfilt(sos, filled, padlen=pad), np.nan)
    return out, float(cutoff)


_low_pass = anti_alias  # the function, under a name the argument does not shadow


def _own_interval(t: np.ndarray) -> float:
    """The run's sample interval: the median step, or for a uniform clock the span over the
    steps; to 12 significant digits (decimal times in a file carry rounding of ~1e-16)."""
    tt = t[np.isfinite(t)]
    steps = np.diff(tt)
    if not steps.size or not np.all(steps > 0):  # resample() says what is wrong with it
        return float("nan")
    step = float(np.median(steps))
    if step > 0 and np.all(np.abs(steps - step) <= 1e-6 * step):
        step = float(tt[-1] - tt[0]) / steps.size
    return float(f"{step:.12g}")


def hold_gaps(x: np.ndarray) -> np.ndarray:
    """``x`` ``(N,)`` with every gap (non-finite sample) holding the last valid value, and
    the leading gap the first one; ``x`` unchanged if it holds no valid sample."""
    ok = np.isfinite(x)
    if ok.all() or not ok.any():
        return np.array(x, dtype=np.float64, copy=True)
    idx = np.where(ok, np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)
    out = np.asarray(x, dtype=np.float64)[idx]
    out[: int(np.argmax(ok))] = x[int(np.argmax(ok))]
    return out


def _hold(u: np.ndarray) -> tuple[np.ndarray, int]:
    """Inputs held over their dropouts (forward, then backward at the start)."""
    out = u.copy()
    n_missing = int(np.isnan(out).sum())
    for j in range(out.shape[1]):
        if not np.isfinite(out[:, j]).any():
            raise DataError(f"input column {j} holds no valid sample")
        out[:, j] = hold_gaps(out[:, j])
    return out, n_missing


def _common_interval(own: Mapping[str, float]) -> float:
    """The runs' one interval: their median steps must agree within :data:`INTERVAL_RTOL`."""
    ok = {k: v for k, v in own.items() if np.isfinite(v) and v > 0}
    if not ok:
        raise DataError("the time column does not increase in any run: it gives no interval")
    ref = float(np.median(list(ok.values())))
    off = {k: v for k, v in ok.items() if abs(v - ref) > INTERVAL_RTOL * ref}
    if off:
        shown = ", ".join(f"{k!r} {v:g} s" for k, v in list(off.items())[:4])
        raise DataError(
            f"the runs are sampled at different intervals (most every {ref:g} s; {shown}): "
            "give dt to resample them onto one grid"
        )
    return ref


def _check_grid(name: str, t: np.ndarray, dt: float, n_cols: int, time_unit: str) -> None:
    """Refuse a resampling that would invent most samples or not fit in memory."""
    steps = np.diff(t)
    step = float(np.median(steps)) if steps.size else 0.0
    span = float(t[-1] - t[0]) if t.size else 0.0
    if step > MAX_UPSAMPLE * dt:
        n_out = int(span / dt) + 1
        hint = ""
        for unit, f in TIME_UNITS.items():
            if unit != time_unit and 0.5 <= step * f / TIME_UNITS[time_unit] / dt <= 2.0:
                hint = f" If t_s is in {unit}, say so (time unit {unit!r}, --time-unit {unit})."
        raise DataError(
            f"run {name!r}: its time column steps by {step:g} s (median, read as "
            f"{time_unit}) where the model's interval dt is {dt:g} s, so resampling would turn "
            f"{t.size:,} samples into {n_out:,}, {step / dt:.0f} times as many.{hint} If the "
            "data really are that much slower than the model, give a larger dt."
        )
    check_memory(
        (span / dt + 1) * max(n_cols, 1) * 8.0 * 3,
        f"run {name!r}, whose time column spans {span:g} s, resampled at dt {dt:g} s",
    )


def _frames(path: Path, run_column: str) -> list[tuple[str, Any]]:
    import pandas as pd

    def read(f: Path) -> Any:
        try:
            df = pd.read_parquet(f) if f.suffix in (".parquet", ".pq") else pd.read_csv(f)
        except (ValueError, OSError, UnicodeDecodeError) as exc:  # EmptyDataError, ParserError
            why = " ".join(str(exc).split())
            raise DataError(f"cannot read {str(f)!r}: {why}") from None
        if f.suffix == ".csv":
            check_csv_header(f)
        return df

    if path.is_dir():
        files = sorted(path.glob("*.csv"))
        if not files:
            raise DataError(f"the folder {str(path)!r} holds no .csv file")
        return [(f.stem, read(f)) for f in files]
    if not path.exists():
        raise DataError(f"real data {str(path)!r} does not exist")
    if path.suffix == ".csv":
        return [(path.stem, read(path))]
    if path.suffix in (".parquet", ".pq"):
        df = read(path)
        if run_column not in df.columns:
            raise DataError(
                f"a Parquet file needs a {run_column!r} column naming each row's run; columns "
                f"are {list(df.columns)}"
            )
        return [
            (str(k), g.drop(columns=[run_column])) for k, g in df.groupby(run_column, sort=True)
        ]
    raise DataError(f"real data must be a .csv, a folder of them, or a .parquet; got {str(path)!r}")


def read_runs(
    path: str | Path,
    *,
    inputs: Sequence[str],
    outputs: Sequence[str],
    dt: float | None = None,
    rename: Mapping[str, str] | None = None,
    units: Mapping[str, tuple[str, str]] | None = None,
    run_column: str = "run",
    max_gap_s: float | None = None,
    time_unit: str = "s",
    time_column: str = "t_s",
    anti_alias: bool = True,
) -> RealRuns:
    """Read real runs and put them on the model's grid (see the module notes).

    Parameters
    ----------
    path
        A CSV file, a folder of CSV files, or a Parquet file with a ``run_column``.
    inputs, outputs
        The input and output columns (after ``rename``); no inputs for a time series.
    dt
        The grid's sample interval [s]; the data's own when None (module notes). Given and
        different from a run's own, the run is resampled (:class:`ResampleWarning`;
        outputs anti-aliased onto a coarser grid).
    rename
        ``{name in the file: name to use}``.
    units
        ``{column: (unit in the file, unit of the model)}``, e.g.
        ``{"p_inlet": ("kPa", "psia")}``; ``t_s`` may be given in ``ms``.
    run_column
        The run column of a Parquet file.
    max_gap_s
        Longest gap between valid samples that is interpolated over [s].
    time_column
        The time column (after ``rename``); it is called ``t_s`` in ``units`` and the
        report.
    anti_alias
        Low-pass the outputs before resampling them onto a coarser grid (module notes).
        False interpolates the raw samples: white noise then stays white and at its level,
        but any signal above the new Nyquist frequency folds back into the grid.
    time_unit
        Unit of the time column: one of :data:`TIME_UNITS`. A run whose median interval
        is more than :data:`MAX_UPSAMPLE` times ``dt`` is refused (a time column in
        milliseconds read as seconds would be resampled a thousandfold), and so is one
        whose grid would not fit in :func:`~ssme_detect.core.validate.memory_budget`.
    """
    given_dt = None if dt is None else check_positive("dt", dt)
    if time_unit not in TIME_UNITS:
        raise ConfigError(f"time_unit must be one of {list(TIME_UNITS)}; got {describe(time_unit)}")
    if "t_s" in dict(units or {}) and time_unit != "s":
        raise ConfigError("give the time column's unit once: as time_unit or in units, not both")
    ins, outs = tuple(inputs), tuple(outputs)
    if not outs:
        raise ConfigError(
            f"outputs must name at least one column; got {outs} (inputs may be empty)"
        )
    for what, cols in (("inputs", ins), ("outputs", outs)):
        if len(set(cols)) != len(cols):
            raise ConfigError(f"{what} name a column more than once; got {list(cols)}")
    if set(ins) & set(outs):
        raise ConfigError(
            f"a column cannot be both input and output: {sorted(set(ins) & set(outs))}"
        )
    mapping = dict(rename or {})
    conv = dict(units or {})
    frames = _frames(Path(path), run_column)
    if time_column != "t_s":
        for name, df in frames:
            if time_column not in df.rename(columns=mapping).columns:
                raise DataError(
                    f"run {name!r} has no time column {time_column!r}; it has {list(df.columns)}"
                )
        mapping = {**mapping, time_column: "t_s"}
    raw = []
    for name, df in frames:
        df = df.rename(columns=mapping)
        dup = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
        if dup:
            raise DataError(f"run {name!r} has columns {dup} twice after the renames {mapping}")
        need = ["t_s", *ins, *outs]
        missing = [c for c in need if c not in df.columns]
        if missing:
            raise DataError(
                f"run {name!r} lacks columns {missing}; it has {list(df.columns)} (use rename "
                "to map names)"
            )
        try:
            arr = df[need].to_numpy(dtype=np.float64, copy=True)
        except (TypeError, ValueError):
            raise DataError(f"run {name!r}: columns {need} must be numeric") from None
        arr[:, 0] *= TIME_UNITS[time_unit]
        applied = {}
        for col, pair in conv.items():
            if col not in need:
                raise ConfigError(f"units names column {col!r}, which is not among {need}")
            if not (isinstance(pair, tuple | list) and len(pair) == 2):
                raise ConfigError(
                    f"units[{col!r}] must be (file unit, model unit); got {describe(pair)}"
                )
            j = need.index(col)
            arr[:, j] = convert(arr[:, j], str(pair[0]), str(pair[1]))
            applied[col] = f"{pair[0]} -> {pair[1]}"
        raw.append((name, arr, applied))
    own = {name: _own_interval(arr[:, 0]) for name, arr, _ in raw}
    dt = given_dt if given_dt is not None else _common_interval(own)
    names, grids, us, ys, report = [], [], [], [], []
    resampled = []
    n_in = len(ins)
    for name, arr, applied in raw:
        need_cols = arr.shape[1]
        t_ok = arr[np.isfinite(arr[:, 0]), 0]
        if t_ok.size >= 2 and np.all(np.diff(t_ok) > 0):  # resample() explains the rest
            _check_grid(name, t_ok, dt, need_cols - 1, time_unit)
        step = own[name]
        cutoff = None
        if np.isfinite(step) and abs(step - dt) > INTERVAL_RTOL * dt:
            resampled.append(name)
            if anti_alias and dt > step and arr.shape[0] > 1 and np.all(np.diff(t_ok) > 0):
                filtered, cutoff = _low_pass(arr[:, 1 + n_in :], step, dt)
                arr = np.concatenate([arr[:, : 1 + n_in], filtered], axis=1)
        grid, vals = resample(arr[:, 0], arr[:, 1:], dt, max_gap_s)
        if grid.size < 2:
            raise DataError(
                f"run {name!r} spans {arr[-1, 0] - arr[0, 0]:g} s, less than dt = {dt:g} s"
            )
        u, n_held = _hold(vals[:, :n_in])
        y = vals[:, n_in:]
        names.append(name)
        grids.append(grid)
        us.append(u)
        ys.append(y)
        report.append(
            {
                "run": name,
                "samples_in": int(arr.shape[0]),
                "dt_in_s": float(np.median(np.diff(arr[:, 0]))),
                "samples": int(grid.size),
                "resampled": name in resampled,
                "anti_alias_hz": cutoff,
                "noise_sd_factor": 1.0 if cutoff is None else anti_alias_noise_factor(step, dt),
                "output_dropouts": int(np.isnan(y).sum()),
                "input_dropouts_held": n_held,
                "units": applied,
            }
        )
    if resampled:
        steps = sorted({f"{own[k]:g}" for k in resampled})
        warnings.warn(
            ResampleWarning(
                f"{len(resampled)} of {len(raw)} runs resampled from their own interval "
                f"({', '.join(steps)} s) onto dt = {dt:g} s"
                + (
                    (
                        f"; their outputs low-passed at {0.4 / dt:g} Hz first (anti-alias)"
                        if anti_alias
                        else "; not anti-aliased: signal above the new Nyquist frequency "
                        f"{0.5 / dt:g} Hz folds back"
                    )
                    if any(dt > own[k] for k in resampled)
                    else ""
                )
            ),
            stacklevel=2,
        )
    n = max(g.size for g in grids)
    r = len(names)
    u_all = np.full((r, n, len(ins)), np.nan)
    y_all = np.full((r, n, len(outs)), np.nan)
    for i in range(r):
        k = grids[i].size
        u_all[i, :k], y_all[i, :k] = us[i], ys[i]
        u_all[i, k:] = us[i][-1]  # padding: the last command holds; its outputs are NaN
    return RealRuns(tuple(names), np.arange(n) * dt, u_all, y_all, ins, outs, report)
