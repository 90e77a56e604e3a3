"""Intake of real data (files, names, units, grid, dropouts) and time alignment."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.engine import simulate
from ssme_detect.gap import align_runs, convert, estimate_lag, read_runs, resample
from ssme_detect.gap.align import shift

INPUTS = ("opov_cmd_deg", "fpov_cmd_deg")
OUTPUTS = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")


def test_unit_conversions() -> None:
    # NIST SP 811: 1 psi = 6.894757 kPa; gauge to absolute adds one standard atmosphere
    assert convert(np.array([6.894757]), "kPa", "psia")[0] == pytest.approx(1.0)
    assert convert(np.array([0.0]), "psig", "psia")[0] == pytest.approx(14.696)
    assert convert(np.array([2 * np.pi]), "rad/s", "rpm")[0] == pytest.approx(60.0)
    x = np.array([3.0, 2000.0])
    np.testing.assert_allclose(convert(convert(x, "MPa", "bar"), "bar", "MPa"), x)
    with pytest.raises(ConfigError, match="different dimensions"):
        convert(x, "kPa", "rpm")
    with pytest.raises(ConfigError, match="unit must be one of"):
        convert(x, "furlong", "psia")


def test_resampling_is_exact_for_linear_signals_and_marks_gaps() -> None:
    t = np.r_[np.arange(0, 1.0, 0.01), np.arange(1.5, 3.0, 0.01)]  # a 0.5 s hole at 1 s
    x = np.stack([2.0 * t + 1.0, -t], axis=1)
    grid, v = resample(t, x, 0.04)
    assert grid[0] == 0.0
    assert grid[-1] == pytest.approx(2.96)
    ok = np.isfinite(v[:, 0])
    np.testing.assert_allclose(v[ok, 0], 2.0 * grid[ok] + 1.0, rtol=1e-12)
    hole = (grid > 0.99) & (grid < 1.5)
    assert np.isnan(v[hole, 0]).all()
    assert ok[~hole].all()
    with pytest.raises(DataError, match="increase strictly; it does not at row 3"):
        resample(np.array([0.0, 0.1, 0.2, 0.2]), np.zeros((4, 1)), 0.04)


def _write_real(folder: Path, n: int = 3) -> list:  # type: ignore[type-arg]
    runs = []
    for i in range(n):
        run = simulate("paper", ["opov-stuck:48@2"] if i else [], seed=i)
        df = run.to_frame()[["t_s", *INPUTS, *OUTPUTS]]
        df = df.rename(columns={"pc_psia": "PC_kPa"})
        df["PC_kPa"] = df["PC_kPa"] * 6.894757
        df.loc[50:53, "s_hpft_rpm"] = np.nan  # a dropout
        df.to_csv(folder / f"run{i}.csv", index=False)
        runs.append(run)
    return runs


def test_read_a_folder_of_csv_files(tmp_path: Path) -> None:
    runs = _write_real(tmp_path)
    real = read_runs(
        tmp_path, inputs=INPUTS, outputs=OUTPUTS, dt=0.04,
        rename={"PC_kPa": "pc_psia"}, units={"pc_psia": ("kPa", "psia")},
    )  # fmt: skip
    assert real.names == ("run0", "run1", "run2")
    assert real.y.shape == (3, 200, 4)
    np.testing.assert_allclose(real.y[1, :, 0], runs[1]["pc_psia"], rtol=1e-8)
    assert np.isnan(real.y[:, 50:54, 2]).all()
    assert real.report[0]["output_dropouts"] == 4
    assert real.report[0]["units"] == {"pc_psia": "kPa -> psia"}
    with pytest.raises(DataError, match=r"lacks columns \['pc_psia'\]"):
        read_runs(tmp_path, inputs=INPUTS, outputs=OUTPUTS, dt=0.04)


def test_read_parquet_with_a_run_column_and_hold_input_dropouts(tmp_path: Path) -> None:
    frames = []
    for i in range(2):
        df = simulate("paper", seed=i).to_frame()[["t_s", *INPUTS, *OUTPUTS]]
        df.loc[10:12, "opov_cmd_deg"] = np.nan
        df["run"] = f"test-{i}"
        frames.append(df)
    path = tmp_path / "real.parquet"
    pd.concat(frames).to_parquet(path)
    real = read_runs(path, inputs=INPUTS, outputs=OUTPUTS, dt=0.04)
    assert real.names == ("test-0", "test-1")
    assert np.isfinite(real.u).all()
    np.testing.assert_array_equal(real.u[0, 10:13, 0], real.u[0, 9, 0])  # held
    assert real.report[0]["input_dropouts_held"] == 3
    with pytest.raises(DataError, match="needs a 'trial' column"):
        read_runs(path, inputs=INPUTS, outputs=OUTPUTS, dt=0.04, run_column="trial")


def test_lag_recovered_to_a_fraction_of_a_sample() -> None:
    run = simulate("paper", noise="none")
    u = run.select(list(INPUTS))
    for lag in (6.0, -3.0, 2.4):
        late = shift(u, lag)
        late = np.where(np.isfinite(late), late, u[0])
        tau, peak = estimate_lag(late, u, 20)
        assert tau == pytest.approx(lag, abs=0.25)
        assert peak > 0.9


def test_align_paired_runs_by_their_inputs(tmp_path: Path) -> None:
    _write_real(tmp_path, 2)
    kw = {"inputs": INPUTS, "outputs": OUTPUTS, "dt": 0.04, "rename": {"PC_kPa": "pc_psia"},
          "units": {"pc_psia": ("kPa", "psia")}}  # fmt: skip
    real = read_runs(tmp_path, **kw)
    sim_dir = tmp_path / "sim"
    sim_dir.mkdir()
    for i, name in enumerate(real.names):  # run 0's simulated record starts 0.2 s late
        df = pd.read_csv(tmp_path / f"{name}.csv")
        df = df.iloc[5:] if i == 0 else df  # (intake restarts every clock at 0)
        df.to_csv(sim_dir / f"{name}.csv", index=False)
    sim = read_runs(sim_dir, **kw)
    al = align_runs(real, sim)
    assert al.lag_s[0] == pytest.approx(0.2, abs=0.01)
    assert al.lag_s[1] == pytest.approx(0.0, abs=0.01)
    assert al.dated.all()
    flat = read_runs(tmp_path, **kw)
    flat.u[:] = 50.0  # no transient: the lag cannot be dated
    assert not align_runs(flat, flat).dated.any()


def test_edges_and_bad_files(tmp_path: Path) -> None:
    t = np.arange(0.0, 2.0, 0.01)
    x = np.where((t >= 0.3) & (t < 1.5), t, np.nan)[:, None]
    grid, v = resample(t, x, 0.04)
    assert np.isnan(v[grid < 0.29, 0]).all()  # missing before the first valid sample
    assert np.isnan(v[grid > 1.5, 0]).all()  # and after the last
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "run0.csv").write_text('t_s,opov_cmd_deg\n0,1\n0.04,"oops')
    with pytest.raises(DataError, match=r"cannot read|lacks columns|numeric"):
        read_runs(bad, inputs=INPUTS, outputs=OUTPUTS, dt=0.04)
    (bad / "run0.csv").write_text("")
    with pytest.raises(DataError, match="cannot read"):
        read_runs(bad, inputs=INPUTS, outputs=OUTPUTS, dt=0.04)


def test_paired_runs_must_share_names(tmp_path: Path) -> None:
    _write_real(tmp_path, 2)
    kw = {"inputs": INPUTS, "outputs": OUTPUTS, "dt": 0.04, "rename": {"PC_kPa": "pc_psia"},
          "units": {"pc_psia": ("kPa", "psia")}}  # fmt: skip
    real = read_runs(tmp_path, **kw)
    other = real.subset([1, 0])
    with pytest.raises(DataError, match="pair real run for run by name"):
        align_runs(real, other)
