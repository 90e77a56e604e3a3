"""Saving a monitor's state, and resuming from it.

A checkpoint is one artefact file (:mod:`ssme_detect.core.artefact`: a SHA-256 header over
every byte, verified before anything is parsed), written atomically, so a monitor killed
while writing leaves the previous checkpoint whole. It holds every stream's state (the
generator's, the detector's, the ring of recent samples, the open episode) and the key of
the chain it belongs to (:meth:`~ssme_detect.monitor.chain.Chain.key`): it resumes only
the same model, detector and diagnoser on the same channels.

On resuming, each stream skips the samples up to the last one it had processed (a
replayed or re-sent stream starts over from its beginning) and emits ``resumed`` at its
first new sample. Events after the checkpoint are computed again from its state, so an
alarm raised after the last checkpoint and before a crash is raised again, never lost
(at-least-once).
"""

from __future__ import annotations

from pathlib import Path

from ssme_detect.core.artefact import read_artefact, write_artefact
from ssme_detect.core.errors import DataError
from ssme_detect.monitor.chain import Chain
from ssme_detect.monitor.monitor import Monitor
from ssme_detect.monitor.policy import SamplePolicy

__all__ = ["SCHEMA", "load_checkpoint", "save_checkpoint"]

SCHEMA = "ssme-detect/monitor-checkpoint/1"


def save_checkpoint(monitor: Monitor, path: str | Path, *, name: str = "--checkpoint") -> Path:
    """Write ``monitor``'s state to ``path`` atomically; return the path."""
    doc, arrays = monitor.state()
    doc = {**doc, "chain": monitor.chain.key()}
    return write_artefact(path, SCHEMA, doc, arrays, name=name)


def load_checkpoint(
    path: str | Path,
    chain: Chain,
    *,
    policy: SamplePolicy | None = None,
    name: str = "--checkpoint",
) -> Monitor:
    """A monitor of ``chain`` in the state saved at ``path``; DataError on anything amiss
    (another chain's checkpoint, a damaged file, arrays of the wrong shape)."""
    doc, arrays = read_artefact(path, SCHEMA, name=name)
    where = repr(str(path))
    if doc.get("chain") != chain.key():
        raise DataError(
            f"{name}: {where} is the checkpoint of another chain (key {doc.get('chain')!r}, "
            f"this one is {chain.key()!r}: another model, detector, diagnoser or channels); "
            "delete it or give another --checkpoint to start afresh"
        )
    mon = Monitor(chain, policy=policy)
    streams = doc.get("streams")
    if not isinstance(streams, list) or any(
        not isinstance(s, dict) or s.get("slot") != i for i, s in enumerate(streams)
    ):
        raise DataError(f"{name}: {where} holds a malformed list of streams")
    if doc.get("ring") != mon.state()[0]["ring"]:
        raise DataError(f"{name}: {where} keeps another ring of samples than this chain's")
    try:
        mon.restore(doc, arrays)
    except DataError as exc:
        raise DataError(f"{name}: {where}: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{name}: {where} holds a malformed stream ({exc})") from None
    return mon
