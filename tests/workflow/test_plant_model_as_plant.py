"""An identified PlantModel is a Plant, and the gap tool re-runs any Plant."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _plants import LinearPlant  # tests/workflow/_plants.py

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.core.intake import RealRuns
from ssme_detect.core.plant import Plant
from ssme_detect.gap.diagnosis import diagnose_gap
from ssme_detect.ident import AlphaModel, AlphaStructure, random_alpha_model
from ssme_detect.workflow import identify_plant
from ssme_detect.workflow.model import PlantModel

SIGMA = 0.05  # sensor noise of the "real" runs
BIAS = 0.4  # the unmodelled effect: an offset on output p1


@pytest.fixture(scope="module")
def model() -> PlantModel:
    truth = random_alpha_model(AlphaStructure((2, 1), 2), 11, dt=0.1)
    plant = LinearPlant(truth, np.array([40.0, 60.0]), np.array([10.0, 3.0]))
    return identify_plant(plant, plant.u0, [2.0, 1.0], n_samples=1500, n_runs=2, max_index=2)


def _inputs(model: PlantModel, n_runs: int, n: int, seed: int, hold: int = 50) -> np.ndarray:
    """Steps about the operating input, a new level every ``hold`` samples."""
    rng = np.random.default_rng(seed)
    u0 = model.model.operating_point[1]
    levels = rng.uniform(-2.0, 2.0, size=(n_runs, n // hold + 1, u0.size))
    return u0 + np.repeat(levels, hold, axis=1)[:, :n]


def test_a_plant_model_is_a_plant_started_in_steady_state(model: PlantModel) -> None:
    assert isinstance(model, Plant)
    assert model.input_names == ("valve0", "valve1")
    assert model.output_names == ("p0", "p1")
    u0 = model.model.operating_point[1]
    # a constant input holds the output at the model's steady state from the first sample
    held = np.tile(u0 + np.array([1.5, -0.7]), (300, 1))
    y = model.simulate(held)
    m = model.model
    x_ss = np.linalg.solve(np.eye(m.a.shape[0]) - m.a, m.b @ np.array([1.5, -0.7]))
    np.testing.assert_allclose(y, np.tile(m.operating_point[0] + m.c @ x_ss, (300, 1)), atol=1e-9)
    # the same as starting from rest long before, once that start has died away
    u = _inputs(model, 1, 400, seed=1)[0]
    warm = np.vstack([np.tile(u[0], (2000, 1)), u])
    np.testing.assert_allclose(model.simulate(u), model.simulate(warm)[2000:], atol=1e-8)
    batch = _inputs(model, 3, 400, seed=2)
    np.testing.assert_allclose(model.simulate(batch)[1], model.simulate(batch[1]), rtol=1e-13)


def test_an_unstable_model_has_no_steady_state_to_start_from(model: PlantModel) -> None:
    from dataclasses import replace

    m = model.model
    unstable = AlphaModel(m.structure, m.k * 50, m.h, m.b, dt=m.dt, y0=m.operating_point[0],
                          u0=m.operating_point[1])  # fmt: skip
    assert np.max(np.abs(np.linalg.eigvals(unstable.a))) > 1
    with pytest.raises(DataError, match=r"not stable .* no steady state"):
        replace(model, model=unstable).simulate(np.zeros((10, 2)))


def _real(model: PlantModel, n_runs: int = 6, n: int = 600, hold: int = 50) -> RealRuns:
    u = _inputs(model, n_runs, n, seed=3, hold=hold)
    y = model.simulate(u)
    y[:, :, 1] += BIAS
    y += SIGMA * np.random.default_rng(4).standard_normal(y.shape)
    t = np.arange(n) * model.dt
    names = tuple(f"run{i}" for i in range(n_runs))
    return RealRuns(names, t, u, y, model.input_names, model.output_names)


def test_the_gap_tool_re_runs_a_plant_and_names_its_missing_offset(model: PlantModel) -> None:
    real = _real(model)
    res = diagnose_gap(
        real,
        simulator=model,
        noise_var={c: SIGMA**2 for c in model.output_names},
        heldout_every=3,
        pairs=False,
    )
    att = res.attribution
    assert (att.verdict, att.verdict_channel) == ("sensor-bias", "p1")
    fit = att.ranking[0]
    # least squares on a constant offset is the mean of the calibration residual: its
    # standard error is sigma / sqrt(n) over the 4 calibration runs of 600 samples
    se = SIGMA / np.sqrt(4 * 600)
    assert abs(fit.params["bias"] - BIAS) <= 4 * se
    # where: the offset is on p1 only, so p1 is the worst channel by far
    assert res.where.worst_channel == "p1"
    assert res.where.channels["p1"] > 3 * res.where.channels["p0"]
    with pytest.warns(DeprecationWarning, match="GapWhere.*was a dict before 0.3"):
        assert res.where["channels"] == res.where.channels


def test_a_plant_of_other_channels_or_interval_is_refused(model: PlantModel) -> None:
    real = _real(model, n_runs=3, n=100)
    with pytest.raises(ConfigError, match="a Plant is re-run as it is: give engine=False"):
        diagnose_gap(real, simulator=model, engine=True)
    other = RealRuns(real.names, real.t_s, real.u, real.y, ("a", "b"), real.outputs)
    with pytest.raises(ConfigError, match=r"the plant's inputs \['valve0', 'valve1'\] must be"):
        diagnose_gap(other, simulator=model)
    slow = RealRuns(real.names, real.t_s * 2, real.u, real.y, real.inputs, real.outputs)
    with pytest.raises(ConfigError, match=r"the plant is sampled every 0\.1 s and the runs every"):
        diagnose_gap(slow, simulator=model)


def test_gap_command_line_with_a_plant_model(model: PlantModel, tmp_path: Path) -> None:
    """``gap --model plant:FILE``: channels and interval come from the model file."""
    path = model.save(tmp_path / "model.sdm")
    real = _real(model)
    folder = tmp_path / "real"
    folder.mkdir()
    for i, name in enumerate(real.names):
        cols = {"t_s": real.t_s}
        cols |= {c: real.u[i, :, j] for j, c in enumerate(real.inputs)}
        cols |= {c: real.y[i, :, j] for j, c in enumerate(real.outputs)}
        pd.DataFrame(cols).to_csv(folder / f"{name}.csv", index=False)
    out = tmp_path / "gap.json"
    cmd = [sys.executable, "-m", "ssme_detect.cli", "gap", "--real", str(folder),
           "--model", f"plant:{path}", "--json", str(out), "--quiet"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    doc = json.loads(out.read_text())
    config = doc["provenance"]["config"]
    assert (config["inputs"], config["outputs"], config["dt"]) == (
        ["valve0", "valve1"],
        ["p0", "p1"],
        0.1,
    )
    # without the noise levels the tool cannot test "noise", but the offset still stands out
    assert (doc["verdict"], doc["verdict_channel"]) == ("sensor-bias", "p1")
    se = SIGMA / np.sqrt(4 * 600)  # as in the test above
    assert abs(doc["ranking"][0]["params"]["bias"] - BIAS) <= 4 * se


def _folder(real: RealRuns, folder: Path, time: str = "t_s") -> Path:
    folder.mkdir()
    for i, name in enumerate(real.names):
        cols = {time: real.t_s}
        cols |= {c: real.u[i, :, j] for j, c in enumerate(real.inputs)}
        cols |= {c: real.y[i, :, j] for j, c in enumerate(real.outputs)}
        pd.DataFrame(cols).to_csv(folder / f"{name}.csv", index=False)
    return folder


def test_gap_options_for_a_users_data(model: PlantModel, tmp_path: Path) -> None:
    """--heldout, --noise (given or estimated), --time-column: each changes what it says."""
    from ssme_detect.cli import main
    from ssme_detect.gap.noise import estimate_noise_sd

    path = model.save(tmp_path / "model.sdm")
    real = _real(model, n=1200, hold=200)  # holds long enough to settle (below)
    folder = _folder(real, tmp_path / "real", time="clock")
    base = ["gap", "--real", str(folder), "--model", f"plant:{path}", "--time-column", "clock",
            "--quiet"]  # fmt: skip
    out = tmp_path / "a.json"
    assert main([*base, "--heldout", "run1,run4", "--noise", "p0=0.05,p1=0.05",
                 "--json", str(out)]) == 0  # fmt: skip
    doc = json.loads(out.read_text())
    assert doc["heldout_runs"] == ["run1", "run4"]
    assert {v["source"] for v in doc["noise"].values()} == {"given (--noise)"}
    out = tmp_path / "b.json"
    assert main([*base, "--heldout", "run[05]", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["heldout_runs"] == ["run0", "run5"]
    # estimated from the steady halves of the 200-sample input holds (6 per run): the
    # spread of the six runs' estimates gives the standard error of their mean; the model
    # (spectral radius 0.9) settles to 0.9^100 = 3e-5 of a step in the first half of a
    # hold, a drift far below the noise's difference SD (0.07); with 50-sample holds it
    # would not (0.9^25 = 7 %: the estimate comes out 27 % high)
    per_run = [estimate_noise_sd(real.subset([i]))["p0"].sd for i in range(real.n_runs)]
    se = float(np.std(per_run, ddof=1) / np.sqrt(len(per_run)))
    assert doc["noise"]["p0"]["source"] == "estimated from the steady stretches of the real runs"
    assert abs(np.mean(per_run) - SIGMA) <= 4 * se
    assert abs(doc["noise"]["p0"]["sd"] - SIGMA) <= 4 * se
    assert main([*base, "--heldout", "nothing*"]) == 2
    assert main([*base, "--noise", "p9=1"]) == 2
