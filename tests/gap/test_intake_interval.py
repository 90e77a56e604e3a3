"""The grid's interval: the data's own unless given, and anti-aliased resampling when given."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ssme_detect.core.errors import DataError
from ssme_detect.core.intake import ResampleWarning, read_runs


def _write(folder: Path, name: str, t: np.ndarray, u: np.ndarray, y: np.ndarray,
           time: str = "t_s") -> None:  # fmt: skip
    folder.mkdir(exist_ok=True)
    pd.DataFrame({time: t, "u": u, "y": y}).to_csv(folder / f"{name}.csv", index=False)


def test_the_interval_is_the_datas_own(tmp_path: Path) -> None:
    t = np.arange(500) * 0.01
    rng = np.random.default_rng(0)
    for i in range(3):
        _write(tmp_path, f"r{i}", t, rng.normal(size=500), rng.normal(size=500))
    runs = read_runs(tmp_path, inputs=["u"], outputs=["y"])
    assert runs.dt == pytest.approx(0.01, rel=1e-12)
    assert runs.y.shape == (3, 500, 1)
    back = pd.read_csv(tmp_path / "r1.csv")
    # the samples themselves: the grid k * dt meets the CSV's decimal times to ~1e-15 s,
    # so interpolation moves a value by at most that times its slope (|dy/dt| < 1e3 here)
    np.testing.assert_allclose(runs.y[1, :, 0], back["y"], rtol=0, atol=1e-9)
    assert not any(r["resampled"] for r in runs.report)


def test_runs_at_different_intervals_need_a_dt(tmp_path: Path) -> None:
    _write(tmp_path, "a", np.arange(100) * 0.01, np.zeros(100) + 1, np.arange(100.0))
    _write(tmp_path, "b", np.arange(100) * 0.02, np.zeros(100) + 1, np.arange(100.0))
    with pytest.raises(DataError, match=r"different intervals .* give dt to resample"):
        read_runs(tmp_path, inputs=["u"], outputs=["y"])
    with pytest.warns(ResampleWarning, match=r"1 of 2 runs resampled .* onto dt = 0.01 s"):
        runs = read_runs(tmp_path, inputs=["u"], outputs=["y"], dt=0.01)
    assert [r["resampled"] for r in runs.report] == [False, True]


def test_a_coarser_grid_is_anti_aliased(tmp_path: Path) -> None:
    """1 kHz: 5 Hz kept, 230 Hz removed; on a 100 Hz grid it would alias to 30 Hz.

    The low-pass (8th-order Butterworth at 40 Hz, forwards and backwards) passes 5 Hz with
    a gain of 1 - 4e-15 and stops 230 Hz by (230/40)^16 ~ 1e12; the 100 Hz grid's points
    are samples of the 1 kHz record, so the interior error is the filter's alone, below
    1e-6 of the amplitude. Plain decimation would leave the 230 Hz tone (amplitude 0.5)
    at 30 Hz.
    """
    t = np.arange(20_000) * 1e-3
    slow, fast = np.sin(2 * np.pi * 5 * t), 0.5 * np.sin(2 * np.pi * 230 * t)
    _write(tmp_path, "r", t, np.ones_like(t), slow + fast)
    with pytest.warns(ResampleWarning, match="low-passed at 40 Hz first"):
        runs = read_runs(tmp_path, inputs=["u"], outputs=["y"], dt=0.01)
    y = runs.y[0, :, 0]
    interior = slice(100, -100)  # the filter's start and end transients
    np.testing.assert_allclose(y[interior], slow[::10][interior], atol=1e-6)
    assert runs.report[0]["anti_alias_hz"] == pytest.approx(40.0)
    naive = (slow + fast)[::10]
    assert np.max(np.abs(naive[interior] - slow[::10][interior])) > 0.4  # what it avoids


def test_a_time_column_of_another_name(tmp_path: Path) -> None:
    _write(tmp_path, "r", np.arange(50) * 0.1, np.ones(50), np.arange(50.0), time="time")
    runs = read_runs(tmp_path, inputs=["u"], outputs=["y"], time_column="time")
    assert runs.dt == pytest.approx(0.1)
    with pytest.raises(DataError, match="has no time column 'clock'"):
        read_runs(tmp_path, inputs=["u"], outputs=["y"], time_column="clock")


def test_what_the_filter_leaves_of_white_noise(tmp_path: Path) -> None:
    """SD on the grid: sqrt(2 f_c B / f_s) of the raw noise (B the filter's noise bandwidth).

    20,000 samples of unit white noise at 1 kHz onto 100 Hz (2,000 samples): the grid's
    samples are nearly independent (the cut-off, 40 Hz, is near their Nyquist, 50 Hz), so the
    sample SD's standard error is about factor / sqrt(2 n); 5 of them bound it (a little
    correlation left widens it). Without the filter the noise keeps its level.
    """
    from ssme_detect.core.intake import anti_alias_noise_factor

    rng = np.random.default_rng(4)
    t = np.arange(20_000) * 1e-3
    _write(tmp_path, "r", t, np.ones_like(t), rng.normal(size=t.size))
    with pytest.warns(ResampleWarning):
        runs = read_runs(tmp_path, inputs=["u"], outputs=["y"], dt=0.01)
    factor = anti_alias_noise_factor(1e-3, 0.01)
    assert factor == pytest.approx(np.sqrt(2 * 40 * 0.9435511338745911 / 1000))
    assert runs.report[0]["noise_sd_factor"] == pytest.approx(factor)
    y = runs.y[0, 100:-100, 0]
    assert abs(np.std(y) - factor) <= 5 * factor / np.sqrt(2 * y.size)
    with pytest.warns(ResampleWarning, match="not anti-aliased"):
        raw = read_runs(tmp_path, inputs=["u"], outputs=["y"], dt=0.01, anti_alias=False)
    z = raw.y[0, :, 0]
    assert abs(np.std(z) - 1.0) <= 5 / np.sqrt(2 * z.size)
