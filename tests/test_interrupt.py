"""Ctrl-C at any moment: exit status 130, one line, no partial output, earlier files intact.

Issue 16: an early Ctrl-C showed a KeyboardInterrupt traceback. The command runs in a
child process that is sent SIGINT once it reports that its work has started (its first
progress line), as a terminal's Ctrl-C would.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

# the command as a terminal starts it: a test run launched in the background of a script
# inherits SIGINT ignored (POSIX), and an interpreter started so keeps it ignored, so the
# child restores Python's own handler before it runs the command line
_CLI = (
    "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "runpy.run_module('ssme_detect.cli', run_name='__main__')"
)


def _interrupt(
    argv: list[str], cwd: Path, started: str, timeout: float = 240.0, wait_s: float = 0.0
) -> tuple[int, str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-c", _CLI, *argv], cwd=cwd, env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    assert proc.stderr is not None
    lines = []
    t0 = time.monotonic()
    while line := proc.stderr.readline():  # progress goes to stderr, one line per stage
        lines.append(line)
        if started in line:
            time.sleep(wait_s)
            os.killpg(proc.pid, signal.SIGINT)  # the whole group, workers too: a terminal's Ctrl-C
            break
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"the command never reported {started!r}: {lines}")
    rest = proc.stderr.read()  # the same buffered reader: nothing read ahead is lost
    return proc.wait(timeout=timeout), "".join(lines) + rest


def test_ctrl_c_during_identify_leaves_the_earlier_model_and_no_new_file(
    tmp_path: Path,
    linked_model,  # type: ignore[no-untyped-def]
) -> None:
    model = linked_model.save(tmp_path / "model.sdm")
    before = model.read_bytes()
    argv = ["identify", "--out", "model.sdm", "--json", "ident.json", "--figures", "figs"]
    rc, err = _interrupt(argv, tmp_path, "identifying and linking")
    assert rc == 130
    assert err.rstrip("\n").splitlines()[-1] == "interrupted: no output was written"
    assert "Traceback" not in err
    assert model.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.sdm"]  # nothing staged left


@pytest.mark.slow
@pytest.mark.parametrize("wait_s", [0.2, 4.0])
def test_ctrl_c_reaches_the_worker_processes_too(tmp_path: Path, wait_s: float) -> None:
    # the terminal's SIGINT reaches joblib's workers as well, while they start (0.2 s: a
    # worker's own KeyboardInterrupt traceback, seen under load) or work (4 s: a resource
    # tracker's warning after the last line, seen in CI): neither may show
    argv = ["gap-trials", "--n", "6", "--jobs", "2", "--json", "t.json", "--report", "rep"]
    rc, err = _interrupt(argv, tmp_path, "blind-check trials: 0/6", wait_s=wait_s)
    assert rc == 130
    assert err.rstrip("\n").splitlines()[-1] == "interrupted: no output was written"
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
