"""Run and RunBatch: sampled records of a plant, with names, units and metadata.

Arrays are time-first: one run is ``(n_samples, n_columns)``, a batch
``(n_runs, n_samples, n_columns)``. Columns carry whatever names and units the plant has
(the SSME's engine, for one, names its own in :mod:`ssme_detect.engine.channels`).
``values`` are what the sensors report; ``truth`` (when kept) the noise-free process outputs.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.errors import DataError
from ssme_detect.core.fileio import atomic_write

__all__ = ["Run", "RunBatch"]


def _check_columns(columns: Sequence[str], units: Sequence[str], width: int) -> None:
    if len(columns) != width or len(units) != width:
        raise DataError(
            f"columns and units must both have {width} entries (the values' last axis); got "
            f"{len(columns)} and {len(units)}"
        )
    if len(set(columns)) != len(columns):
        raise DataError(f"column names must be unique; got {list(columns)}")


@dataclass(frozen=True, eq=False)
class Run:
    """One sampled run.

    Attributes
    ----------
    t_s : (n_samples,) sample times [s], ``0, dt, ...``.
    values : (n_samples, n_columns) measured values.
    columns, units : names and units of the columns.
    meta : profile, faults (with onset and bind times), seed, sample interval, ...
    truth : (n_samples, n_columns) noise-free values, or None.
    """

    t_s: np.ndarray
    values: np.ndarray
    columns: tuple[str, ...]
    units: tuple[str, ...]
    meta: Mapping[str, Any] = field(default_factory=dict)
    truth: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.values.ndim != 2 or self.values.shape[0] != self.t_s.shape[0]:
            raise DataError(
                f"values must have shape (n_samples={self.t_s.shape[0]}, n_columns); got "
                f"{self.values.shape}"
            )
        _check_columns(self.columns, self.units, self.values.shape[1])

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t_s.shape[0])

    @property
    def dt(self) -> float:
        """Sample interval [s]."""
        return float(self.t_s[1] - self.t_s[0]) if self.n_samples > 1 else float("nan")

    def index(self, name: str) -> int:
        """Column index of ``name``; raises DataError listing the columns if absent."""
        try:
            return self.columns.index(name)
        except ValueError:
            raise DataError(f"no column {name!r}; columns are {list(self.columns)}") from None

    def __getitem__(self, name: str) -> np.ndarray:
        """Measured values of one column."""
        return self.values[:, self.index(name)]

    def true(self, name: str) -> np.ndarray:
        """Noise-free values of one column (the measured ones if no truth was kept)."""
        src = self.truth if self.truth is not None else self.values
        return src[:, self.index(name)]

    def select(self, names: Sequence[str], *, truth: bool = False) -> np.ndarray:
        """Columns ``names`` as an ``(n_samples, len(names))`` array."""
        src = self.truth if (truth and self.truth is not None) else self.values
        return src[:, [self.index(n) for n in names]]

    def unit(self, name: str) -> str:
        """Unit of column ``name``."""
        return self.units[self.index(name)]

    def to_frame(self) -> Any:
        """A pandas DataFrame with ``t_s`` first, then every column."""
        import pandas as pd

        df = pd.DataFrame(self.values, columns=list(self.columns))
        df.insert(0, "t_s", self.t_s)
        return df

    def to_csv(self, path: str | Path) -> Path:
        """Write ``t_s`` and every column to CSV, atomically (no partial file on failure)."""
        df = self.to_frame()
        return atomic_write(path, lambda fh: df.to_csv(fh, index=False, float_format="%.9g"))


@dataclass(frozen=True, eq=False)
class RunBatch:
    """Runs sharing sample times and columns: ``values`` is ``(n_runs, n_samples, n_columns)``."""

    t_s: np.ndarray
    values: np.ndarray
    columns: tuple[str, ...]
    units: tuple[str, ...]
    metas: tuple[Mapping[str, Any], ...]
    truth: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.values.ndim != 3 or self.values.shape[1] != self.t_s.shape[0]:
            raise DataError(
                f"values must have shape (n_runs, n_samples={self.t_s.shape[0]}, n_columns); "
                f"got {self.values.shape}"
            )
        if len(self.metas) != self.values.shape[0]:
            raise DataError(
                f"metas must have one entry per run ({self.values.shape[0]}); got {len(self.metas)}"
            )
        _check_columns(self.columns, self.units, self.values.shape[2])

    def __len__(self) -> int:
        return int(self.values.shape[0])

    def __getitem__(self, i: int) -> Run:
        return Run(
            self.t_s,
            self.values[i],
            self.columns,
            self.units,
            self.metas[i],
            None if self.truth is None else self.truth[i],
        )

    def __iter__(self) -> Iterator[Run]:
        for i in range(len(self)):
            yield self[i]

    def noise_free(self) -> np.ndarray:
        """The noise-free values ``(n_runs, n_samples, n_columns)``; DataError if none
        were kept."""
        if self.truth is None:
            raise DataError("this batch kept no noise-free values (truth is None)")
        return self.truth

    def select(self, names: Sequence[str], *, truth: bool = False) -> np.ndarray:
        """Columns ``names`` of every run: ``(n_runs, n_samples, len(names))``."""
        idx = [self.columns.index(n) if n in self.columns else -1 for n in names]
        if -1 in idx:
            bad = [n for n, i in zip(names, idx, strict=True) if i < 0]
            raise DataError(f"no column(s) {bad}; columns are {list(self.columns)}")
        src = self.truth if (truth and self.truth is not None) else self.values
        return src[:, :, idx]

    def to_frame(self) -> Any:
        """Long DataFrame with a ``run`` column, then ``t_s`` and every column."""
        import pandas as pd

        frames = []
        for i, run in enumerate(self):
            df = run.to_frame()
            df.insert(0, "run", i)
            frames.append(df)
        return pd.concat(frames, ignore_index=True)

    def to_parquet(self, path: str | Path) -> Path:
        """Write every run to one Parquet file with a ``run`` column, atomically."""
        df = self.to_frame()
        return atomic_write(path, lambda fh: df.to_parquet(fh, index=False), binary=True)

    @classmethod
    def from_runs(cls, runs: Sequence[Run]) -> RunBatch:
        """Stack runs with equal times and columns."""
        if not runs:
            raise DataError("from_runs needs at least one run")
        first = runs[0]
        for r in runs[1:]:
            if r.columns != first.columns or not np.array_equal(r.t_s, first.t_s):
                raise DataError("runs must share sample times and columns to be stacked")
        truth = None
        if all(r.truth is not None for r in runs):
            truth = np.stack([r.truth for r in runs])  # type: ignore[misc]
        return cls(
            first.t_s,
            np.stack([r.values for r in runs]),
            first.columns,
            first.units,
            tuple(r.meta for r in runs),
            truth,
        )
