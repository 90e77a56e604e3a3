"""parallel_map: results in order, and workers that do not hear the terminal's Ctrl-C.

The CI run of 2026-12-18 showed a worker's resource-tracker warning after the last line
of an interrupted ``gap-trials``, and a local run under load showed workers' own
``KeyboardInterrupt`` tracebacks: both came from workers that got the terminal's SIGINT.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

from ssme_detect.core.parallel import parallel_map

SIGINT_BIT = 1 << (signal.SIGINT - 1)


def _blocked_mask(pid: int) -> int:
    text = Path(f"/proc/{pid}/status").read_text()
    return int(text.split("SigBlk:")[1].split()[0], 16)


def _worker_mask(_: int) -> tuple[int, int]:
    return os.getpid(), _blocked_mask(os.getpid())


def _square(x: int) -> int:
    return x * x


def test_results_come_back_in_the_order_of_the_tasks() -> None:
    assert parallel_map(_square, [(k,) for k in range(9)], n_jobs=2, label="t") == [
        k * k for k in range(9)
    ]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_workers_block_sigint_and_the_caller_gets_its_mask_back() -> None:
    before = _blocked_mask(os.getpid())
    out = parallel_map(_worker_mask, [(k,) for k in range(4)], n_jobs=2, label="t")
    assert all(pid != os.getpid() for pid, _ in out)  # they ran in other processes
    assert all(mask & SIGINT_BIT for _, mask in out)
    assert _blocked_mask(os.getpid()) == before


_TRACKER_STDERR = """
import os, sys
from ssme_detect.core.parallel import parallel_map, quiet_resource_trackers
quiet_resource_trackers({quiet})
parallel_map(abs, [(-1,), (-2,)], n_jobs=2, label="t")
from joblib.externals.loky.backend import resource_tracker as r
print(os.readlink(f"/proc/{{r._resource_tracker._pid}}/fd/2"))
print(os.readlink("/proc/self/fd/2"))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("quiet", [True, False])
def test_the_command_line_starts_the_resource_tracker_with_a_silent_stderr(
    quiet: bool, tmp_path: Path
) -> None:
    # the CI run of 2026-12-18: a tracker's warning about a killed worker's leftovers came
    # after the interrupted command's last line; the command line starts it silent
    import subprocess

    err = tmp_path / "err.txt"
    with err.open("w") as fh:
        out = subprocess.run([sys.executable, "-c", _TRACKER_STDERR.format(quiet=quiet)],
                             stdout=subprocess.PIPE, stderr=fh, text=True, check=True)  # fmt: skip
    tracker, mine = out.stdout.split()
    assert (tracker == os.devnull) is quiet
    assert mine == str(err)  # the caller's own standard error is back where it was
