"""Tests of the ``ssme-detect`` command line, run in-process through ``cli.main``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from ssme_detect import __version__
from ssme_detect.cli import main
from ssme_detect.engine import FAULT_MODES, simulate

RUN_COLUMNS = (
    "t_s",
    "opov_cmd_deg",
    "fpov_cmd_deg",
    "opov_pos_deg",
    "fpov_pos_deg",
    "pc_psia",
    "mr",
    "s_hpft_rpm",
    "s_hpot_rpm",
)


def _strict_json(path: Path) -> Any:
    def refuse(name: str) -> None:
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def _ok(argv: list[str]) -> None:
    assert main(argv) == 0


# --------------------------------------------------------------------------------------
# steady
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def steady_json(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    path = tmp_path_factory.mktemp("steady") / "steady.json"
    _ok(["steady", "--power", "104.5", "--mr", "6.03", "--json", str(path)])
    return _strict_json(path)  # type: ignore[no-any-return]


def test_steady_keys(steady_json: dict[str, Any]) -> None:
    keys = (
        "pc_psia",
        "mr",
        "s_hpft_rpm",
        "s_hpot_rpm",
        "p_fpb_psia",
        "p_opb_psia",
        "t_fpb_k",
        "t_opb_k",
        "flow_total_lbs",
        "opov_deg",
        "fpov_deg",
    )
    for k in keys:
        assert isinstance(steady_json[k], float), k
    prov = steady_json["provenance"]
    assert {"version", "command", "seed", "config_hash"} <= set(prov)
    assert prov["version"] == __version__
    assert prov["config"] == {"command": "steady", "power": 104.5, "mr": 6.03}


def _f_to_k(f: float) -> float:
    return (f - 32.0) * 5.0 / 9.0 + 273.15


# Source: /work/shared/reference/ssme-public-figures.md, engine at 104.5% RPL, MR 6.03
# (SSME Orientation, Block IIA): Pc 2,865-2,871 psia (2870 taken), HPFTP 34,360 rpm,
# HPOTP 22,220 rpm, FPB 4,793 psia, OPB 4,812 psia, total flow 1,085 lb/s; preburner
# temperatures 1,310 F (983 K) and 871 F (739 K).
TARGETS_5PCT = {
    "pc_psia": 2870.0,
    "s_hpft_rpm": 34360.0,
    "s_hpot_rpm": 22220.0,
    "p_fpb_psia": 4793.0,
    "p_opb_psia": 4812.0,
    "flow_total_lbs": 1085.0,
}
TARGETS_10PCT = {"t_fpb_k": _f_to_k(1310.0), "t_opb_k": _f_to_k(871.0)}


@pytest.mark.parametrize("key", sorted(TARGETS_5PCT))
def test_steady_matches_published_figures(steady_json: dict[str, Any], key: str) -> None:
    assert steady_json[key] == pytest.approx(TARGETS_5PCT[key], rel=0.05)


@pytest.mark.parametrize("key", sorted(TARGETS_10PCT))
def test_steady_preburner_temperatures(steady_json: dict[str, Any], key: str) -> None:
    assert steady_json[key] == pytest.approx(TARGETS_10PCT[key], rel=0.10)


def test_steady_holds_the_request(steady_json: dict[str, Any]) -> None:
    # the trim solves Pc = 104.5% RPL and MR = 6.03 (RPL: 2870/1.045 psia)
    assert steady_json["mr"] == pytest.approx(6.03, rel=1e-6)
    assert steady_json["pc_psia"] == pytest.approx(2870.0, rel=1e-6)


# --------------------------------------------------------------------------------------
# simulate
# --------------------------------------------------------------------------------------


def test_simulate_paper_with_fault(tmp_path: Path) -> None:
    out, js = tmp_path / "run.csv", tmp_path / "run.json"
    _ok(
        [
            "simulate",
            "--profile",
            "paper",
            "--fault",
            "opov-stuck:47.5",
            "--out",
            str(out),
            "--json",
            str(js),
        ]
    )
    df = pd.read_csv(out)
    assert len(df) == 200
    assert df.columns[0] == "t_s"
    assert set(RUN_COLUMNS) <= set(df.columns)
    np.testing.assert_allclose(df["t_s"].to_numpy(), np.arange(200) * 0.04, rtol=0, atol=1e-12)
    assert df["t_s"].iloc[-1] == pytest.approx(7.96)
    assert df["opov_pos_deg"].max() <= 47.5 + 1e-6  # the fault acted (values are noisy, pos not)
    res = _strict_json(js)
    assert res["n_samples"] == 200
    assert res["meta"]["faults"][0]["spec"] == "opov-stuck:47.5"
    # the paper profile ramps from 100% to 109% over 1-2.5 s: the OPOV command crosses
    # 47.5 deg during the ramp
    assert 1.0 < res["meta"]["faults"][0]["bind_s"] < 2.5
    assert res["out"] == str(out)
    assert res["provenance"]["seed"] == 0
    assert res["provenance"]["config"]["faults"] == ["opov-stuck:47.5"]


def test_simulate_steady_profile(tmp_path: Path) -> None:
    out = tmp_path / "s.csv"
    args = ["--profile", "steady", "--power", "90", "--mr", "6", "--duration", "2"]
    _ok(["simulate", *args, "--noise", "none", "--out", str(out)])
    df = pd.read_csv(out)
    assert len(df) == 50
    assert df["t_s"].iloc[-1] == pytest.approx(1.96)
    # noise-free and steady: Pc at 90% of rated (2870/1.045 psia at 100%), MR 6; the run
    # starts from the trim point and the controller's replayed commands hold it to
    # about 0.1%
    pc_rpl = 2870.0 / 1.045
    np.testing.assert_allclose(df["pc_psia"], 0.9 * pc_rpl, rtol=2e-3)
    np.testing.assert_allclose(df["mr"], 6.0, rtol=2e-3)


def test_simulate_noise_none_and_seed(tmp_path: Path) -> None:
    a, b, c, d = (tmp_path / f"{n}.csv" for n in "abcd")
    _ok(["simulate", "--noise", "none", "--out", str(a)])
    _ok(["simulate", "--seed", "5", "--out", str(b)])
    _ok(["simulate", "--seed", "5", "--out", str(c)])
    _ok(["simulate", "--seed", "6", "--out", str(d)])
    ref = simulate("paper", [], noise="none")
    dfa = pd.read_csv(a)
    np.testing.assert_allclose(dfa[list(ref.columns)].to_numpy(), ref.truth, rtol=5e-9, atol=0)
    assert b.read_text() == c.read_text()
    assert b.read_text() != d.read_text()
    dfb, dfd = pd.read_csv(b), pd.read_csv(d)
    assert not np.allclose(dfb["pc_psia"], dfd["pc_psia"])
    # the noise rides on the same truth: commands are not noisy
    np.testing.assert_array_equal(dfb["opov_cmd_deg"], dfd["opov_cmd_deg"])


def test_simulate_repeated_fault(tmp_path: Path) -> None:
    js = tmp_path / "r.json"
    _ok(
        [
            "simulate",
            "--fault",
            "opov-stuck:47.5",
            "--fault",
            "sensor-bias:pc_psia:15@2",
            "--noise",
            "none",
            "--json",
            str(js),
        ]
    )
    faults = _strict_json(js)["meta"]["faults"]
    assert [f["spec"] for f in faults] == ["opov-stuck:47.5", "sensor-bias:pc_psia:15@2"]
    assert faults[1]["onset_s"] == 2.0


def test_simulate_inputs_replay(tmp_path: Path) -> None:
    # the nominal paper-profile commands and CCV demand at every 0.02 s tick, replayed open
    # loop from a file, reproduce the replay-mode run exactly
    from ssme_detect.engine import nominal_demands, paper_profile
    from ssme_detect.engine.model import default_engine

    ticks = simulate("paper", [], noise="none", dt=0.02)
    dem = nominal_demands(default_engine(), paper_profile(), 0.02, len(ticks.t_s))
    cmds, no_ccv = tmp_path / "cmds.csv", tmp_path / "no_ccv.csv"
    table = pd.DataFrame(
        {
            "t_s": ticks.t_s,
            "opov_cmd_deg": ticks["opov_cmd_deg"],
            "fpov_cmd_deg": ticks["fpov_cmd_deg"],
            "ccv_cmd_frac": dem[:, 2],
        }
    )
    np.testing.assert_array_equal(table["opov_cmd_deg"], dem[:, 0])
    table.to_csv(cmds, index=False, float_format="%.17g")
    table.drop(columns="ccv_cmd_frac").to_csv(no_ccv, index=False, float_format="%.17g")
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    js = tmp_path / "a.json"
    _ok(["simulate", "--inputs", str(cmds), "--noise", "none", "--out", str(a), "--json", str(js)])
    _ok(["simulate", "--profile", "paper", "--noise", "none", "--out", str(b)])
    _ok(["simulate", "--inputs", str(no_ccv), "--noise", "none", "--out", str(c)])
    dfa, dfb, dfc = pd.read_csv(a), pd.read_csv(b), pd.read_csv(c)
    assert len(dfa) == 200
    pd.testing.assert_frame_equal(dfa, dfb)
    meta = _strict_json(js)["meta"]
    assert meta["mode"] == "open"
    assert meta["profile"] == "cmds.csv"
    # without the demand the CCV follows its schedule on the engine's own Pc, which lags
    # the requested power in the throttle transient: the same valves, another CCV
    np.testing.assert_array_equal(dfc["opov_pos_deg"], dfa["opov_pos_deg"])
    assert not np.array_equal(dfc["ccv_pos_frac"], dfa["ccv_pos_frac"])


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["simulate", "--fault", "nonsense:1"], "nonsense"),
        (["simulate", "--fault", "opov-stuck:95"], "95"),
        (["simulate", "--dt", "0.03"], "dt"),
        (["simulate", "--duration", "-1"], "duration"),
        (
            ["simulate", "--profile", "steady", "--power", "90", "--mr", "6", "--duration", "-1"],
            "duration",
        ),
        (["simulate", "--noise", "loud"], "loud"),
        (["simulate", "--profile", "moon"], "moon"),
        (["steady", "--power", "150"], "150"),
        (["simulate", "--profile", "steady", "--power", "150", "--mr", "6"], "150"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    outs = ["--json", str(tmp_path / "r.json")]
    if argv[0] == "simulate":
        outs += ["--out", str(tmp_path / "r.csv")]
    capsys.readouterr()
    assert main([*argv, *outs]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert err.endswith("\n")
    assert err.count("\n") == 1, repr(err)
    assert needle in err
    assert list(tmp_path.iterdir()) == []


def test_malformed_inputs_csv_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "in" / "bad.csv"
    bad.parent.mkdir()
    bad.write_text("t_s,opov_cmd_deg,fpov_cmd_deg\n0,47,56\n0.04,47,56,1,2\n")
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    capsys.readouterr()
    rc = main(
        [
            "simulate",
            "--inputs",
            str(bad),
            "--out",
            str(out_dir / "r.csv"),
            "--json",
            str(out_dir / "r.json"),
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert "bad.csv" in err
    # one line: the message must not carry the CSV parser's own line breaks
    assert err.endswith("\n")
    assert err.count("\n") == 1, repr(err)
    assert list(out_dir.iterdir()) == []


def test_usage_error_exits_2_without_traceback(capsys: pytest.CaptureFixture[str]) -> None:
    # a value of the wrong type is a click usage error: status 2 and a message naming the
    # option and what it expects, not a raise (typer's message does not echo the value)
    assert main(["steady", "--power", "abc"]) == 2
    err = capsys.readouterr().err
    assert "--power" in err
    assert "number" in err
    assert "Traceback" not in err


# --------------------------------------------------------------------------------------
# faults, step-response, --version
# --------------------------------------------------------------------------------------


def test_faults_lists_every_mode(tmp_path: Path) -> None:
    js = tmp_path / "f.json"
    _ok(["faults", "--json", str(js)])
    res = _strict_json(js)
    rows = {r["mode"]: r for r in res["modes"]}
    assert set(rows) == set(FAULT_MODES)
    assert rows["opov-stuck"]["args"] == [{"name": "severity", "unit": "deg", "min": 0, "max": 90}]
    assert rows["sensor-bias"]["sensor"] is True
    assert rows["opov-stuck"]["usage"] == FAULT_MODES["opov-stuck"].usage
    assert "provenance" in res


def test_step_response(tmp_path: Path) -> None:
    js = tmp_path / "sr.json"
    _ok(["step-response", "--json", str(js)])
    res = _strict_json(js)
    tcs = res["time_constants_s"]
    assert len(tcs) > 0
    assert all(t is not None and t > 0 for t in tcs)
    opov, fpov = res["steps"]["opov"]["gain_per_deg"], res["steps"]["fpov"]["gain_per_deg"]
    # opening the OPOV drives the oxidizer preburner harder: more Pc, faster HPOTP
    assert opov["pc_psia"] > 0
    assert opov["s_hpot_rpm"] > 0
    # opening the FPOV drives the fuel preburner harder: faster HPFTP, more fuel, lower MR
    assert fpov["s_hpft_rpm"] > 0
    assert fpov["mr"] < 0
    # issue 19: the FPOV's effect on the HPOT speed dips and settles: no time constant
    f = res["steps"]["fpov"]
    assert f["monotone"]["s_hpot_rpm"] is False
    assert f["t63_s"]["s_hpot_rpm"] is None
    assert f["peak"]["s_hpot_rpm"] < 0
    assert res["provenance"]["config"]["command"] == "step-response"


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == __version__


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--out", "model.json"], "ending in .sdm"),
        (["--out", "model.sdm", "--indices", "0,1,1,1"], "--indices must be integers >= 1"),
        (["--out", "model.sdm", "--indices", "one"], "--indices must be 'auto'"),
        (["--out", "model.sdm", "--json", "missing-dir/out.json"], "does not exist"),
        (["--out", "model.sdm", "--figures", "model.sdm"], "are the same path"),
    ],
)
def test_identify_refuses_bad_arguments_before_any_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    args: list[str],
    match: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["identify", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert match in err
    assert list(tmp_path.iterdir()) == []


def test_cache_dir_falls_back_when_home_is_unusable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ssme_detect import cache

    monkeypatch.delenv("SSME_DETECT_CACHE", raising=False)
    monkeypatch.setattr(
        cache.Path, "home", classmethod(lambda cls: (_ for _ in ()).throw(RuntimeError("no home")))
    )
    monkeypatch.setattr(cache.tempfile, "gettempdir", lambda: str(tmp_path))
    assert cache.cache_dir() == tmp_path / "ssme-detect-cache"
    monkeypatch.setenv("SSME_DETECT_CACHE", str(tmp_path / "mine"))
    assert cache.cache_dir() == tmp_path / "mine"


@pytest.mark.slow
def test_diagnosis_command_writes_its_measurements(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a small draw and small networks (the defaults take minutes; the networks' training
    # is most of it): the numbers are checked in tests/ssme/test_diagnoser_training.py;
    # here the command, its JSON and its table
    import functools

    from ssme_detect.ssme import diagnoser_training

    small = functools.partial(
        diagnoser_training.DiagnoserSettings,
        n_nominal=100,
        diagnoser={"epochs": 150, "n_members": 2},
    )
    monkeypatch.setattr(diagnoser_training, "DiagnoserSettings", small)
    out = tmp_path / "diag.json"
    argv = ["diagnosis", "--n-train", "20", "--n-calibration", "20", "--n-test", "5",
            "--n-grid", "2", "--json", str(out)]  # fmt: skip
    _ok(argv)
    doc = _strict_json(out)
    assert {"grid", "random", "withheld", "none", "baseline", "training"} <= set(doc)
    assert [g["profile"] for g in doc["grid"]] == ["corner-sweep-a", "corner-sweep-b"]
    # the coverage is a share of the severity windows: k of n for a whole k
    cov, n = doc["random"]["interval_coverage"], doc["random"]["interval_windows"]
    assert n > 0
    assert cov * n == pytest.approx(round(cov * n), abs=1e-9)
    assert doc["withheld"]["mode"] == "sensor-bias:pc_psia"
    assert doc["provenance"]["config"]["n_train"] == 20
