"""The SSME on the monitor: the paper's two test faults replayed, a fleet, an engine-hour.

The batch pipeline is the diagnosis level's own: ``FaultDiagnoser.diagnose`` of
``engine_residuals`` (shipped diagnoser, its front end's GLR as the alarm). The paper's
test faults (OPOV stuck at 47.5 deg, FPOV at 55 deg; Duyar & Merrill, "Fault Detection and
Diagnosis") fly the paper profile for 18 s, the diagnoser's record length, so that the 8 s
window after the alarm is complete.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ssme_detect.cli import main
from ssme_detect.engine.channels import COMMAND_INPUTS, PAPER_OUTPUTS

TESTS = ("opov-stuck:47.5", "fpov-stuck:55")
DURATION = 18.0


def _frame(run: Any, engine: str | None = None) -> pd.DataFrame:
    from ssme_detect.engine.profiles import paper_profile

    df = pd.DataFrame({"t_s": run.t_s})
    for name in (*COMMAND_INPUTS, *PAPER_OUTPUTS):
        df[name] = run[name]
    power, mr = paper_profile().at(run.t_s)
    df["power_request_pct"], df["mr_request"] = power, mr
    if engine is not None:
        df.insert(0, "engine", engine)
    return df


@pytest.fixture(scope="module")
def paper_tests(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from ssme_detect.engine import Scenario, parse_faults, simulate_batch
    from ssme_detect.ident.linked import ExtrapolationWarning
    from ssme_detect.ssme.diagnoser_training import default_diagnoser
    from ssme_detect.ssme.engine_residuals import engine_residuals

    root = tmp_path_factory.mktemp("paper_tests")
    diag = default_diagnoser()
    scen = [Scenario("paper", parse_faults(f), seed=1000 + i) for i, f in enumerate(TESTS)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        runs = simulate_batch(scen, duration=DURATION)
        batch = diag.diagnose(engine_residuals(runs, diag.linked_, profile="paper"))
    files = []
    for i, fault in enumerate(TESTS):
        path = root / f"{fault.split(':')[0]}.csv"
        _frame(runs[i]).to_csv(path, index=False, float_format="%.17g")  # every bit
        files.append(path)
    fleet = pd.concat([_frame(runs[i], f"e{i}") for i in range(2)]).sort_values(
        ["t_s", "engine"], kind="stable"
    )
    fleet.to_csv(root / "fleet.csv", index=False, float_format="%.17g")
    return {"root": root, "files": files, "batch": batch, "fleet": root / "fleet.csv"}


def _events(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _replay(tmp: Path, name: str, *args: str) -> list[dict[str, Any]]:
    out = tmp / f"{name}.jsonl"
    assert main(["monitor", *args, "--events", str(out), "--quiet"]) == 0
    return _events(out)


def test_the_papers_test_faults_replayed_give_the_batch_alarm_and_diagnosis(
    paper_tests: dict[str, Any], tmp_path: Path
) -> None:
    for i, path in enumerate(paper_tests["files"]):
        want = paper_tests["batch"][i]
        for how in (["--profile", "paper"], ["--schedule", "power_request_pct,mr_request"]):
            ev = _replay(tmp_path, f"{i}{how[0]}", "--replay", str(path), *how)
            (alarm, *_) = [e for e in ev if e["event"] == "alarm"]
            (diag,) = [e for e in ev if e["event"] == "diagnosis"]
            assert alarm["sample"] == diag["alarm"] == want.alarm >= 0
            assert diag["onset"] == want.onset
            assert diag["complete"] is True
            assert diag["label"] == want.label
            assert diag["nearest"] == want.nearest
            # the same window; the scheduled matrices of one sample and of a block differ in
            # the last bits of their sums, so the severity agrees to rounding, not bit for bit
            assert diag["severity"] == pytest.approx(want.severity, rel=1e-9)
            assert diag["alternatives"] == list(want.alternatives)
    # what the diagnosis is: the FPOV named at 55 deg; the OPOV's 47.5 deg near its stuck mode
    assert paper_tests["batch"][1].label == "fpov-stuck"
    assert paper_tests["batch"][0].nearest == "opov-stuck"


def test_a_fleet_keyed_by_engine_gives_each_engine_its_own_replay(
    paper_tests: dict[str, Any], tmp_path: Path
) -> None:
    files = paper_tests["files"]
    by_id = _replay(
        tmp_path, "fleet", "--replay", str(paper_tests["fleet"]), "--id", "engine",
        "--profile", "paper",
    )  # fmt: skip
    by_file = _replay(
        tmp_path, "files", "--replay", str(files[0]), "--replay", str(files[1]),
        "--profile", "paper",
    )  # fmt: skip
    for i in range(2):
        alone = _replay(tmp_path, f"alone{i}", "--replay", str(files[i]), "--profile", "paper")
        assert {e["engine"] for e in alone if "engine" in e} == {files[i].stem}
        want = [e for e in alone if e["event"] != "heartbeat"]
        for fleet, name in ((by_id, f"e{i}"), (by_file, files[i].stem)):
            mine = [dict(e) for e in fleet if e.get("engine") == name and e["event"] != "heartbeat"]
            for e in mine:
                e["engine"] = files[i].stem
            assert mine == want


@pytest.mark.slow
def test_a_fault_free_engine_hour_raises_the_alarms_the_calibration_promises(
    tmp_path: Path,
) -> None:
    """200 fault-free runs of 18 s (1 engine-hour) of random profiles, replayed as a fleet
    of 200 engines, against a GLR calibrated to 20 alarms per hour on 3 other hours: the
    count must lie where the 95 % Garwood interval of the count holds 20/h."""
    from ssme_detect.bench.metrics import garwood_rate
    from ssme_detect.ident.linked import ExtrapolationWarning
    from ssme_detect.ssme.diagnoser_training import default_diagnoser
    from ssme_detect.ssme.scenarios import draw_cases, simulate_cases

    det = tmp_path / "glr.sdm"
    cal = ["monitor-calibrate", "--rate", "20", "--hours", "3", "--seed", "11", "--out", str(det)]
    assert main([*cal, "--json", str(tmp_path / "cal.json"), "--quiet"]) == 0
    calibration = json.loads((tmp_path / "cal.json").read_text())["calibration"]
    assert calibration["alarms"] <= calibration["allowed"] == 60

    diag = default_diagnoser()
    cases = draw_cases(["none"], 200, seed=12, duration=DURATION)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        runs, _res = simulate_cases(cases, diag.linked_, duration=DURATION)
    frames = []
    for i, c in enumerate(cases):
        df = pd.DataFrame({"engine": f"e{i:03d}", "t_s": runs.t_s})
        for _k, name in enumerate((*COMMAND_INPUTS, *PAPER_OUTPUTS)):
            df[name] = runs.select([name])[i, :, 0]
        power, mr = c.profile.at(runs.t_s)
        df["power_request_pct"], df["mr_request"] = power, mr
        frames.append(df)
    fleet = pd.concat(frames).sort_values(["t_s", "engine"], kind="stable")
    fleet.to_csv(tmp_path / "hour.csv", index=False, float_format="%.17g")
    ev = _replay(
        tmp_path, "hour", "--replay", str(tmp_path / "hour.csv"), "--id", "engine",
        "--schedule", "power_request_pct,mr_request", "--detector", str(det),
        "--heartbeat", "60",
    )  # fmt: skip
    ends = [e for e in ev if e["event"] == "end"]
    assert len(ends) == 200
    assert sum(e["samples"] for e in ends) == 200 * 450
    hours = 200 * 450 * 0.04 / 3600.0
    count = sum(e["alarms"] for e in ends)
    est = garwood_rate(count, hours)
    assert est.lo <= 20.0 <= est.hi, (count, est)


def test_the_ssme_chain_refuses_what_it_cannot_run(
    paper_tests: dict[str, Any], capsys: Any, tmp_path: Path
) -> None:
    from ssme_detect.core.errors import ConfigError, DataError
    from ssme_detect.detect import GLR
    from ssme_detect.ssme.diagnoser_training import default_diagnoser
    from ssme_detect.ssme.monitor import ssme_chain
    from ssme_detect.workflow import PlantDetector

    diag = default_diagnoser()
    with pytest.raises(ConfigError, match="give the request's columns"):
        ssme_chain(diag)
    other = PlantDetector(GLR(np.eye(4), 50.0), "glr", "model", "0123456789abcdef", {})
    with pytest.raises(DataError, match="calibrated for another linked model"):
        ssme_chain(diag, detector=other, schedule=("power_request_pct", "mr_request"))
    path = str(paper_tests["files"][0])
    assert main(["monitor", "--replay", path, "--quiet"]) == 2
    assert "needs the request: --schedule" in capsys.readouterr().err
    assert main(["monitor", "--replay", path, "--schedule", "power_request_pct", "-q"]) == 2
    assert "--schedule must name two columns" in capsys.readouterr().err
    out = tmp_path / "ev.jsonl"
    argv = ["monitor", "--replay", path, "--schedule", "power_pct,mr_cmd", "--events", str(out)]
    assert main([*argv, "-q"]) == 0  # columns the file lacks: one malformed header, no crash
    bad, rest = [e for e in _events(out) if e["event"] == "malformed"]
    assert "lacks the columns ['power_pct', 'mr_cmd']" in bad["reason"]
    assert rest["lines"] == 450  # the rows after it: counted once, not one event each
