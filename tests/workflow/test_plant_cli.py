"""A plant that is not the SSME, from CSV files alone: identify -> calibrate -> detect.

The plant is a random stable alpha-canonical model with 20 outputs and 8 inputs (eqs. 1-3)
driven in innovations form, so that its deadbeat filter is the optimal one-step predictor
and the filter residual is white: a chi-square test calibrated to 1 % per sample on normal
records must then alarm on 1 % of fresh normal samples, within the binomial error of the
fresh count plus that of the calibrated quantile.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ssme_detect.cli import main
from ssme_detect.ident import AlphaModel, AlphaStructure, random_alpha_model

INDICES = (1,) * 17 + (2, 2, 2)
N = 2000
DT = 0.5
ONSET = 1000
INPUTS = [f"valve{i}" for i in range(8)]
OUTPUTS = [f"sensor{j}" for j in range(20)]


def _record(
    model: AlphaModel, rng: np.random.Generator, fault: tuple[str, int, float] | None = None
) -> pd.DataFrame:
    u = rng.choice([-0.5, 0.5], size=(N, model.m))
    h_inv = model.c[:, model.n - model.p :]
    e = (0.05 * rng.standard_normal((N, model.p))) @ h_inv.T
    x = np.zeros(model.n)
    y = np.empty((N, model.p))
    for t in range(N):
        ua = u[t].copy()
        if fault is not None and fault[0] == "actuator" and t >= ONSET:
            ua[fault[1]] += fault[2]
        y[t] = model.c @ x + e[t]
        x = model.a0 @ x + model.l @ y[t] + model.b @ ua
        if fault is not None and fault[0] == "sensor" and t >= ONSET:
            y[t, fault[1]] += fault[2]
    cols = {"time": np.arange(N) * DT}
    cols.update({name: u[:, i] for i, name in enumerate(INPUTS)})
    cols.update({name: y[:, j] for j, name in enumerate(OUTPUTS)})
    return pd.DataFrame(cols)


@pytest.fixture(scope="module")
def plant(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("plant")
    rng = np.random.default_rng(2026)
    model = random_alpha_model(AlphaStructure(INDICES, 8), rng, spectral_radius=0.8, dt=DT)
    for folder, n_runs in (("train", 3), ("normal", 4), ("fresh", 5)):
        (root / folder).mkdir()
        for k in range(n_runs):
            _record(model, rng).to_csv(root / folder / f"run{k}.csv", index=False)
    (root / "faults").mkdir()
    _record(model, rng, ("sensor", 3, 0.4)).to_csv(root / "faults" / "sensor.csv", index=False)
    _record(model, rng, ("actuator", 2, 0.5)).to_csv(root / "faults" / "actuator.csv", index=False)
    return root


@pytest.mark.slow
def test_identify_calibrate_detect_from_csv_files_alone(plant: Path, tmp_path: Path) -> None:
    model, det = tmp_path / "plant.sdm", tmp_path / "chi2.sdm"
    common = ["--time-column", "time", "--quiet"]
    argv = ["identify", "--data", str(plant / "train"), "--inputs", ",".join(INPUTS)]
    argv += ["--outputs", ",".join(OUTPUTS), "--max-index", "2", "--out", str(model)]
    assert main([*argv, "--json", str(tmp_path / "id.json"), *common]) == 0
    ident = json.loads((tmp_path / "id.json").read_text())
    assert tuple(ident["indices"]) == INDICES  # the true structure, found by the greedy search
    assert ident["search"] == "greedy"
    assert ident["spectral_radius"] < 1.0
    assert ident["records"]["dt_s"] == DT  # the interval taken from the data

    argv = ["calibrate", "--model", str(model), "--data", str(plant / "normal"), "--detector"]
    argv += ["chi2", "--rate", "0.01", "--per", "sample", "--out", str(det)]
    assert main([*argv, "--json", str(tmp_path / "cal.json"), *common]) == 0
    cal = json.loads((tmp_path / "cal.json").read_text())
    assert cal["alarms"] <= cal["allowed"] == int(0.01 * cal["exposure"])
    n_cal = cal["exposure"]

    out = tmp_path / "fresh.json"
    argv = ["detect", "--model", str(model), "--detector", str(det), "--data", str(plant / "fresh")]
    assert main([*argv, "--json", str(out), "--residuals", str(tmp_path / "res"), *common]) == 0
    runs = json.loads(out.read_text())["runs"]
    assert [r["name"] for r in runs] == [f"run{k}" for k in range(5)]
    alarms = sum(len(r["alarms"]) for r in runs)
    scored = sum(r["n_samples"] - 2 for r in runs)  # from the filter's start-up (mu = 2) on
    rate = alarms / scored
    se = np.sqrt(0.01 * 0.99 / scored) + np.sqrt(0.01 * 0.99 / n_cal)
    assert abs(rate - 0.01) <= 4.0 * se
    assert sorted(p.name for p in (tmp_path / "res").iterdir()) == [f"run{k}.csv" for k in range(5)]

    out = tmp_path / "faults.json"
    argv = [
        "detect",
        "--model",
        str(model),
        "--detector",
        str(det),
        "--data",
        str(plant / "faults"),
    ]
    assert main([*argv, "--json", str(out), "--samples", f"{ONSET}:", *common]) == 0
    for run in json.loads(out.read_text())["runs"]:
        assert run["first_alarm"] is not None
        assert run["first_alarm"] - ONSET <= 5  # found within a few samples of the onset
        assert run["alarm_fraction"] >= 0.9
        assert all(a >= ONSET for a in run["alarms"])


def test_bad_input_names_the_option(
    plant: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "m.sdm"
    argv = ["identify", "--data", str(plant / "train"), "--inputs", "nope", "--outputs", "sensor0"]
    assert main([*argv, "--time-column", "time", "--out", str(model), "-q"]) == 2
    assert "lacks columns ['nope']" in capsys.readouterr().err
    argv = [
        "identify",
        "--data",
        str(plant / "train"),
        "--inputs",
        "valve0",
        "--outputs",
        "sensor0",
    ]
    assert main([*argv, "--out", str(model), "-q"]) == 2  # no t_s column
    assert "--time-column" in capsys.readouterr().err
    assert main(["identify", "--inputs", "a", "--outputs", "b", "--out", str(model), "-q"]) == 2
    assert "--inputs applies to your own data: give --data" in capsys.readouterr().err
    argv = ["calibrate", "--model", str(model), "--data", str(plant / "normal"), "--samples", "x"]
    assert main([*argv, "--out", str(tmp_path / "d.sdm"), "-q"]) == 2
    assert "--samples must be FIRST:LAST" in capsys.readouterr().err


def test_a_time_series_has_no_inputs(plant: Path, tmp_path: Path) -> None:
    model = tmp_path / "ts.sdm"
    argv = [
        "identify",
        "--data",
        str(plant / "train"),
        "--inputs",
        "",
        "--outputs",
        "sensor0,sensor1",
    ]
    assert (
        main(
            [
                *argv,
                "--time-column",
                "time",
                "--out",
                str(model),
                "--json",
                str(tmp_path / "t.json"),
                "-q",
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["records"]["inputs"] == []
    assert doc["spectral_radius"] < 1.0
    assert max(doc["nrmse"].values()) < 1.0  # better than predicting the mean


def test_a_detector_calibrated_for_another_model_is_refused(
    plant: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b, det = tmp_path / "a.sdm", tmp_path / "b.sdm", tmp_path / "d.sdm"
    base = [
        "identify",
        "--data",
        str(plant / "train"),
        "--inputs",
        "valve0,valve1",
        "--time-column",
        "time",
        "-q",
    ]
    assert main([*base, "--outputs", "sensor0,sensor1", "--out", str(a)]) == 0
    assert main([*base, "--outputs", "sensor0,sensor1", "--indices", "2,2", "--out", str(b)]) == 0
    cal = ["calibrate", "--model", str(a), "--data", str(plant / "normal"), "--time-column", "time"]
    assert main([*cal, "--out", str(det), "-q"]) == 0
    capsys.readouterr()
    argv = ["detect", "--model", str(b), "--detector", str(det), "--data", str(plant / "fresh")]
    assert main([*argv, "--time-column", "time", "--json", str(tmp_path / "x.json"), "-q"]) == 2
    assert "calibrated for another model" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def test_records_at_another_interval_than_the_model_are_refused_unless_resampled(
    plant: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model, det = tmp_path / "m.sdm", tmp_path / "d.sdm"
    base = ["identify", "--data", str(plant / "train"), "--inputs", "valve0,valve1", "-q"]
    assert (
        main([*base, "--outputs", "sensor0,sensor1", "--time-column", "time", "--out", str(model)])
        == 0
    )
    slow = tmp_path / "slow"
    slow.mkdir()
    for f in (plant / "normal").glob("*.csv"):
        frame = pd.read_csv(f)
        frame["time"] *= 2.0  # the same samples, read as every 1 s instead of 0.5 s
        frame.to_csv(slow / f.name, index=False)
    cal = ["calibrate", "--model", str(model), "--data", str(slow), "--time-column", "time", "-q"]
    capsys.readouterr()
    assert main([*cal, "--out", str(det)]) == 2
    err = capsys.readouterr().err
    assert "sampled every 1 s and the model every 0.5 s; give --dt 0.5" in err
    assert not det.exists()
    assert main([*cal, "--dt", "0.5", "--out", str(det)]) == 0  # resampled on purpose
