"""Samples from text: CSV rows (after a header line) and JSON objects, one per line.

A sample names its stream (the ``id`` column; without one every sample belongs to the
source's default stream, ``"0"`` or the replayed file's name),
its time (the ``time`` column, seconds) and the chain's inputs, outputs and scheduling
variables by name; other columns are ignored. An empty, ``nan`` or non-numeric value is
*missing* (NaN: held by the monitor, its residual skipped). A line that is no sample (no
time, a time that is no finite number, a CSV row of another width than its header, JSON
that is no object) is *malformed*: :meth:`Columns.parse` returns the reason instead.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe

__all__ = ["Columns", "Sample"]


@dataclass(frozen=True, eq=False)
class Sample:
    """One sample of one stream; NaN marks a missing value.

    Attributes
    ----------
    engine
        The stream's id.
    t_s
        Sample time [s].
    u, y, schedule
        ``(m,)``, ``(p,)``, ``(q,)`` in the chain's order.
    """

    engine: str
    t_s: float
    u: np.ndarray
    y: np.ndarray
    schedule: np.ndarray


def _number(v: Any) -> float:
    if isinstance(v, bool) or v is None:
        return math.nan
    if isinstance(v, int | float):
        x = float(v)
    else:
        try:
            x = float(str(v).strip())
        except ValueError:
            return math.nan
    return x if math.isfinite(x) else math.nan


class Columns:
    """Where a sample's values are, by name.

    Parameters
    ----------
    inputs, outputs, schedule
        The chain's channel names.
    time
        The time column.
    engine_id
        The stream-id column, or None (one stream, ``default``).
    default
        The stream of every sample without an id column.
    """

    def __init__(
        self,
        inputs: tuple[str, ...],
        outputs: tuple[str, ...],
        schedule: tuple[str, ...] = (),
        *,
        time: str = "t_s",
        engine_id: str | None = None,
        default: str = "0",
    ) -> None:
        self.inputs, self.outputs, self.schedule = tuple(inputs), tuple(outputs), tuple(schedule)
        self.time = str(time)
        self.engine_id = engine_id
        self.default = str(default)
        self._header: list[str] | None = None
        names = [*self.inputs, *self.outputs, *self.schedule, self.time]
        if engine_id is not None:
            names.append(engine_id)
        if len(set(names)) != len(names):
            raise ConfigError(f"--time and --id must differ from the channels; got {names}")

    # -- CSV --------------------------------------------------------------------------
    def header(self, line: str) -> str | None:
        """Take a CSV header line; the reason it is refused, or None."""
        cols = [c.strip() for c in next(csv.reader([line]), [])]
        need = [self.time, *self.inputs, *self.outputs, *self.schedule]
        if self.engine_id is not None:
            need.append(self.engine_id)
        lacking = [c for c in need if c not in cols]
        if lacking:
            return f"the header lacks the columns {lacking} (it has {cols[:12]})"
        self._header = cols
        return None

    @property
    def has_header(self) -> bool:
        """Whether a CSV header was taken."""
        return self._header is not None

    def parse(self, line: str) -> Sample | str:
        """A sample from a JSON object or a CSV row (after :meth:`header`), or the reason
        the line is malformed."""
        text = line.strip()
        if text.startswith("{"):
            try:
                obj = json.loads(text)
            except json.JSONDecodeError as exc:
                return f"not JSON ({exc.msg} at column {exc.colno})"
            if not isinstance(obj, dict):
                return "a JSON line must be an object"
            return self.from_mapping(obj)
        if self._header is None:
            return "a CSV row before any header line"
        row = next(csv.reader([text]), [])
        if len(row) != len(self._header):
            return f"{len(row)} fields where the header has {len(self._header)}"
        return self.from_mapping(dict(zip(self._header, row, strict=True)))

    def from_mapping(self, obj: dict[str, Any]) -> Sample | str:
        """A sample from a mapping of names to values, or the reason it is malformed."""
        if self.time not in obj:
            return f"no time ({self.time!r})"
        t = _number(obj[self.time])
        if not math.isfinite(t):
            return f"time {self.time!r} must be a finite number; got {describe(obj[self.time])}"
        engine = self.default
        if self.engine_id is not None:
            raw = obj.get(self.engine_id)
            if raw is None or str(raw).strip() == "":
                return f"no stream id ({self.engine_id!r})"
            engine = str(raw).strip()
        u = np.array([_number(obj.get(c)) for c in self.inputs])
        y = np.array([_number(obj.get(c)) for c in self.outputs])
        s = np.array([_number(obj.get(c)) for c in self.schedule])
        return Sample(engine, t, u, y, s)
