"""`ssme-detect gap` from outside: files in, the JSON contract and the report out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ssme_detect.cli import main
from ssme_detect.engine import simulate
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.gap.effects import effect
from ssme_detect.ssme.scenarios import random_profile

INPUTS = ["opov_cmd_deg", "fpov_cmd_deg"]
OUTPUTS = ["pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm"]


def _write_pairs(root: Path, hidden: str | None) -> tuple[Path, Path]:
    real_dir, sim_dir = root / "real", root / "sim"
    real_dir.mkdir()
    sim_dir.mkdir()
    rng = np.random.default_rng(3)
    for i in range(6):
        prof = random_profile(rng, 8.0, n_segments=3)
        run = simulate(prof, noise="none", duration=8.0)
        df = run.to_frame()[["t_s", *INPUTS, *OUTPUTS]]
        df.to_csv(sim_dir / f"run{i}.csv", index=False)
        pc = df["pc_psia"].to_numpy()
        if hidden == "sensor-lag":
            pc = effect("sensor-lag").apply(pc, 0.15, 0.04)
        real = df.copy()
        real["pc_psia"] = pc
        for c in OUTPUTS:
            real[c] = real[c] + DEFAULT_NOISE[c] * rng.standard_normal(len(real))
        real["pc_kpa"] = real.pop("pc_psia") * 6.894757
        real.to_csv(real_dir / f"run{i}.csv", index=False)
    return real_dir, sim_dir


def test_gap_on_paired_files_names_a_hidden_sensor_lag(tmp_path: Path) -> None:
    real, sim = _write_pairs(tmp_path, "sensor-lag")
    out, rep = tmp_path / "gap.json", tmp_path / "report"
    args = ["gap", "--real", str(real), "--sim", str(sim), "--rename", "pc_kpa=pc_psia",
            "--units", "pc_psia=kPa:psia", "--json", str(out), "--report", str(rep)]  # fmt: skip
    assert main(args) == 0
    doc = json.loads(out.read_text())
    assert {"where", "ranking", "verdict", "verdict_channel", "tied"} <= set(doc)
    assert doc["verdict"] == "sensor-lag"
    assert doc["verdict_channel"] == "pc_psia"
    top = doc["ranking"][0]
    assert set(top) >= {"effect", "channel", "params", "heldout_nrmse_before",
                        "heldout_nrmse_after", "shrink_ratio", "evidence"}  # fmt: skip
    assert top["params"]["tau"] == pytest.approx(0.15, rel=0.2)
    assert top["shrink_ratio"] > 1.2
    assert doc["where"]["worst_channel"] == "pc_psia"
    regions = doc["where"]["regions"]
    assert set(regions) == {"pc_psia", "mr"}
    assert len(regions["mr"]) == 4  # quartile bins, each with its share and NRMSE
    assert sum(b["fraction"] for b in regions["pc_psia"]) == pytest.approx(1.0, abs=0.02)
    assert {u["effect"] for u in doc["untested"]} >= {"actuator-lag", "turbine-efficiency"}
    for f in ("gap.md", "gap_map.png", "model_error_bode.png"):
        assert (rep / f).stat().st_size > 0
    # the Which table shows the three leftover tests of each candidate, as in the JSON
    row = next(x for x in (rep / "gap.md").read_text().splitlines()
               if x.startswith("| sensor-lag | `pc_psia`"))  # fmt: skip
    cells = [c.strip() for c in row.strip("|").split("|")]
    zs = [top["leftover_z"], top["leftover_z_cal"], top["structure_z"]]
    assert cells[8:11] == [f"{z:.1f}" for z in zs]


def test_gap_refuses_bad_arguments(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    real, sim = _write_pairs(tmp_path, None)
    assert main(["gap", "--real", str(real)]) == 2
    assert "exactly one of --sim" in capsys.readouterr().err
    assert main(["gap", "--real", str(real), "--model", "matlab"]) == 2
    assert "--model must be" in capsys.readouterr().err
    assert main(["gap", "--real", str(real), "--sim", str(sim), "--units", "pc_psia=kPa"]) == 2
    assert "--units entries must be" in capsys.readouterr().err
    good = ["gap", "--real", str(real), "--sim", str(sim), "--rename", "pc_kpa=pc_psia",
            "--units", "pc_psia=kPa:psia"]  # fmt: skip
    assert main([*good, "--region", "thrust"]) == 2
    assert "--region must be one of the --outputs" in capsys.readouterr().err
    short = tmp_path / "short"
    short.mkdir()
    for f in sorted(real.glob("*.csv")):
        lines = f.read_text().splitlines()
        (short / f.name).write_text("\n".join(lines[:40]) + "\n")
    args = ["gap", "--real", str(short), "--sim", str(sim), "--rename", "pc_kpa=pc_psia",
            "--units", "pc_psia=kPa:psia"]  # fmt: skip
    assert main(args) == 2
    assert "at least 76 valid samples" in capsys.readouterr().err


@pytest.mark.slow
def test_gap_with_the_engine_model_names_a_hidden_actuator_lag(tmp_path: Path) -> None:
    from ssme_detect.engine.profiles import CommandHistory

    real_dir = tmp_path / "real"
    real_dir.mkdir()
    rng = np.random.default_rng(4)
    for i in range(6):
        run = simulate(random_profile(rng, 8.0, n_segments=3), noise="none", duration=8.0)
        cmd = run.select(INPUTS)
        lagged = effect("actuator-lag").apply(cmd[:, 0], 0.2, 0.04)
        hist = CommandHistory(run.t_s, lagged, cmd[:, 1])
        actual = simulate(hist, noise="default", seed=i, duration=8.0)
        df = actual.to_frame()[["t_s", *OUTPUTS]]
        df.insert(1, "opov_cmd_deg", cmd[:, 0])  # the file records the commands sent
        df.insert(2, "fpov_cmd_deg", cmd[:, 1])
        df.to_csv(real_dir / f"run{i}.csv", index=False)
    out = tmp_path / "gap.json"
    assert main(["gap", "--real", str(real_dir), "--model", "engine", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert (doc["verdict"], doc["verdict_channel"]) == ("actuator-lag", "opov_cmd_deg")
    assert doc["ranking"][0]["params"]["tau"] == pytest.approx(0.2, rel=0.2)


@pytest.mark.slow
def test_a_hidden_turbine_efficiency_loss_is_found_with_the_engine() -> None:
    from ssme_detect.core.intake import RealRuns
    from ssme_detect.gap.diagnosis import diagnose_gap
    from ssme_detect.gap.simulators import EngineSimulator

    rng = np.random.default_rng(6)
    sim = EngineSimulator(0.04, OUTPUTS, INPUTS)
    u = np.stack(
        [simulate(random_profile(rng, 6.0, n_segments=2), noise="none", duration=6.0).select(INPUTS)
         for _ in range(4)]
    )  # fmt: skip
    truth = sim.with_effect("turbine-efficiency", 0.03)(u)
    sigma = np.array([DEFAULT_NOISE[c] for c in OUTPUTS])
    y = truth + sigma * rng.standard_normal(truth.shape)
    t = np.arange(u.shape[1]) * 0.04
    real = RealRuns(tuple(f"r{i}" for i in range(4)), t, u, y, tuple(INPUTS), tuple(OUTPUTS))
    res = diagnose_gap(real, simulator=sim, engine=True, heldout_every=4, pairs=False)
    assert (res.attribution.verdict, res.attribution.verdict_channel) == (
        "turbine-efficiency", "engine"
    )  # fmt: skip
    fit = res.attribution.ranking[0]
    assert fit.params["loss"] == pytest.approx(0.03, rel=0.15)
    assert fit.shrink_ratio > 1.5


@pytest.mark.slow
def test_gap_trials_cli_contract(tmp_path: Path) -> None:
    out = tmp_path / "trials.json"
    rep = tmp_path / "rep"
    rc = main(["gap-trials", "--n", "2", "--seed", "4", "--jobs", "2", "--json", str(out),
               "--report", str(rep)])  # fmt: skip
    assert rc == 0
    doc = json.loads(out.read_text())
    for key in ("top1_accuracy", "withheld_unexplained_rate", "confusion",
                "median_shrink_ratio", "n_trials"):  # fmt: skip
        assert key in doc
    assert doc["n_trials"] == 2
    assert len(doc["trials"]) == 2
    for t in doc["trials"]:
        # the shrink of the answer: 1 when nothing is added, else the chosen fit's
        if t["verdict"] == "unexplained":
            assert t["shrink_ratio"] == 1.0
        else:
            chosen = [f for f in t["ranking"] if f["significant"] and f["adequate"]]
            assert t["shrink_ratio"] == chosen[0]["shrink_ratio"]
        assert t["truth"]["effect"] in doc["confusion"]
        assert t["ranking"]  # the diagnosis' fits are kept
    assert sum(sum(r.values()) for r in doc["confusion"].values()) == 2
    assert (rep / "trials.md").read_text().startswith("Blind check: 2 trials, seed 4")
    # the same seed gives the same trials (one worker or two)
    again = tmp_path / "again.json"
    assert main(["gap-trials", "--n", "1", "--seed", "4", "--jobs", "1", "--json", str(again)]) == 0
    assert json.loads(again.read_text())["trials"][0]["ranking"] == doc["trials"][0]["ranking"]


def test_gap_trials_cli_refuses_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["gap-trials", "--n", "0"]) == 2
    err = capsys.readouterr().err
    assert "Invalid value for '--n'" in err
    assert "(got '0')" in err
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["gap-trials", "--n", "1", "--report", str(f)]) == 2
    err = capsys.readouterr().err
    assert "--report: " in err
    assert "is a file; expected a folder" in err


def test_gap_downstream_cli_refuses_bad_jobs(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["gap-downstream", "--jobs", "0"]) == 2
    assert "--jobs must be -1 (every core) or an integer >= 1; got 0" in capsys.readouterr().err


def test_gap_cli_refuses_a_bad_leftover(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    real, sim = _write_pairs(tmp_path, None)
    rc = main(["gap", "--real", str(real), "--sim", str(sim), "--max-leftover", "0"])
    assert rc == 2
    assert "--max-leftover must be in (0, 1]; got 0" in capsys.readouterr().err


def test_progress_goes_to_stderr_and_quiet_silences_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # issue 16: progress mixed with the results on stdout, or no sign of life for minutes
    real, sim = _write_pairs(tmp_path, None)
    argv = ["gap", "--real", str(real), "--sim", str(sim), "--rename", "pc_kpa=pc_psia",
            "--units", "pc_psia=kPa:psia"]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert out.startswith("Verdict: ")  # the Markdown report, and nothing else
    assert "[" not in out.splitlines()[0]
    for stage in ("reading the real runs", "where: channels", "which effect: fitting",
                  "how much: held-out runs"):  # fmt: skip
        assert stage in err, err
    assert main([*argv, "--quiet"]) == 0
    out_q, err_q = capsys.readouterr()
    assert err_q == ""
    assert out_q == out  # the same result, only without the progress
