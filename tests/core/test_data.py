"""Tests of Run and RunBatch (ssme_detect.core.data): shapes, CSV/Parquet output, atomicity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ssme_detect.core.data import Run, RunBatch
from ssme_detect.core.errors import DataError
from ssme_detect.engine import Scenario, simulate_batch

COLS = ("pc_psia", "mr", "s_hpft_rpm")
UNITS = ("psia", "-", "rpm")


def _run(n: int = 5, seed: int = 0) -> Run:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.04
    # values spread over many decades, to exercise the 9-digit text format
    v = rng.normal(size=(n, 3)) * np.array([3000.0, 1e-3, 3.4e4])
    return Run(t, v, COLS, UNITS, {"seed": seed}, v + 1.0)


def test_run_accessors() -> None:
    r = _run()
    assert r.n_samples == 5
    assert r.dt == pytest.approx(0.04)
    np.testing.assert_array_equal(r["mr"], r.values[:, 1])
    np.testing.assert_array_equal(r.true("mr"), r.values[:, 1] + 1.0)
    np.testing.assert_array_equal(r.select(["s_hpft_rpm", "pc_psia"]), r.values[:, [2, 0]])
    assert r.unit("s_hpft_rpm") == "rpm"
    with pytest.raises(DataError, match="nope"):
        r["nope"]


@pytest.mark.parametrize(
    ("t", "values", "columns", "units", "match"),
    [
        (np.arange(4.0), np.zeros(4), COLS, UNITS, "shape"),  # 1-D values
        (np.arange(4.0), np.zeros((5, 3)), COLS, UNITS, "n_samples=4"),  # rows != t
        (np.arange(4.0), np.zeros((4, 3, 1)), COLS, UNITS, "shape"),
        (np.arange(4.0), np.zeros((4, 3)), COLS[:2], UNITS, "3 entries"),
        (np.arange(4.0), np.zeros((4, 3)), COLS, UNITS[:2], "3 entries"),
        (np.arange(4.0), np.zeros((4, 3)), ("a", "a", "b"), UNITS, "unique"),
    ],
)
def test_run_shape_validation(
    t: np.ndarray, values: np.ndarray, columns: tuple[str, ...], units: tuple[str, ...], match: str
) -> None:
    with pytest.raises(DataError, match=match):
        Run(t, values, columns, units)


@pytest.mark.parametrize(
    ("values", "metas", "match"),
    [
        (np.zeros((4, 3)), ({},), "n_runs"),  # 2-D
        (np.zeros((2, 5, 3)), ({}, {}), "n_samples=4"),  # samples != t
        (np.zeros((2, 4, 3)), ({},), "one entry per run"),
        (np.zeros((2, 4, 2)), ({}, {}), "2 entries"),
    ],
)
def test_batch_shape_validation(
    values: np.ndarray, metas: tuple[dict[str, int], ...], match: str
) -> None:
    with pytest.raises(DataError, match=match):
        RunBatch(np.arange(4.0), values, COLS, UNITS, metas)


def test_batch_indexing_and_from_runs() -> None:
    runs = [_run(seed=s) for s in range(3)]
    b = RunBatch.from_runs(runs)
    assert len(b) == 3
    np.testing.assert_array_equal(b[1].values, runs[1].values)
    assert b[2].meta == {"seed": 2}
    assert b.truth is not None
    np.testing.assert_array_equal(b[0].truth, runs[0].truth)
    np.testing.assert_array_equal(b.select(["mr"])[:, :, 0], np.stack([r["mr"] for r in runs]))
    assert [r.meta["seed"] for r in b] == [0, 1, 2]
    with pytest.raises(DataError, match="nope"):
        b.select(["mr", "nope"])
    with pytest.raises(DataError, match="at least one"):
        RunBatch.from_runs([])
    other = Run(np.arange(5) * 0.05, runs[0].values, COLS, UNITS)
    with pytest.raises(DataError, match="share"):
        RunBatch.from_runs([runs[0], other])


def test_to_csv_round_trip(tmp_path: Path) -> None:
    r = _run(n=50)
    out = r.to_csv(tmp_path / "run.csv")
    assert out == tmp_path / "run.csv"
    df = pd.read_csv(out)
    assert list(df.columns) == ["t_s", *COLS]
    # written with 9 significant digits: each number is within half a unit in its 9th
    # digit, i.e. a relative error of at most 5e-9
    np.testing.assert_allclose(df["t_s"].to_numpy(), r.t_s, rtol=5e-9, atol=0)
    np.testing.assert_allclose(df[list(COLS)].to_numpy(), r.values, rtol=5e-9, atol=0)
    # and it is the 9-digit rounding (up to one ulp of the reader's text-to-float)
    expected = np.vectorize(lambda x: float(f"{x:.9g}"))(r.values)
    np.testing.assert_allclose(df[list(COLS)].to_numpy(), expected, rtol=2.0**-52, atol=0)


def test_simulated_run_to_csv(tmp_path: Path) -> None:
    run = simulate_batch([Scenario("paper", seed=3)], duration=1.0)[0]
    df = pd.read_csv(run.to_csv(tmp_path / "sim.csv"))
    assert df.shape == (25, 1 + len(run.columns))
    assert df.columns[0] == "t_s"
    np.testing.assert_allclose(df[list(run.columns)].to_numpy(), run.values, rtol=5e-9, atol=0)


def test_to_parquet_round_trip(tmp_path: Path) -> None:
    runs = [_run(n=7, seed=s) for s in range(3)]
    b = RunBatch.from_runs(runs)
    out = b.to_parquet(tmp_path / "batch.parquet")
    df = pd.read_parquet(out)
    assert list(df.columns) == ["run", "t_s", *COLS]
    assert len(df) == 3 * 7
    np.testing.assert_array_equal(df["run"].to_numpy(), np.repeat([0, 1, 2], 7))
    np.testing.assert_array_equal(df["t_s"].to_numpy(), np.tile(runs[0].t_s, 3))
    # Parquet stores float64 exactly
    np.testing.assert_array_equal(df[list(COLS)].to_numpy(), b.values.reshape(-1, 3))


def test_to_frame() -> None:
    b = RunBatch.from_runs([_run(n=3, seed=s) for s in range(2)])
    df = b.to_frame()
    assert list(df.columns) == ["run", "t_s", *COLS]
    assert df.index.tolist() == list(range(6))


def test_csv_write_failure_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(self: pd.DataFrame, fh: object, **kwargs: object) -> None:
        fh.write("t_s,pc_psia\n0,1\n")  # type: ignore[attr-defined]
        raise OSError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_csv", broken)
    with pytest.raises(OSError, match="disk full"):
        _run().to_csv(tmp_path / "run.csv")
    assert list(tmp_path.iterdir()) == []


def test_csv_write_failure_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "run.csv"
    target.write_text("old\n")

    def broken(self: pd.DataFrame, fh: object, **kwargs: object) -> None:
        fh.write("t_s,pc_psia\n")  # type: ignore[attr-defined]
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_csv", broken)
    with pytest.raises(KeyboardInterrupt):
        _run().to_csv(target)
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]


def test_parquet_write_failure_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(self: pd.DataFrame, fh: object, **kwargs: object) -> None:
        fh.write(b"PAR1")  # type: ignore[attr-defined]
        raise RuntimeError("boom")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", broken)
    with pytest.raises(RuntimeError, match="boom"):
        RunBatch.from_runs([_run()]).to_parquet(tmp_path / "b.parquet")
    assert list(tmp_path.iterdir()) == []


def test_noise_free_values_are_required_where_asked() -> None:
    t = np.arange(3) * 0.04
    b = RunBatch(t, np.zeros((1, 3, 1)), ("x",), ("-",), ({},))
    with pytest.raises(DataError, match="kept no noise-free values"):
        b.noise_free()
    kept = RunBatch(t, np.zeros((1, 3, 1)), ("x",), ("-",), ({},), np.ones((1, 3, 1)))
    assert kept.noise_free().sum() == 3.0
