"""Outputs never destroy inputs, are checked before any work, and appear all or none.

Issue 16, items 2, 3 and 5: an output equal to an input was overwritten (``gap --json``
onto a real-data CSV, ``simulate --out`` onto its own ``--inputs``, ``--json`` onto
``--out``); a saved model was two files replaced one after the other, so an interrupt
between them left the previous model unloadable; output paths in a read-only folder, on a
folder, empty, or a file where a folder is wanted gave tracebacks, and ``identify`` found
out only after minutes of work; ``simulate --out a --json bad/dir`` left ``a`` behind.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ssme_detect.cli import main
from ssme_detect.core.errors import ConfigError
from ssme_detect.core.fileio import atomic_write, ensure_folder, write_json
from ssme_detect.core.outputs import OutputPlan


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}  # fmt: skip


def _in_plan(plan: OutputPlan, body: Callable[[], None]) -> None:
    with plan:
        body()


def _error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.startswith("error: "), err
    assert err.count("\n") == 1, err  # one line, no traceback
    return err


# -- the plan -----------------------------------------------------------------------------
def test_nothing_appears_until_the_plan_commits(tmp_path: Path) -> None:
    (tmp_path / "old.json").write_text('{"old": true}')
    with OutputPlan(files={"--json": tmp_path / "old.json"}, folders={"--report": tmp_path / "r"}):
        write_json(tmp_path / "old.json", {"new": True})
        ensure_folder(tmp_path / "r" / "sub")
        atomic_write(tmp_path / "r" / "sub" / "a.txt", lambda fh: fh.write("a"))
        assert (tmp_path / "old.json").read_text() == '{"old": true}'
        assert not (tmp_path / "r").exists()
    assert '"new": true' in (tmp_path / "old.json").read_text()
    assert (tmp_path / "r" / "sub" / "a.txt").read_text() == "a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json", "r"]  # no staging left


def test_a_failure_leaves_every_earlier_version_and_no_new_file(tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_text("earlier")
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "gap.md").write_text("earlier report")
    before = _snapshot(tmp_path)
    plan = OutputPlan(
        files={"--out": tmp_path / "a.csv", "--json": tmp_path / "new.json"},
        folders={"--report": tmp_path / "rep"},
    )

    def work() -> None:
        atomic_write(tmp_path / "a.csv", lambda fh: fh.write("half"))
        atomic_write(tmp_path / "rep" / "gap.md", lambda fh: fh.write("new report"))
        write_json(tmp_path / "new.json", {"x": 1})
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        _in_plan(plan, work)
    assert _snapshot(tmp_path) == before
    assert sorted(os.listdir(tmp_path / "rep")) == ["gap.md"]


def test_interrupting_the_work_leaves_nothing(tmp_path: Path) -> None:
    def work() -> None:
        write_json(tmp_path / "x.json", {"x": 1})
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _in_plan(OutputPlan(files={"--json": tmp_path / "x.json"}), work)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_move_rolls_back_the_moves_before_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "b.txt").write_text("old b")
    before = _snapshot(tmp_path)
    real_replace = os.replace
    calls = []

    def failing_replace(src, dst):  # type: ignore[no-untyped-def]
        calls.append(dst)
        if len(calls) == 2:  # the second output's move fails
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    plan = OutputPlan(files={"--a": tmp_path / "a.txt", "--b": tmp_path / "b.txt"})

    def work() -> None:
        atomic_write(tmp_path / "a.txt", lambda fh: fh.write("new a"))
        atomic_write(tmp_path / "b.txt", lambda fh: fh.write("new b"))
        monkeypatch.setattr(os, "replace", failing_replace)  # for the commit's moves

    with pytest.raises(OSError, match="No space"):
        _in_plan(plan, work)
    monkeypatch.setattr(os, "replace", real_replace)
    assert _snapshot(tmp_path) == before  # a.txt, already moved, is restored


@pytest.mark.parametrize(
    ("files", "folders", "inputs", "match"),
    [
        ({"--json": "in.csv"}, {}, {"--real": "in.csv"}, "is also the input --real"),
        ({"--json": "data/x.json"}, {}, {"--real": "data"}, "inside the input folder --real"),
        ({}, {"--report": "data/rep"}, {"--real": "data"}, "inside the input folder --real"),
        ({"--json": "o.csv", "--out": "o.csv"}, {}, {}, "--json and --out are the same path"),
        ({"--json": "data"}, {}, {}, "is a folder; expected a file name"),
        ({"--json": "nowhere/x.json"}, {}, {}, "the folder 'nowhere' of"),
        ({"--json": "in.csv/x.json"}, {}, {}, "in.csv' is a file, so"),
        ({}, {"--report": "in.csv"}, {}, "is a file; expected a folder"),
        ({}, {"--report": "in.csv/sub"}, {}, "is a file, so the folder"),
        ({"--json": ""}, {}, {}, "must be a non-empty file path"),
        ({"--json": "/dev/null"}, {}, {}, "is not a regular file"),
    ],
)
def test_bad_outputs_are_refused_before_any_work(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    files,
    folders,
    inputs,
    match,  # type: ignore[no-untyped-def]
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "in.csv").write_text("t_s\n0\n")
    (tmp_path / "data").mkdir()
    before = _snapshot(tmp_path)
    with pytest.raises(ConfigError, match=match):
        OutputPlan(files=files, folders=folders, inputs=inputs).check()
    assert _snapshot(tmp_path) == before


def test_a_hard_link_to_an_input_is_the_input(tmp_path: Path) -> None:
    (tmp_path / "in.csv").write_text("x")
    os.link(tmp_path / "in.csv", tmp_path / "alias.csv")
    with pytest.raises(ConfigError, match="is also the input"):
        OutputPlan(files={"--json": tmp_path / "alias.csv"},
                   inputs={"--real": tmp_path / "in.csv"}).check()  # fmt: skip


def test_an_unwritable_folder_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # as root every folder is writable, so the refusal is driven through the probe that
    # the plan makes (mkstemp in the folder); chmod is used as well where it binds
    import tempfile

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):  # root: make the probe fail as the kernel would
            real = tempfile.mkstemp

            def refuse(*a, dir=None, **k):  # type: ignore[no-untyped-def]
                if dir is not None and Path(dir) == ro:
                    raise PermissionError(13, "Permission denied")
                return real(*a, dir=dir, **k)

            monkeypatch.setattr(tempfile, "mkstemp", refuse)
        with pytest.raises(
            ConfigError, match=r"cannot write in the folder .* \(Permission denied\)"
        ):
            OutputPlan(files={"--json": ro / "x.json"}).check()
    finally:
        ro.chmod(0o755)


# -- the commands -------------------------------------------------------------------------
def test_simulate_never_overwrites_its_inputs_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    inputs = tmp_path / "cmds.csv"
    t = np.arange(50) * 0.04
    inputs.write_text("t_s,opov_cmd_deg,fpov_cmd_deg\n"
                      + "".join(f"{x:.2f},60,70\n" for x in t))  # fmt: skip
    before = inputs.read_bytes()
    assert main(["simulate", "--inputs", str(inputs), "--out", str(inputs)]) == 2
    assert "is also the input --inputs" in _error(capsys)
    assert inputs.read_bytes() == before


def test_json_onto_the_out_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "run.csv"
    assert main(["simulate", "--out", str(f), "--json", str(f)]) == 2
    assert "--out and --json are the same path" in _error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_simulate_with_a_bad_json_folder_leaves_no_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # issue 16: `simulate --out a --json bad/dir` left `a` behind
    assert main(["simulate", "--out", str(tmp_path / "a.csv"),
                 "--json", str(tmp_path / "bad" / "x.json")]) == 2  # fmt: skip
    assert "does not exist" in _error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_gap_json_onto_the_real_data_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    real = tmp_path / "real.csv"
    real.write_text(
        "t_s,opov_cmd_deg,fpov_cmd_deg,pc_psia,mr,s_hpft_rpm,s_hpot_rpm\n0,1,2,3,4,5,6\n"
    )
    before = real.read_bytes()
    assert main(["gap", "--real", str(real), "--sim", str(real), "--json", str(real)]) == 2
    assert "is also the input --real" in _error(capsys)
    assert real.read_bytes() == before


def test_identify_finds_it_cannot_write_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import ssme_detect.ssme.identification as ident

    def no_work(*a, **k):  # type: ignore[no-untyped-def]
        raise AssertionError("identification started before the outputs were checked")

    monkeypatch.setattr(ident, "identify_ssme", no_work)
    (tmp_path / "f").write_text("a file")
    for argv, match in [
        (["--out", str(tmp_path)], "is a folder; expected a file name"),
        (["--out", str(tmp_path / "m.sdm"), "--figures", str(tmp_path / "f")], "is a file"),
        (["--out", str(tmp_path / "m.sdm"), "--json", str(tmp_path / "f" / "x.json")],
         "is a file, so"),
    ]:  # fmt: skip
        assert main(["identify", *argv]) == 2
        assert match in _error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]


def test_a_saved_model_is_replaced_in_one_step(
    tmp_path: Path,
    linked_model,
    monkeypatch: pytest.MonkeyPatch,  # type: ignore[no-untyped-def]
) -> None:
    # issue 16: an interrupt between the JSON and the arrays left the old model unloadable.
    # A model is one file now, moved into place by one os.replace: interrupt the writing
    # at any point and the earlier model loads unchanged.
    from ssme_detect.ident.linked import LinkedModel

    f = linked_model.save(tmp_path / "m.sdm")
    before = f.read_bytes()

    def interrupted(fh):  # type: ignore[no-untyped-def]
        fh.write(b"SSMEDETECT-ARTEFACT/1 half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(f, interrupted, binary=True)
    assert f.read_bytes() == before
    LinkedModel.load(f)
    assert [p.name for p in tmp_path.iterdir()] == ["m.sdm"]


def test_a_file_where_the_command_makes_a_subfolder_is_refused_first(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import ssme_detect.engine as engine

    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "reproduce").write_text("a file, not the figures' folder")
    before = _snapshot(tmp_path)

    def no_work(*a, **k):  # type: ignore[no-untyped-def]
        raise AssertionError("the demo started before its outputs were checked")

    monkeypatch.setattr(engine, "simulate_batch", no_work)
    assert main(["demo", "--out", str(tmp_path / "d")]) == 2
    assert "--out (its reproduce/ folder)" in _error(capsys)
    assert _snapshot(tmp_path) == before


def test_a_blocked_path_inside_a_folder_output_stops_the_write(tmp_path: Path) -> None:
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "sub").write_text("in the way")
    before = _snapshot(tmp_path)

    def work() -> None:
        atomic_write(tmp_path / "rep" / "ok.md", lambda fh: fh.write("x"))
        atomic_write(tmp_path / "rep" / "sub" / "fig.png", lambda fh: fh.write("x"))

    with pytest.raises(ConfigError, match=r"--report: .*sub' is a file where the command"):
        _in_plan(OutputPlan(folders={"--report": tmp_path / "rep"}), work)
    assert _snapshot(tmp_path) == before
    assert sorted(os.listdir(tmp_path / "rep")) == ["sub"]


def test_a_rollback_removes_the_folders_made_for_the_outputs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_replace = os.replace

    def failing(src, dst):  # type: ignore[no-untyped-def]
        raise OSError(28, "No space left on device")

    plan = OutputPlan(files={"--json": tmp_path / "x.json"},
                      folders={"--report": tmp_path / "a" / "b" / "c"})  # fmt: skip

    def work() -> None:
        write_json(tmp_path / "x.json", {"x": 1})
        atomic_write(tmp_path / "a" / "b" / "c" / "gap.md", lambda fh: fh.write("x"))
        monkeypatch.setattr(os, "replace", failing)

    with pytest.raises(OSError, match="No space"):
        _in_plan(plan, work)
    monkeypatch.setattr(os, "replace", real_replace)
    assert list(tmp_path.iterdir()) == []  # no a/, no a/b/, no staging


def test_a_read_only_file_inside_a_folder_output_is_not_replaced(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "out").mkdir()
    f = tmp_path / "out" / "demo.json"
    f.write_text("keep")
    real_access = os.access
    monkeypatch.setattr(
        os, "access", lambda p, mode: False if Path(p) == f else real_access(p, mode)
    )
    with pytest.raises(ConfigError, match="is read-only; it is not replaced"):
        OutputPlan(files={"--json": f}, folders={"--out": tmp_path / "out"}).check()


def test_ctrl_c_during_the_commit_waits_for_it_and_cleans_up(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import signal

    from ssme_detect.core.outputs import committed_outputs

    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "old.md").write_text("old")
    (tmp_path / "x.json").write_text("old")
    real_replace = os.replace

    def interrupted_replace(src, dst):  # type: ignore[no-untyped-def]
        os.kill(os.getpid(), signal.SIGINT)  # held off until the moves are done
        return real_replace(src, dst)

    plan = OutputPlan(files={"--json": tmp_path / "x.json"}, folders={"--report": tmp_path / "rep"})

    def work() -> None:
        write_json(tmp_path / "x.json", {"new": 1})
        atomic_write(tmp_path / "rep" / "old.md", lambda fh: fh.write("new"))
        monkeypatch.setattr(os, "replace", interrupted_replace)

    committed_outputs(reset=True)
    # Python's own SIGINT handler, as in a terminal (a run launched in the background of a
    # script inherits SIGINT ignored)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            _in_plan(plan, work)
    finally:
        signal.signal(signal.SIGINT, previous)
    monkeypatch.setattr(os, "replace", real_replace)
    assert '"new": 1' in (tmp_path / "x.json").read_text()
    assert (tmp_path / "rep" / "old.md").read_text() == "new"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["old.md", "rep", "x.json"]  # tidy
    assert sorted(committed_outputs()) == sorted([str(tmp_path / "rep"), str(tmp_path / "x.json")])


def test_the_shipped_models_are_inputs_of_every_command(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from ssme_detect.core.cache import SHIPPED

    target = sorted(SHIPPED.glob("diagnoser-*.sdm"))[0]
    before, touched = target.read_bytes(), SHIPPED.stat().st_mtime_ns
    assert main(["faults", "--json", str(target)]) == 2
    assert "the package's shipped models" in _error(capsys)
    assert target.read_bytes() == before
    assert SHIPPED.stat().st_mtime_ns == touched  # refused before any probe file was made


def test_diagnose_finds_it_cannot_write_before_any_training(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import ssme_detect.ssme.diagnoser_training as mod

    def no_work(*a, **k):  # type: ignore[no-untyped-def]
        raise AssertionError("the diagnoser was loaded or trained before the check")

    monkeypatch.setattr(mod, "default_diagnoser", no_work)
    assert main(["diagnose", "--json", str(tmp_path / "nowhere" / "d.json")]) == 2
    assert "does not exist" in _error(capsys)
    assert list(tmp_path.iterdir()) == []
