"""The ``ssme-detect`` command line.

Every command takes ``--json PATH`` and writes its machine-readable result there:
strict JSON (missing values are null) with a ``provenance`` block (package version,
command, seed, configuration and its hash), and ``--quiet`` (no progress on standard
error). Every output path is checked before any work starts; outputs appear together
when the command succeeds, and none is left behind when it fails
(:class:`~ssme_detect.core.outputs.OutputPlan`). Errors print one line, ``error: ...``, and
exit with status 2; Ctrl-C exits with 130.

One thin module per command group: :mod:`.engine` (steady, simulate, faults,
step-response), :mod:`.paper` (demo, reproduce), :mod:`.diagnosis` (diagnose,
diagnosis), :mod:`.identify`, :mod:`.plant` (calibrate, detect, and ``identify --data``),
:mod:`.monitor` (monitor, monitor-calibrate), :mod:`.bench` (benchmark), :mod:`.gap`
(gap, gap-trials, gap-downstream), :mod:`.artefacts` (inspect, upgrade).
"""

from __future__ import annotations

import importlib

from ssme_detect.cli._app import app, main

# registered in this order, which is the order `ssme-detect --help` lists them in
for _group in (
    "engine",
    "paper",
    "diagnosis",
    "identify",
    "plant",
    "monitor",
    "bench",
    "gap",
    "artefacts",
):
    importlib.import_module(f"{__name__}.{_group}")

__all__ = ["app", "main"]
