"""A JSON document with a safetensors file beside it: the format of every saved network.

``<name>.json`` holds the schema, the package version, whatever the model needs as
plain values, and the SHA-256 of ``<name>.safetensors``, which holds every tensor
(raw little-endian arrays behind a JSON header: nothing is pickled). Both are written
atomically (:func:`ssme_detect.fileio.atomic_write`); on reading, a missing, changed or
foreign tensors file is refused with a :class:`~ssme_detect.errors.DataError`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import safetensors
import safetensors.torch
import torch

from .._version import __version__
from ..errors import ConfigError, DataError
from ..fileio import atomic_write, read_hashed_pair, write_json
from .networks import FeedForward

__all__ = ["network_from", "network_spec", "read_bundle", "write_bundle"]


def write_bundle(
    path: str | Path, schema: str, doc: Mapping[str, Any], tensors: Mapping[str, torch.Tensor]
) -> tuple[Path, Path]:
    """Write ``doc`` (plus schema, version and hash) and ``tensors`` beside it."""
    p = Path(path)
    if p.suffix != ".json":
        raise ConfigError(f"path must end in .json; got {str(p)!r}")
    tensors_path = p.with_suffix(".safetensors")
    flat = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
    blob = safetensors.torch.save(flat, metadata={"schema": schema})
    full = {
        "schema": schema,
        "package": "ssme-detect",
        "version": __version__,
        **doc,
        "tensors": tensors_path.name,
        "tensors_sha256": hashlib.sha256(blob).hexdigest(),
    }
    atomic_write(tensors_path, lambda fh: fh.write(blob), binary=True)
    write_json(p, full)
    return p, tensors_path


def read_bundle(path: str | Path, schema: str) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """The document and tensors :func:`write_bundle` wrote, checked."""
    doc, blob, tensors_path = read_hashed_pair(path, schema, "tensors")
    try:
        # safetensors' loader, not torch.load: raw arrays behind a JSON header, no pickle
        tensors = safetensors.torch.load(blob)
    except safetensors.SafetensorError as exc:
        raise DataError(f"tensors file {str(tensors_path)!r} is unreadable: {exc}") from None
    return doc, tensors


def network_spec(net: FeedForward) -> dict[str, Any]:
    """The plain values that rebuild ``net``'s shape (its tensors go to the bundle)."""
    return {
        "n_inputs": net.n_inputs,
        "n_hidden": net.n_hidden,
        "n_outputs": net.n_outputs,
        "output": net.output,
        "dtype": str(net.w1.dtype).removeprefix("torch."),
        "input_scale": float(net.input_scale.item()),
    }


def network_from(
    prefix: str, spec: Mapping[str, Any], tensors: Mapping[str, torch.Tensor]
) -> FeedForward:
    """Rebuild the network saved under ``"<prefix>.<entry>"`` (strict state-dict load)."""
    dtype = {"float32": torch.float32, "float64": torch.float64}[str(spec["dtype"])]
    net = FeedForward(
        int(spec["n_inputs"]),
        int(spec["n_hidden"]),
        int(spec["n_outputs"]),
        dtype=dtype,
        output=str(spec.get("output", "sigmoid")),
    )
    head = f"{prefix}."
    state = {k.removeprefix(head): v for k, v in tensors.items() if k.startswith(head)}
    net.load_state_dict(state, strict=True)
    net.eval()
    return net
