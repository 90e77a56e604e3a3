"""A user's records: one CSV or Parquet file per run, any column names, any sample interval.

:func:`read_records` reads a data folder (or one file) through
:func:`~ssme_detect.core.intake.read_runs` with the time column named by the user and the
sample interval taken from the data (the median step of the first run's time column) unless
it is given. Inputs may be empty: a time series has outputs only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.core.intake import read_runs

__all__ = ["Records", "data_interval", "describe_records", "read_records"]


@dataclass(frozen=True, eq=False)
class Records:
    """Runs of one plant on a common grid.

    Attributes
    ----------
    names
        A name per run (file stem, or the Parquet ``run`` value).
    u, y
        Inputs ``(R, N, m)`` (``m`` may be 0) and outputs ``(R, N, p)``; NaN marks a missing
        output sample and the padding after a short run.
    inputs, outputs
        Column names.
    dt
        Sample interval [s].
    lengths
        Samples of each run before padding.
    """

    names: tuple[str, ...]
    u: np.ndarray
    y: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    dt: float
    lengths: tuple[int, ...]

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return len(self.names)


def _files(path: Path) -> list[Path]:
    if path.is_dir():
        files = sorted([*path.glob("*.csv"), *path.glob("*.parquet"), *path.glob("*.pq")])
        if not files:
            raise DataError(f"--data: the folder {str(path)!r} holds no .csv or .parquet file")
        return files
    if not path.exists():
        raise DataError(f"--data: {str(path)!r} does not exist")
    return [path]


def data_interval(path: str | Path, time_column: str = "t_s") -> float:
    """The median step of the time column of the first file under ``path`` [s]."""
    import pandas as pd

    first = _files(Path(path))[0]
    try:
        if first.suffix in (".parquet", ".pq"):
            t = pd.read_parquet(first, columns=[time_column])[time_column]
        else:
            t = pd.read_csv(first, usecols=[time_column])[time_column]
    except ValueError:
        raise DataError(
            f"--time-column: {str(first)!r} has no column {time_column!r}; name the time "
            "column with --time-column"
        ) from None
    except OSError as exc:
        raise DataError(f"--data: cannot read {str(first)!r} ({exc})") from None
    steps = np.diff(pd.to_numeric(t, errors="coerce").to_numpy(dtype=np.float64))
    steps = steps[np.isfinite(steps)]
    if steps.size == 0 or not float(np.median(steps)) > 0:
        raise DataError(
            f"--time-column: the column {time_column!r} of {str(first)!r} does not increase; "
            "it cannot give the sample interval (give --dt)"
        )
    return float(np.median(steps))


def _names(what: str, names: Sequence[str] | str) -> tuple[str, ...]:
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    out = tuple(str(n) for n in names)
    if len(set(out)) != len(out):
        raise ConfigError(f"--{what} names a column more than once; got {list(out)}")
    return out


def read_records(
    path: str | Path,
    *,
    inputs: Sequence[str] | str,
    outputs: Sequence[str] | str,
    time_column: str = "t_s",
    dt: float | None = None,
    **read_options: Any,
) -> Records:
    """Read the runs under ``path`` (a folder, a CSV or a Parquet file with a ``run`` column).

    Parameters
    ----------
    path
        The data.
    inputs, outputs
        Column names (a list, or one comma-separated string); ``inputs`` may be empty.
    time_column
        The time column [s].
    dt
        Sample interval [s]; taken from the data when not given (resampling onto it
        otherwise, :func:`~ssme_detect.core.intake.read_runs`).
    read_options
        Passed to :func:`~ssme_detect.core.intake.read_runs` (``units``, ``max_gap_s``,
        ``time_unit``).
    """
    ins, outs = _names("inputs", inputs), _names("outputs", outputs)
    if not outs:
        raise ConfigError("--outputs must name at least one column")
    step = data_interval(path, time_column) if dt is None else float(dt)
    rename = {time_column: "t_s"} if time_column != "t_s" else None
    runs = read_runs(path, inputs=ins, outputs=outs, dt=step, rename=rename, **read_options)
    lengths = tuple(int(r["samples"]) for r in runs.report)
    return Records(runs.names, runs.u, runs.y, ins, outs, step, lengths)


def describe_records(records: Records) -> dict[str, Any]:
    """A short JSON summary."""
    return {
        "runs": list(records.names),
        "dt_s": records.dt,
        "inputs": list(records.inputs),
        "outputs": list(records.outputs),
        "samples": list(records.lengths),
    }
