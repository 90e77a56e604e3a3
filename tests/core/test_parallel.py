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
