"""The intake of real data under random damage: it reads the file or refuses it by name.

Hypothesis writes CSV files that are damaged in the ways real exports are (random bytes,
cut lines, text in numeric columns, repeated or missing headers, time stamps out of order,
repeated, in other units, gaps, NaN and infinities) and checks that
:func:`~ssme_detect.core.intake.read_runs` either returns runs on the model's grid or
raises the package's DataError / ConfigError: never pandas', numpy's or a MemoryError.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.core.intake import read_runs

INPUTS = ("u1",)
OUTPUTS = ("y1", "y2")
COLUMNS = ("t_s", *INPUTS, *OUTPUTS)
FIXTURE = HealthCheck.function_scoped_fixture  # tmp_path is only written to, per example

cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(lambda v: f"{v:.6g}"),
    st.integers(-(10**12), 10**12).map(str),
    st.sampled_from(["", "nan", "NaN", "inf", "-inf", "abc", "1e400", "1,5", '"', "\x00"]),
)


@st.composite
def damaged_csv(draw: st.DrawFn) -> bytes:
    n = draw(st.integers(0, 40))
    header = list(COLUMNS)
    how = draw(st.sampled_from(["fine"] * 8 + ["dup", "missing", "extra", "none"]))
    if how == "dup":
        header[draw(st.integers(1, len(header) - 1))] = header[0]
    elif how == "missing":
        header.pop(draw(st.integers(0, len(header) - 1)))
    elif how == "extra":
        header.append(draw(st.sampled_from(["y1", "z", ""])))
    dt = draw(st.sampled_from([0.04, 0.04, 0.02, 0.01, 40.0, 1e-6, 3.0]))
    t = np.arange(n) * dt
    if n and draw(st.integers(0, 3)) == 0:
        t[draw(st.integers(0, n - 1))] = draw(st.sampled_from([-1.0, 1e15, t[0], np.nan]))
    rows = []
    for k in range(n):
        row = [f"{t[k]:.9g}"] + [f"{np.sin(k / 3 + j):.6f}" for j in range(len(header) - 1)]
        if draw(st.integers(0, 29)) == 0:
            row[draw(st.integers(0, len(row) - 1))] = draw(cells)
        if draw(st.integers(0, 59)) == 0:
            row = row[: draw(st.integers(0, len(row)))]
        rows.append(",".join(row))
    text = "\n".join(([] if how == "none" else [",".join(header)]) + rows) + "\n"
    blob = text.encode("utf-8", errors="surrogatepass")
    if draw(st.integers(0, 9)) == 0:  # and a few raw bytes anywhere
        i = draw(st.integers(0, max(len(blob) - 1, 0)))
        blob = blob[:i] + draw(st.binary(min_size=1, max_size=6)) + blob[i:]
    return blob


@settings(max_examples=150, deadline=None, suppress_health_check=[FIXTURE])
@given(blob=damaged_csv(), unit=st.sampled_from(["s", "ms"]))
def test_a_damaged_csv_is_read_or_refused_by_name(blob: bytes, unit: str, tmp_path: Path) -> None:
    f = tmp_path / "run.csv"
    f.write_bytes(blob)
    with contextlib.suppress(DataError, ConfigError):
        runs = read_runs(f, inputs=INPUTS, outputs=OUTPUTS, dt=0.04, time_unit=unit)
        assert runs.u.shape[:2] == runs.y.shape[:2]
        assert runs.t_s.size >= 2
        np.testing.assert_allclose(np.diff(runs.t_s), 0.04)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "cannot read"),
        ("t_s,u1,y1,y2\n", "at least 2 finite times"),
        ("t_s,u1,y1,y2\n0,1,2,3\n0.04,x,2,3\n", "must be numeric"),
        ("t_s,u1,y1\n0,1,2\n0.04,1,2\n", r"lacks columns \['y2'\]"),
        ("t_s,u1,y1,y1\n0,1,2,3\n0.04,1,2,3\n", r"names the columns \['y1'\] more than once"),
        ("t_s,u1,y1,y2\n0.04,1,2,3\n0,1,2,3\n", "must increase strictly"),
    ],
)
def test_the_common_damages_have_their_own_message(tmp_path: Path, text: str, match: str) -> None:
    f = tmp_path / "run.csv"
    f.write_text(text)
    with pytest.raises(DataError, match=match):
        read_runs(f, inputs=INPUTS, outputs=OUTPUTS, dt=0.04)
