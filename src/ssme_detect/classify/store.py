"""Saving and loading a fitted :class:`TwoLevelClassifier`: JSON plus safetensors.

:func:`save_classifier` writes two files beside each other, each atomically (a
temporary file in the same folder moved into place with :func:`os.replace`, through
:func:`ssme_detect.fileio.atomic_write`):

- ``<name>.safetensors``: the state dict of every network (weights, biases, input mean
  and scale), tensors named ``"<network>.<entry>"`` such as ``"pc-opov.w1"``;
- ``<name>.json``: schema version, package version, hyper-parameters, training
  severities, network shapes and input scales, training reports, and the SHA-256 of the
  tensors file, so a tensors file changed or taken from another model is refused.

Nothing is pickled: safetensors holds raw little-endian arrays behind a JSON header.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import safetensors
import safetensors.torch
import torch

from .._version import __version__
from ..errors import ConfigError, DataError
from ..fileio import atomic_write, write_json
from ._checks import check_device
from .levels import NETWORK_NAMES
from .networks import FeedForward
from .training import TrainReport
from .two_level import TwoLevelClassifier

__all__ = ["SCHEMA", "load_classifier", "save_classifier"]

SCHEMA = "ssme-detect/classifier/1"

_TUPLE_PARAMS = ("severities_opov", "severities_fpov")


def save_classifier(clf: TwoLevelClassifier, path: str | Path) -> tuple[Path, Path]:
    """Save a fitted classifier as ``path`` (JSON) and ``<stem>.safetensors`` beside it.

    Returns
    -------
    (Path, Path)
        The JSON file and the tensors file.
    """
    if not isinstance(clf, TwoLevelClassifier) or not hasattr(clf, "networks_"):
        raise ConfigError(f"clf must be a fitted TwoLevelClassifier; got {type(clf).__name__}")
    p = Path(path)
    if p.suffix != ".json":
        raise ConfigError(f"path must end in .json; got {str(p)!r}")
    tensors_path = p.with_suffix(".safetensors")
    tensors = {
        f"{name}.{key}": value.detach().cpu().contiguous()
        for name, net in clf.networks_.items()
        for key, value in net.state_dict().items()
    }
    blob = safetensors.torch.save(tensors, metadata={"schema": SCHEMA})
    doc = {
        "schema": SCHEMA,
        "kind": "two-level-classifier",
        "package": "ssme-detect",
        "version": __version__,
        "params": clf.get_params(),
        "n_inputs": clf.n_inputs_,
        "severities": clf.severities_,
        "networks": {
            name: {
                "n_inputs": net.n_inputs,
                "n_hidden": net.n_hidden,
                "n_outputs": net.n_outputs,
                "output": net.output,
                "dtype": str(net.w1.dtype).removeprefix("torch."),
                "input_scale": float(net.input_scale.item()),
                "training": asdict(clf.reports_[name]),
            }
            for name, net in clf.networks_.items()
        },
        "tensors": tensors_path.name,
        "tensors_sha256": hashlib.sha256(blob).hexdigest(),
    }
    atomic_write(tensors_path, lambda fh: fh.write(blob), binary=True)
    write_json(p, doc)
    return p, tensors_path


def load_classifier(path: str | Path, *, device: str = "cpu") -> TwoLevelClassifier:
    """Read what :func:`save_classifier` wrote; raise DataError on anything amiss.

    Parameters
    ----------
    path
        The JSON file.
    device
        Where the networks are placed ("cpu" or "cuda"), whatever device they were
        trained on; it becomes the loaded classifier's ``device`` parameter.
    """
    dev = check_device(device)
    p = Path(path)
    doc = _read_doc(p)
    try:
        tensors_path = p.parent / str(doc["tensors"])
        expected = str(doc["tensors_sha256"])
        params = dict(doc["params"])
        specs = {name: doc["networks"][name] for name in NETWORK_NAMES}
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"model file {str(p)!r} lacks or mangles the entry {exc}") from None
    try:
        blob = tensors_path.read_bytes()
    except FileNotFoundError:
        raise DataError(f"tensors file of {str(p)!r} is missing: {str(tensors_path)!r}") from None
    if hashlib.sha256(blob).hexdigest() != expected:
        raise DataError(
            f"tensors file {str(tensors_path)!r} does not match the SHA-256 recorded in "
            f"{str(p)!r}: it was changed or belongs to another model"
        )
    try:
        # safetensors' loader, not torch.load: raw arrays behind a JSON header, no pickle
        tensors = safetensors.torch.load(blob)
    except safetensors.SafetensorError as exc:
        raise DataError(f"tensors file {str(tensors_path)!r} is unreadable: {exc}") from None

    for key in _TUPLE_PARAMS:
        if key in params:
            params[key] = tuple(params[key])
    params["device"] = device
    try:
        clf = TwoLevelClassifier(**params)
        networks = {name: _network(name, specs[name], tensors) for name in NETWORK_NAMES}
        reports = {name: TrainReport(**specs[name]["training"]) for name in NETWORK_NAMES}
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise DataError(f"model file {str(p)!r} does not describe a classifier: {exc}") from None
    clf._set_fitted({name: net.to(dev) for name, net in networks.items()}, reports)
    return clf


def _read_doc(p: Path) -> dict[str, Any]:
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise DataError(f"model file {str(p)!r} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"model file {str(p)!r} is not valid JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise DataError(f"model file {str(p)!r} must have schema {SCHEMA!r}; got {got!r}")
    return doc


def _network(name: str, spec: dict[str, Any], tensors: dict[str, torch.Tensor]) -> FeedForward:
    dtype = {"float32": torch.float32, "float64": torch.float64}[str(spec["dtype"])]
    net = FeedForward(
        int(spec["n_inputs"]),
        int(spec["n_hidden"]),
        int(spec["n_outputs"]),
        dtype=dtype,
        output=str(spec.get("output", "sigmoid")),
    )
    prefix = f"{name}."
    state = {k.removeprefix(prefix): v for k, v in tensors.items() if k.startswith(prefix)}
    net.load_state_dict(state, strict=True)
    net.eval()
    return net
