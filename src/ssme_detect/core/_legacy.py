"""The two-file format of ssme-detect 0.1, read only to convert it (``ssme-detect upgrade``).

A 0.1 model was ``<name>.json`` (schema ``ssme-detect/<kind>/1`` and the plain values) with
a side file beside it (``.npz`` arrays, or ``.safetensors`` tensors) whose name and SHA-256
the JSON carried. The side file was verified; the JSON was not, which is why the package no
longer loads these files as they are (:class:`~ssme_detect.core.artefact.LegacyArtefactError`).
This module reads them for :func:`~ssme_detect.upgrade.upgrade_artefact` only: the side
file's name must be a plain name in the JSON's own folder, its digest must match, and every
malformed part is a :class:`~ssme_detect.core.errors.DataError`. It goes in 0.4.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = ["load_json_arrays", "read_hashed_pair", "read_legacy", "save_json_arrays", "side_files"]


def save_json_arrays(
    path: str | Path, doc: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> tuple[Path, Path]:
    """Write the 0.1 pair ``<path>`` (JSON) and ``<stem>.npz`` (kept to test the upgrade)."""
    from ssme_detect.core.fileio import atomic_write, to_jsonable

    p = Path(path)
    if p.suffix != ".json":
        raise ConfigError(f"path must end in .json; got {str(p)!r}")
    arrays_path = p.with_suffix(".npz")
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]
    blob = buf.getvalue()
    full = {**doc, "arrays": arrays_path.name, "arrays_sha256": hashlib.sha256(blob).hexdigest()}
    text = json.dumps(to_jsonable(full), indent=2, allow_nan=False)
    atomic_write(arrays_path, lambda fh: fh.write(blob), binary=True)
    atomic_write(p, lambda fh: fh.write(text + "\n"))
    return p, arrays_path


def read_hashed_pair(
    path: str | Path, schema: str, entry: str
) -> tuple[dict[str, Any], bytes, Path]:
    """A 0.1 JSON document of ``schema`` and the side file it names and hashes.

    The side file's name must be a plain file name (no folder part, not ``..``): it is
    looked for in the JSON's own folder only.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_bytes())
    except FileNotFoundError:
        raise DataError(f"model file {str(p)!r} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise DataError(f"model file {str(p)!r} is not valid JSON: {exc}") from None
    except OSError as exc:
        raise DataError(f"model file {str(p)!r} cannot be read ({exc.strerror})") from None
    if not isinstance(doc, dict) or doc.get("schema") != schema:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise DataError(f"model file {str(p)!r} must have schema {schema!r}; got {describe(got)}")
    name, expected = doc.get(entry), doc.get(f"{entry}_sha256")
    if not isinstance(name, str) or not isinstance(expected, str):
        raise DataError(f"model file {str(p)!r} lacks the entries {entry!r} and {entry}_sha256")
    if Path(name).name != name or name in ("", ".", ".."):
        raise DataError(
            f"model file {str(p)!r} names its {entry} file {name!r}; only a plain file name "
            "in the model's own folder is read"
        )
    side = p.parent / name
    try:
        blob = side.read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        raise DataError(f"{entry} file of {str(p)!r} is missing: {str(side)!r}") from None
    if hashlib.sha256(blob).hexdigest() != expected:
        raise DataError(
            f"{entry} file {str(side)!r} does not match the SHA-256 recorded in "
            f"{str(p)!r}: it was changed or belongs to another model"
        )
    return doc, blob, side


def side_files(path: str | Path) -> list[Path]:
    """Every file a 0.1 model ``path`` reads besides itself (best effort, never raises).

    The arrays or tensors file it names, and for a diagnoser its linked model's pair; the
    ``.npz`` and ``.safetensors`` of the same stem in any case. For the command line, so
    that none of them can be named as the converted file.
    """
    p = Path(path)
    if not p.name:
        return []
    out = [p.with_suffix(".npz"), p.with_suffix(".safetensors")]
    try:
        doc = json.loads(p.read_bytes())
    except (OSError, ValueError, RecursionError):
        return out
    if isinstance(doc, dict):
        for key in ("arrays", "tensors", "linked"):
            name = doc.get(key)
            if isinstance(name, str) and Path(name).name == name and name not in ("", ".", ".."):
                out.append(p.parent / name)
                if key == "linked":
                    out.append((p.parent / name).with_suffix(".npz"))
    return out


def _npz(blob: bytes, where: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise DataError(f"arrays file {str(where)!r} is unreadable: {exc}") from None


def load_json_arrays(path: str | Path, schema: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The document and arrays of a 0.1 JSON + ``.npz`` pair."""
    doc, blob, arrays_path = read_hashed_pair(path, schema, "arrays")
    return doc, _npz(blob, arrays_path)


def read_legacy(path: str | Path) -> tuple[str, dict[str, Any], dict[str, np.ndarray]]:
    """The kind, document and arrays of any 0.1 model file (tensors as numpy arrays).

    Returns
    -------
    (str, dict, dict)
        ``kind`` (``"linked-model"``, ``"detector"``, ``"classifier"``, ``"diagnoser"``),
        the JSON document and its arrays. A diagnoser's linked model is returned, as a
        0.1 document and arrays, under ``doc["linked_model"]`` and
        ``arrays`` prefixed ``"linked."``.
    """
    p = Path(path)
    try:
        head = json.loads(p.read_bytes())
    except FileNotFoundError:
        raise DataError(f"model file {str(p)!r} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError, OSError) as exc:
        hint = ""
        if p.suffix.lower() in (".npz", ".safetensors"):
            hint = f"; give the JSON file beside it ({p.with_suffix('.json').name!r}?)"
        raise DataError(
            f"{str(p)!r} is not a 0.1 model file (a JSON document): {exc}{hint}"
        ) from None
    schema = head.get("schema") if isinstance(head, dict) else None
    kinds = {
        "ssme-detect/linked-model/1": ("linked-model", "arrays"),
        "ssme-detect/detector/1": ("detector", "arrays"),
        "ssme-detect/classifier/1": ("classifier", "tensors"),
        "ssme-detect/diagnoser/1": ("diagnoser", "tensors"),
    }
    if schema not in kinds:
        raise DataError(
            f"{str(p)!r} is not a 0.1 model file: its schema is {schema!r}, not one of "
            f"{sorted(kinds)}"
        )
    kind, entry = kinds[schema]
    doc, blob, side = read_hashed_pair(p, schema, entry)
    if entry == "arrays":
        return kind, doc, _npz(blob, side)
    from safetensors import SafetensorError
    from safetensors.numpy import load

    try:
        arrays = {k: np.asarray(v) for k, v in load(blob).items()}
    except SafetensorError as exc:
        raise DataError(f"tensors file {str(side)!r} is unreadable: {exc}") from None
    if kind == "diagnoser":
        name = doc.get("linked")
        if not isinstance(name, str) or Path(name).name != name or name in ("", ".", ".."):
            raise DataError(f"diagnoser file {str(p)!r} names its linked model {name!r}")
        lp = p.parent / name
        lj = lp.read_bytes() if lp.is_file() else None
        ln = lp.with_suffix(".npz")
        if lj is None or not ln.is_file():
            raise DataError(f"linked model of the diagnoser {str(p)!r} is missing: {str(lp)!r}")
        if hashlib.sha256(lj + ln.read_bytes()).hexdigest() != doc.get("linked_sha256"):
            raise DataError(
                f"linked model {str(lp)!r} does not match the SHA-256 recorded in {str(p)!r}"
            )
        ldoc, larr = load_json_arrays(lp, "ssme-detect/linked-model/1")
        doc = {**doc, "linked_model": ldoc}
        arrays.update({f"linked.{k}": v for k, v in larr.items()})
    return kind, doc, arrays
