"""Saving and loading a fitted :class:`~ssme_detect.classify.diagnoser.FaultDiagnoser`.

:func:`save_diagnoser` writes ``<name>.json`` and ``<name>.safetensors`` (the mode
network, every ensemble member, the feature scaling, the gate's means and precision
and the front end's covariance, as tensors; everything else as JSON, with the SHA-256
of the tensors: :mod:`~ssme_detect.classify._bundle`) and the linked model the
diagnoser inverts, as ``<name>.linked.json`` / ``.npz``
(:meth:`~ssme_detect.ident.linked.LinkedModel.save`). Nothing is pickled.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import ConfigError, DataError
from ..ident.linked import LinkedModel
from ._bundle import network_from, network_spec, read_bundle, write_bundle
from .diagnoser import FaultDiagnoser
from .ensemble import SeverityEnsemble
from .openset import MahalanobisGate
from .training import TrainReport
from .windows import AlarmWindows

__all__ = ["SCHEMA", "load_diagnoser", "save_diagnoser"]

SCHEMA = "ssme-detect/diagnoser/1"
_PARAMS = (
    "seed", "hidden", "epochs", "weight_decay", "lr", "gate_alpha", "interval_alpha",
    "n_members",
)  # fmt: skip


def save_diagnoser(diag: FaultDiagnoser, path: str | Path) -> tuple[Path, Path, Path]:
    """Save ``diag``; return the JSON, tensors and linked-model JSON paths."""
    if not isinstance(diag, FaultDiagnoser) or not hasattr(diag, "network_"):
        raise ConfigError(f"diag must be a fitted FaultDiagnoser; got {type(diag).__name__}")
    p = Path(path)
    if p.suffix != ".json":
        raise ConfigError(f"path must end in .json; got {str(p)!r}")
    t: dict[str, torch.Tensor] = {f"mode.{k}": v for k, v in diag.network_.state_dict().items()}
    arrays = {
        "feature_mean": diag.feature_mean_,
        "feature_sd": diag.feature_sd_,
        "gate_means": diag.gate_.means_,
        "gate_precision": diag.gate_.precision_,
        "gate_classes": diag.gate_.classes_.astype(np.float64),
        "front_cov": diag.front_end_.cov,
    }
    t.update(
        {f"array.{k}": torch.as_tensor(np.asarray(v, dtype=np.float64)) for k, v in arrays.items()}
    )
    ensembles: dict[str, Any] = {}
    for mode, ens in diag.ensembles_.items():
        for k, net in enumerate(ens.members_):
            t.update({f"sev.{mode}.{k}.{key}": v for key, v in net.state_dict().items()})
        ensembles[mode] = {
            "params": {
                a: getattr(ens, a)
                for a in ("n_members", "hidden", "epochs", "weight_decay", "alpha", "seed")
            },
            "offset": ens.offset_,
            "scale": ens.scale_,
            "spread_floor": ens.spread_floor_,
            "quantile": ens.quantile_,
            "members": [network_spec(net) for net in ens.members_],
            "range": list(diag.ranges_[mode]),
        }
    fe = diag.front_end_
    doc = {
        "kind": "fault-diagnoser",
        "params": {a: getattr(diag, a) for a in _PARAMS},
        "modes": list(diag.modes_),
        "units": diag.units_,
        "mode_network": {**network_spec(diag.network_), "training": asdict(diag.report_)},
        "gate": {"alpha": diag.gate_.alpha, "threshold": diag.gate_.threshold_},
        "front_end": {
            "threshold": fe.threshold,
            "glr_window": fe.glr.window,
            "length": fe.length,
            "lead": fe.lead,
            "delay": fe.delay,
        },
        "ensembles": ensembles,
        "signed": sorted(diag.signed_),
        "linked": p.with_suffix(".linked.json").name,
    }
    linked_json, linked_npz = diag.linked_.save(p.with_suffix(".linked.json"))
    doc["linked_sha256"] = _sha256(linked_json, linked_npz)
    json_path, tensors_path = write_bundle(p, SCHEMA, doc, t)
    return json_path, tensors_path, linked_json


def _sha256(*paths: Path) -> str:
    h = hashlib.sha256()
    for q in paths:
        try:
            h.update(q.read_bytes())
        except FileNotFoundError:
            raise DataError(f"file {str(q)!r} of the saved diagnoser is missing") from None
    return h.hexdigest()


def load_diagnoser(path: str | Path) -> FaultDiagnoser:
    """Read what :func:`save_diagnoser` wrote; DataError on anything amiss."""
    p = Path(path)
    doc, t = read_bundle(p, SCHEMA)
    try:
        arr = {k.removeprefix("array."): v.numpy() for k, v in t.items() if k.startswith("array.")}
        diag = FaultDiagnoser(**doc["params"])
        diag.modes_ = tuple(doc["modes"])
        diag.units_ = dict(doc["units"])
        lp = p.parent / str(doc["linked"])
        if _sha256(lp, lp.with_suffix(".npz")) != doc["linked_sha256"]:
            raise DataError(
                f"linked model {str(lp)!r} does not match the SHA-256 recorded in {str(p)!r}: "
                "it was changed or belongs to another diagnoser"
            )
        diag.linked_ = LinkedModel.load(lp)
        fe = doc["front_end"]
        diag.front_end_ = AlarmWindows(
            arr["front_cov"], float(fe["threshold"]), glr_window=int(fe["glr_window"]),
            length=int(fe["length"]), lead=int(fe["lead"]), delay=int(fe["delay"]),
        )  # fmt: skip
        diag.feature_mean_ = arr["feature_mean"]
        diag.feature_sd_ = arr["feature_sd"]
        spec = doc["mode_network"]
        diag.network_ = network_from("mode", spec, t)
        diag.report_ = TrainReport(**spec["training"])
        gate = MahalanobisGate(float(doc["gate"]["alpha"]))
        gate.classes_ = arr["gate_classes"].astype(np.int64)
        gate.means_ = arr["gate_means"]
        gate.precision_ = arr["gate_precision"]
        gate.threshold_ = float(doc["gate"]["threshold"])
        diag.gate_ = gate
        diag.ensembles_, diag.ranges_ = {}, {}
        for mode, e in doc["ensembles"].items():
            ens = SeverityEnsemble(**e["params"])
            ens.offset_, ens.scale_ = float(e["offset"]), float(e["scale"])
            ens.spread_floor_, ens.quantile_ = float(e["spread_floor"]), float(e["quantile"])
            ens.members_ = [
                network_from(f"sev.{mode}.{k}", s, t) for k, s in enumerate(e["members"])
            ]
            diag.ensembles_[mode] = ens
            diag.ranges_[mode] = (float(e["range"][0]), float(e["range"][1]))
        diag.signed_ = set(doc["signed"])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise DataError(f"model file {str(p)!r} does not describe a diagnoser: {exc}") from None
    return diag
