"""Networks in an artefact: the format of every saved classifier and diagnoser.

A network's tensors are stored as the arrays of one artefact file
(:mod:`ssme_detect.core.artefact`: a safetensors payload behind a SHA-256 header, with the
JSON document in its metadata), so the document, the weights and every other byte are
verified before anything is parsed. Tensors go through numpy on the way in and out: the
artefact format knows nothing of torch, and nothing is pickled.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch

from ssme_detect.classify.networks import FeedForward
from ssme_detect.core.artefact import read_artefact, write_artefact
from ssme_detect.core.errors import DataError, describe

__all__ = ["network_from", "network_spec", "read_bundle", "to_arrays", "to_tensors", "write_bundle"]


def to_arrays(tensors: Mapping[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """Tensors as numpy arrays (detached, on the CPU)."""
    return {k: v.detach().cpu().contiguous().numpy() for k, v in tensors.items()}


def to_tensors(arrays: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """Numpy arrays as tensors (copies: an artefact's arrays are read-only views)."""
    return {k: torch.from_numpy(np.array(v, copy=True)) for k, v in arrays.items()}


def write_bundle(
    path: str | Path,
    schema: str,
    doc: Mapping[str, Any],
    tensors: Mapping[str, torch.Tensor],
    arrays: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Write ``doc``, ``tensors`` (and plain ``arrays``) as one artefact file."""
    return write_artefact(path, schema, doc, {**to_arrays(tensors), **(arrays or {})})


def read_bundle(
    path: str | Path, schema: str | Sequence[str]
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The verified document and arrays of an artefact :func:`write_bundle` wrote."""
    return read_artefact(path, schema)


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
    prefix: str, spec: Mapping[str, Any], tensors: Mapping[str, torch.Tensor | np.ndarray]
) -> FeedForward:
    """Rebuild the network saved under ``"<prefix>.<entry>"`` (strict state-dict load).

    Raises
    ------
    DataError
        When ``spec`` or the tensors do not describe a network of that shape.
    """
    dtypes = {"float32": torch.float32, "float64": torch.float64}
    sizes = (
        [spec.get(k) for k in ("n_inputs", "n_hidden", "n_outputs")]
        if isinstance(spec, Mapping)
        else []
    )
    if (
        len(sizes) != 3
        or not all(
            isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 100_000 for n in sizes
        )
        or spec.get("dtype") not in dtypes
        or not isinstance(spec.get("output", "sigmoid"), str)
    ):
        raise DataError(f"network {prefix!r}: not a network description: {describe(spec)}")
    head = f"{prefix}."
    state = {
        k.removeprefix(head): torch.from_numpy(np.array(v, copy=True))
        if isinstance(v, np.ndarray)
        else v
        for k, v in tensors.items()
        if k.startswith(head)
    }
    n_in, n_hid, n_out = (int(cast(int, n)) for n in sizes)
    shapes = {"w1": (n_hid, n_in), "w2": (n_out, n_hid)}
    for key, want in shapes.items():  # before allocating a network of the claimed size
        got = tuple(state[key].shape) if key in state else None
        if got != want:
            raise DataError(f"network {prefix!r}: tensor {key!r} must have shape {want}; got {got}")
    try:
        net = FeedForward(
            n_in,
            n_hid,
            n_out,
            dtype=dtypes[spec["dtype"]],
            output=str(spec.get("output", "sigmoid")),
        )
        net.load_state_dict(state, strict=True)
    except (RuntimeError, ValueError, TypeError, KeyError) as exc:
        raise DataError(f"network {prefix!r} does not match its tensors: {exc}") from None
    for name, t in net.state_dict().items():
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise DataError(f"network {prefix!r}: tensor {name!r} holds non-finite values")
    net.eval()
    return net
