"""Every bad input refused up front, by name, with the package's own error (issue 16, 6-8).

From the command line: one ``error:`` line naming the option as typed, the value and what
was expected, exit status 2, no traceback, no file written. From Python: the package's
typed errors (``ConfigError`` for settings, ``DataError`` for data), never numpy's,
torch's or scipy's, and nothing silently accepted.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ssme_detect import Scenario, simulate, simulate_batch
from ssme_detect.cli import main
from ssme_detect.core.errors import ConfigError, DataError, FaultSpecError, describe
from ssme_detect.core.intake import read_runs
from ssme_detect.detect import CUSUM, GLR, GaussianShift, NPThreshold

INPUTS = ("opov_cmd_deg", "fpov_cmd_deg")
OUTPUTS = ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")


def _one_error(capsys: pytest.CaptureFixture[str], *parts: str) -> None:
    err = capsys.readouterr().err
    assert err.startswith("error: "), err
    assert err.count("\n") == 1, err  # one line
    assert "Traceback" not in err
    for p in parts:
        assert p in err, (p, err)


# -- the command line ---------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "parts"),
    [
        (["simulate", "--seed", "-1"], ["'--seed'", "(got '-1')"]),
        (["simulate", "--seed", "x"], ["'--seed'", "valid integer"]),
        (["steady", "--power", "150"], ["'--power'", "(got '150')"]),
        (["simulate", "--profile", "steady"], ["--profile steady needs --power and --mr"]),
        (["simulate", "--profile", "moon"], ["--profile must be one of", "'moon'"]),
        (["simulate", "--noise", "loud"], ["--noise must be one of", "'loud'"]),
        (["simulate", "--fault", "opov-stuck:45@100"],
         ["--fault 'opov-stuck:45@100'", "onset 100 s is outside the run (0 to 8 s)"]),
        (["simulate", "--fault", "opov-sticky:45"], ["--fault 'opov-sticky:45'", "must be one of"]),
        (["simulate", "--duration", "1e8"], ["--duration 1e+08 s at --dt 0.04 s",
                                             "more than the budget"]),
        (["simulate", "--duration", "-3"], ["--duration must be > 0; got -3"]),
        (["simulate", "--dt", "0.03"], ["--dt must divide --duration: --duration 8 s is 266.667"]),
        (["diagnose", "--fault", "opov-stuck:45@30"], ["--fault 'opov-stuck:45@30'",
                                                       "outside the run"]),
        (["diagnose", "--profile", "paper"], ["--profile must be one of"]),
        (["gap-trials", "--jobs", "0"], ["--jobs must be -1 (every core)"]),
        (["benchmark", "--scheduler", "udp://x"], ["--scheduler must be 'local:N'"]),
        (["inspect", "nothing.sdm"], ["'nothing.sdm' does not exist"]),
    ],
)  # fmt: skip
def test_bad_options_get_one_line_naming_them(
    argv: list[str], parts: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--json", "out.json"]) == 2
    _one_error(capsys, *parts)
    assert list(tmp_path.iterdir()) == []


def test_a_tiny_dt_on_replayed_commands_is_refused_before_allocating(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cmds = tmp_path / "cmds.csv"
    cmds.write_text("t_s,opov_cmd_deg,fpov_cmd_deg\n0,60,70\n1,60,70\n2,60,70\n")
    t0 = time.perf_counter()
    assert main(["simulate", "--inputs", str(cmds), "--duration", "2000", "--dt", "1e-7"]) == 2
    _one_error(capsys, "--duration 2000 s at --dt 1e-07 s", "more than the budget")
    assert time.perf_counter() - t0 < 30  # refused, not attempted


def test_the_memory_budget_is_the_environment_s_when_set(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("SSME_DETECT_MEMORY_BUDGET", "1MiB")
    assert main(["simulate", "--duration", "80"]) == 2  # 2,000 samples, ~2 MiB
    _one_error(capsys, "more than the budget of 1 MiB")
    monkeypatch.setenv("SSME_DETECT_MEMORY_BUDGET", "lots")
    assert main(["simulate"]) == 2
    _one_error(capsys, "SSME_DETECT_MEMORY_BUDGET must be a size such as 8GiB")


def test_an_unreachable_scheduler_is_one_line_and_fast(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import socket

    pytest.importorskip("distributed")
    import ssme_detect.bench.benchmark as bench
    import ssme_detect.bench.scheduling as scheduling

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(scheduling, "CONNECT_TIMEOUT_S", 2.0)

    def no_model() -> None:
        raise AssertionError("the linked model was loaded before the scheduler answered")

    monkeypatch.setattr(bench, "default_linked_model", no_model)
    t0 = time.perf_counter()
    rc = main(["benchmark", "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet",
               "--json", str(tmp_path / "b.json")])  # fmt: skip
    assert rc == 2
    _one_error(capsys, f"--scheduler 'tcp://127.0.0.1:{port}' did not answer within 2 s")
    assert time.perf_counter() - t0 < 20
    assert list(tmp_path.iterdir()) == []


# -- the Python API -----------------------------------------------------------------------
COV = np.eye(4)
SHIFT = GaussianShift(np.ones(4), COV)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: simulate("paper", 5), FaultSpecError, "faults must be a fault string"),
        (lambda: simulate_batch(["paper"]), ConfigError, r"scenarios\[0\] must be a Scenario"),
        (lambda: simulate_batch(Scenario()), ConfigError, "must be a sequence of Scenario"),
        (lambda: Scenario(seed=-1), ConfigError, "seed must be an integer >= 0; got -1"),
        (lambda: Scenario(seed=1.5), ConfigError, "seed must be an integer >= 0; got 1.5"),
        (lambda: simulate("paper", ["opov-stuck:45@9"]), ConfigError, "outside the run"),
        (lambda: simulate("paper", duration=1e8), ConfigError, "more than the budget"),
        (lambda: CUSUM(SHIFT, 5.0).update("abc"), DataError, "a sample must be a number"),
        (lambda: CUSUM(SHIFT, 5.0).update(np.zeros((2, 2))), DataError, r"shape \(4,\)"),
        (lambda: CUSUM(SHIFT, 5.0).update([1, 2]), DataError, r"shape \(4,\); got \[1, 2\]"),
        (lambda: CUSUM(SHIFT, 5.0).run([["a"] * 4]), DataError, "residuals must hold numbers"),
        (lambda: CUSUM(SHIFT, 5.0).run(np.ones((3, 4)) * 1j), DataError, "must be real"),
        (lambda: CUSUM(SHIFT, "5"), ConfigError, "h must be a real number; got '5'"),
        (lambda: GLR(COV, 5.0, window=10**9), ConfigError, "GLR window=1,000,000,000"),
        (lambda: GLR(COV, 5.0, window=2.5), ConfigError, "window must be an integer"),
        (lambda: GaussianShift(np.array([1j, 0, 0, 0]), COV), ConfigError, "nu must be real"),
        (lambda: GaussianShift(np.ones(4), COV * (1 + 1j)), ConfigError, "cov must be real"),
        (lambda: NPThreshold([[1, 2], [3]], 0.01), ConfigError, "cov must be an array"),
    ],
)
def test_the_api_raises_the_package_s_errors(call, error, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(error, match=match):
        call()


def test_numbers_in_messages_read_as_numbers() -> None:
    # issue 16: messages showed np.float64(0.16) and whole arrays
    assert describe(np.float64(0.16)) == "0.16"
    assert describe(np.arange(10_000)) == "array of shape (10000,) and dtype int64"
    with pytest.raises(ConfigError, match=r"alpha must be strictly inside \(0, 1\); got 2\.0$"):
        NPThreshold(COV, np.float64(2.0))


# -- real data: time units, sizes, columns, lengths, constant signals ----------------------
def _run_csv(path: Path, t: np.ndarray, **overrides: float) -> Path:
    rng = np.random.default_rng(len(t))
    cols = {"t_s": t, "opov_cmd_deg": 60 + rng.normal(0, 1, t.size),
            "fpov_cmd_deg": 70 + rng.normal(0, 1, t.size)}  # fmt: skip
    for o, base in zip(OUTPUTS, (3000.0, 6.0, 3.0e4, 2.5e4), strict=True):
        cols[o] = base * (1 + 0.01 * rng.normal(size=t.size))
    cols.update(overrides)
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


def test_time_in_milliseconds_is_refused_unless_declared(tmp_path: Path) -> None:
    f = _run_csv(tmp_path / "ms.csv", np.arange(200) * 40.0)  # 40 ms steps, written as 40
    with pytest.raises(DataError, match=r"steps by 40 s .* 200 samples into 199,001, .* "
                       r"--time-unit ms"):  # fmt: skip
        read_runs(f, inputs=INPUTS, outputs=OUTPUTS, dt=0.04)
    runs = read_runs(f, inputs=INPUTS, outputs=OUTPUTS, dt=0.04, time_unit="ms")
    assert runs.t_s.size == 200
    np.testing.assert_allclose(runs.dt, 0.04)


def test_a_sparse_time_column_is_refused_before_allocating(tmp_path: Path) -> None:
    t = np.arange(200) * 0.04
    t[-1] = 1e12  # one stray time stamp: a grid of 2.5e13 samples
    f = _run_csv(tmp_path / "sparse.csv", t)
    with pytest.raises(ConfigError, match=r"spans 1e\+12 s, resampled at dt 0\.04 s would need"):
        read_runs(f, inputs=INPUTS, outputs=OUTPUTS, dt=0.04)


def test_a_duplicated_column_is_refused_not_renamed(tmp_path: Path) -> None:
    f = _run_csv(tmp_path / "dup.csv", np.arange(100) * 0.04)
    text = f.read_text().splitlines()
    text[0] = text[0].replace("s_hpot_rpm", "pc_psia")  # pandas would read it as pc_psia.1
    f.write_text("\n".join(text) + "\n")
    with pytest.raises(DataError, match=r"names the columns \['pc_psia'\] more than once"):
        read_runs(f, inputs=INPUTS, outputs=OUTPUTS[:3], dt=0.04)


def test_real_and_simulated_runs_of_different_lengths_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "real").mkdir()
    (tmp_path / "sim").mkdir()
    for i in range(3):
        _run_csv(tmp_path / "real" / f"r{i}.csv", np.arange(300) * 0.04)
        _run_csv(tmp_path / "sim" / f"r{i}.csv", np.arange(300 - 40 * (i == 1)) * 0.04)
    argv = ["gap", "--real", str(tmp_path / "real"), "--sim", str(tmp_path / "sim"), "-q"]
    assert main(argv) == 2
    _one_error(
        capsys,
        "real run 'r1' has 300 samples and its simulated pair 260",
        "at most the 25 samples of the time alignment (1 s)",
    )


def test_constant_signals_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for side in ("real", "sim"):
        (tmp_path / side).mkdir()
        for i in range(3):
            _run_csv(tmp_path / side / f"r{i}.csv", np.arange(300) * 0.04, opov_cmd_deg=60.0,
                     fpov_cmd_deg=70.0)  # fmt: skip
    argv = ["gap", "--real", str(tmp_path / "real"), "--sim", str(tmp_path / "sim"), "-q"]
    assert main(argv) == 2
    _one_error(capsys, "the inputs ['opov_cmd_deg', 'fpov_cmd_deg'] are constant in every run")


def _real_and_sim(
    root: Path, t: np.ndarray, header_edit: tuple[str, str] | None = None
) -> list[str]:
    for side in ("real", "sim"):
        (root / side).mkdir()
        for i in range(3):
            f = _run_csv(root / side / f"r{i}.csv", t)
            if header_edit is not None and side == "real":
                lines = f.read_text().splitlines()
                lines[0] = lines[0].replace(*header_edit)
                f.write_text("\n".join(lines) + "\n")
    return ["gap", "--real", str(root / "real"), "--sim", str(root / "sim"), "-q",
            "--json", str(root / "gap.json")]  # fmt: skip


@pytest.mark.parametrize(
    ("t", "edit", "parts"),
    [
        (np.arange(300) * 40.0, None, ["its time column steps by 40 s", "--time-unit ms"]),
        (np.r_[np.arange(299) * 0.04, 1e12], None, ["spans 1e+12 s", "more than the budget"]),
        (np.arange(300) * 0.04, ("s_hpot_rpm", "mr"), ["names the columns ['mr'] more than once"]),
    ],
)
def test_gap_refuses_bad_real_data_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], t: np.ndarray,
    edit: tuple[str, str] | None, parts: list[str],
) -> None:  # fmt: skip
    # the model's interval given: data that step by 40 s are 40 ms data read as seconds
    argv = [*_real_and_sim(tmp_path, t, edit), "--dt", "0.04"]
    before = {p: p.read_bytes() for p in tmp_path.rglob("*.csv")}
    assert main(argv) == 2
    _one_error(capsys, *parts)
    assert {p: p.read_bytes() for p in tmp_path.rglob("*.csv")} == before
    assert not (tmp_path / "gap.json").exists()


def test_gap_reads_declared_milliseconds(tmp_path: Path) -> None:
    import json

    argv = _real_and_sim(tmp_path, np.arange(300) * 0.04)
    for f in (tmp_path / "real").glob("*.csv"):  # the real files' clock in ms, the model's in s
        df = pd.read_csv(f)
        df["t_s"] = df["t_s"] * 1000.0
        df.to_csv(f, index=False)
    assert main([*argv, "--time-unit", "ms"]) == 0
    intake = json.loads((tmp_path / "gap.json").read_text())["intake"]
    assert [r["samples"] for r in intake] == [300, 300, 300]
    assert all(abs(r["dt_in_s"] - 0.04) < 1e-9 for r in intake)


def test_simulate_refuses_a_duplicated_inputs_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "cmds.csv"
    f.write_text("t_s,opov_cmd_deg,opov_cmd_deg\n0,60,70\n1,60,70\n")
    assert main(["simulate", "--inputs", str(f), "--out", str(tmp_path / "o.csv")]) == 2
    _one_error(capsys, "names the columns ['opov_cmd_deg'] more than once")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmds.csv"]


# -- found in review ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "parts"),
    [
        (["reproduce", "--seed", str(2**32)], ["'--seed'", f"(got '{2**32}')"]),
        (["identify", "--out", "m.safetensors"], ["--out: an artefact is one file now"]),
        (["identify", "--out", "m.JSON"], ["--out: an artefact is one file now"]),
        (["upgrade", "", "new.sdm"], ["OLD: '.' is a folder; give the .json file"]),
        (["upgrade", "old.json", "new.json"], ["NEW: an artefact is one file now"]),
        (["gap", "--real", "r.csv", "--sim", "r.csv", "--region", "foo"],
         ["--region must be one of the --outputs"]),
        (["gap", "--real", "r.csv", "--sim", "r.csv", "--inputs", ","],
         ["--inputs must name at least one column; got ','"]),
        (["gap", "--real", "r.csv", "--sim", "r.csv", "--units", "zz=kPa:psia"],
         ["--units names the column 'zz'"]),
        (["gap", "--real", "r.csv", "--sim", "r.csv", "--units", "t_s=ms:s", "--time-unit", "ms"],
         ["--time-unit or --units t_s=..., not both"]),
        (["gap", "--real", "r.csv", "--model", "linked:missing.sdm"],
         ["--model 'linked:missing.sdm': 'missing.sdm' does not exist"]),
        (["gap", "--real", "r.csv", "--model", "linked:/"],
         ["--model 'linked:/': '/' is not a file"]),
        (["gap", "--real", "r.csv", "--sim", "r.csv", "--outputs", "pc_psia,pc_psia"],
         ["--outputs names ['pc_psia'] more than once"]),
        (["gap", "--real", "r.csv", "--sim", "r.csv", "--units", "pc_psia=foo:psia"],
         ["--units pc_psia=foo:psia: unit 'foo' is not one of"]),
    ],
)  # fmt: skip
def test_more_options_named_as_typed(
    argv: list[str], parts: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    _one_error(capsys, *parts)
    assert list(tmp_path.iterdir()) == []


def test_a_damaged_saved_model_is_named_with_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "bad.sdm").write_bytes(b"SSMEDETECT-ARTEFACT/1 nonsense\n")
    real = _run_csv(tmp_path / "r.csv", np.arange(300) * 0.04)
    assert main(["gap", "--real", str(real), "--model", f"linked:{tmp_path / 'bad.sdm'}",
                 "-q"]) == 2  # fmt: skip
    _one_error(capsys, "--model 'linked:", "header line is damaged")


def test_a_blank_line_or_a_huge_cell_in_a_csv_header(tmp_path: Path) -> None:
    from ssme_detect.core.fileio import check_csv_header

    f = tmp_path / "a.csv"
    f.write_text("\n\nt_s,opov_cmd_deg,fpov_cmd_deg,fpov_cmd_deg\n0,1,2,3\n")
    with pytest.raises(DataError, match=r"names the columns \['fpov_cmd_deg'\] more than once"):
        check_csv_header(f)
    f.write_text("t_s," + "x" * 200_000 + "\n0,1\n")
    with pytest.raises(DataError, match="its header is not readable CSV"):
        check_csv_header(f)


def test_the_detectors_and_the_linked_model_refuse_more_wrong_values(linked_model) -> None:  # type: ignore[no-untyped-def]
    from ssme_detect.detect import SPRT

    with pytest.raises(ConfigError, match="alpha must be a real number; got 'x'"):
        SPRT(GaussianShift(np.ones(2), np.eye(2)), "x", 0.1)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="alpha must be a real number; got None"):
        NPThreshold(np.eye(2), None)  # type: ignore[arg-type]
    with pytest.raises(DataError, match="fault_free must be a number or an array"):
        NPThreshold.from_samples("x", 0.01)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="cov must be a square matrix"):
        GaussianShift(np.zeros(0), np.zeros((0, 0)))
    with pytest.raises(ConfigError, match="threshold must be one finite number > 0"):
        NPThreshold(np.eye(2), 0.01, threshold=np.ones((3, 3)))
    with pytest.raises(ConfigError, match=r"schedule must hold numbers; got \('x', 6\.0\)"):
        linked_model.at("x", 6.0)
    with pytest.raises(ConfigError, match=r"at\(\) takes the 2 schedule values"):
        linked_model.at(100.0)
