r"""One file for every saved artefact, verified over every byte before it is parsed.

Linked models, detectors, classifiers, the diagnoser and the cache entries are all saved
the same way: one file, written atomically (:func:`~ssme_detect.core.fileio.atomic_write`), of
two parts,

.. code-block:: text

    SSMEDETECT-ARTEFACT/1 <SHA-256 of the payload, 64 lower-case hex> <payload bytes>\n
    <payload: a safetensors blob>

The payload is a `safetensors <https://huggingface.co/docs/safetensors>`_ blob: an 8-byte
little-endian header length, a JSON header, then raw little-endian arrays. Its
``__metadata__`` holds the artefact's JSON *document* (schema, package version and every
plain value the object needs); its tensors are the object's arrays. Nothing is pickled and
nothing refers to another file: an artefact that holds another (a diagnoser and its linked
model) embeds it, bytes and digest included.

Reading (:func:`read_artefact`, :func:`decode_artefact`) goes in this order, and stops with a
:class:`~ssme_detect.core.errors.DataError` at the first step that fails:

1. the header line must match the pattern above exactly (one space each, no leading
   zeros, lower-case hex), so an edit of any header byte is caught here or in step 2;
2. the payload must have the announced length and the announced SHA-256, so an edit,
   truncation or extension of any payload byte is caught;
3. only then is the payload parsed, and every field the loader reads is checked for its
   type and shape (:class:`Fields`).

The digest detects any change, accidental or careless. It is not a signature: whoever edits
a file can recompute it, so step 3 still treats the content as untrusted input.

Files of the format before this one (ssme-detect 0.1: a JSON document beside an ``.npz``
or ``.safetensors`` file whose digest it carries, with the JSON itself unprotected) are
recognised and refused with a :class:`LegacyArtefactError` that says how to re-create the
file or convert it once (``ssme-detect upgrade``).
"""

from __future__ import annotations

import hashlib
import json
import re
import struct
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np

from ssme_detect._version import __version__
from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = [
    "HEADER",
    "LEGACY_SUFFIXES",
    "SUFFIX",
    "Fields",
    "LegacyArtefactError",
    "check_artefact_path",
    "decode_artefact",
    "encode_artefact",
    "read_artefact",
    "write_artefact",
]

HEADER = b"SSMEDETECT-ARTEFACT/1"
"""The first bytes of every artefact file (format version 1)."""

SUFFIX = ".sdm"
"""The suffix artefact files are given in the documentation and by the commands."""

LEGACY_SUFFIXES = (".json", ".npz", ".safetensors")
"""Suffixes of the two-file format of ssme-detect 0.1, refused for new artefacts."""

_HEADER_RE = re.compile(rb"SSMEDETECT-ARTEFACT/1 ([0-9a-f]{64}) (0|[1-9][0-9]{0,15})\n")
_MAX_HEADER = 128
_DOC_KEY = "ssme_detect"
# dtypes an artefact may hold (safetensors' own set, less the ones numpy lacks)
_DTYPES = frozenset(
    ("float64", "float32", "float16", "int64", "int32", "int16", "int8", "uint8", "bool")
)

T = TypeVar("T")


class LegacyArtefactError(DataError):
    """A file in the two-file format of ssme-detect 0.1, which is no longer loaded as is."""


def encode_artefact(schema: str, doc: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> bytes:
    """The bytes of an artefact: header line, then the safetensors payload.

    Parameters
    ----------
    schema
        ``"ssme-detect/<kind>/<version>"``; stored as the document's ``schema``.
    doc
        Plain JSON values (no NaN: non-finite floats are refused, write them as arrays).
    arrays
        Named arrays of the dtypes safetensors holds.
    """
    from safetensors.numpy import save

    from ssme_detect.core.fileio import to_jsonable

    full = {"schema": schema, "package": "ssme-detect", "version": __version__, **doc}
    try:
        text = json.dumps(to_jsonable(full), allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"artefact document of {schema!r} is not plain JSON: {exc}") from None
    flat: dict[str, np.ndarray] = {}
    for name, value in arrays.items():
        a = np.ascontiguousarray(value)
        if a.dtype.name not in _DTYPES:
            raise ConfigError(
                f"artefact array {name!r} of {schema!r} must have one of the dtypes "
                f"{sorted(_DTYPES)}; got {a.dtype}"
            )
        flat[str(name)] = a
    payload = save(flat, metadata={_DOC_KEY: text})
    digest = hashlib.sha256(payload).hexdigest()
    return HEADER + f" {digest} {len(payload)}\n".encode("ascii") + payload


def _no_constant(name: str) -> Any:
    """``json.loads`` takes ``NaN`` and ``Infinity``; an artefact's document never holds them."""
    raise ValueError(f"the document holds {name}, which strict JSON has not")


def _refuse_legacy(blob: bytes, where: str) -> None:
    try:
        doc = json.loads(blob)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
        doc = None
    schema = doc.get("schema") if isinstance(doc, dict) else None
    old = isinstance(schema, str) and re.fullmatch(r"ssme-detect/[a-z-]+/1", schema) is not None
    kind = schema.split("/")[1] if old and isinstance(schema, str) else None
    if kind is None:
        raise DataError(
            f"{where} is not an ssme-detect artefact: it is a JSON file, and an artefact "
            f"starts with {HEADER.decode()}"
        )
    raise LegacyArtefactError(
        f"{where} is a {kind} saved by ssme-detect 0.1 as two files (a JSON document and "
        "the arrays beside it), a format whose JSON no digest covers, so it is not loaded "
        f"as it is. Re-create it with this version (it saves one {SUFFIX} file), or, if "
        f"you trust its content, convert it once: ssme-detect upgrade {where} "
        f"NEW{SUFFIX}"
    )


def _refuse_legacy_side_file(blob: bytes, where: str) -> None:
    """An ``.npz`` or ``.safetensors`` file of a 0.1 model, given instead of its JSON."""
    what = None
    if blob[:4] == b"PK\x03\x04":
        what = "an .npz (zip) file"
    elif len(blob) > 8 and blob[8:10] == b'{"':
        (n,) = struct.unpack("<Q", blob[:8])
        try:
            meta = json.loads(blob[8 : 8 + n]).get("__metadata__", {})
        except (ValueError, AttributeError, RecursionError):
            meta = {}
        if isinstance(meta, dict) and str(meta.get("schema", "")).startswith("ssme-detect/"):
            what = "the tensors file of a model saved by ssme-detect 0.1"
    if what is not None:
        raise LegacyArtefactError(
            f"{where} is {what}, not an artefact; if it belongs to a model saved by "
            f"ssme-detect 0.1, convert that model's .json file: ssme-detect upgrade "
            f"MODEL.json NEW{SUFFIX}"
        )


def decode_artefact(
    blob: bytes, schema: str | Sequence[str], *, where: str = "artefact"
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Verify ``blob`` and return its document and arrays.

    Parameters
    ----------
    blob
        The whole file.
    schema
        The schema (or schemas) the caller reads.
    where
        How the file is named in error messages.

    Raises
    ------
    LegacyArtefactError
        For a document of the 0.1 two-file format.
    DataError
        For anything else that is not an artefact of ``schema``, byte for byte.
    """
    from safetensors import SafetensorError
    from safetensors.numpy import load

    if not isinstance(blob, bytes | bytearray | memoryview):
        raise ConfigError(f"blob must be bytes; got {describe(blob)}")
    blob = bytes(blob)
    if blob[:1] == b"{":
        _refuse_legacy(blob, where)
    _refuse_legacy_side_file(blob, where)
    end = blob.find(b"\n", 0, _MAX_HEADER)
    head = blob[: end + 1] if end >= 0 else b""
    match = _HEADER_RE.fullmatch(head)
    if match is None:
        if not blob.startswith(HEADER):
            raise DataError(
                f"{where} is not an ssme-detect artefact (it does not start with "
                f"{HEADER.decode()}); got {len(blob)} bytes starting {blob[:24]!r}"
            )
        raise DataError(f"{where}: the artefact's header line is damaged: {blob[:100]!r}")
    digest, size = match.group(1).decode(), int(match.group(2))
    payload = blob[end + 1 :]
    if len(payload) != size:
        raise DataError(
            f"{where} is damaged: its header announces {size} bytes of payload and the file "
            f"holds {len(payload)} (a truncated, extended or edited file)"
        )
    if hashlib.sha256(payload).hexdigest() != digest:
        raise DataError(
            f"{where} is damaged: its content does not match the SHA-256 in its header "
            "(a byte was changed after it was saved)"
        )
    # verified: parse, still defensively (the digest is not a signature)
    try:
        (n_head,) = struct.unpack("<Q", payload[:8])
        header = json.loads(payload[8 : 8 + n_head]) if 8 + n_head <= len(payload) else None
        text = header["__metadata__"][_DOC_KEY] if isinstance(header, dict) else None
        doc = json.loads(text, parse_constant=_no_constant) if isinstance(text, str) else None
        arrays = {str(k): np.asarray(v) for k, v in load(payload).items()}
    except (struct.error, KeyError, TypeError, ValueError, RecursionError, SafetensorError) as exc:
        raise DataError(f"{where}: the artefact's payload is malformed: {exc}") from None
    if not isinstance(doc, dict):
        raise DataError(f"{where}: the artefact has no JSON document")
    wanted = (schema,) if isinstance(schema, str) else tuple(schema)
    if doc.get("schema") not in wanted:
        got = doc.get("schema")
        raise DataError(
            f"{where} holds {describe(got)}, not "
            + (f"{wanted[0]!r}" if len(wanted) == 1 else f"one of {list(wanted)}")
        )
    return doc, arrays


def check_artefact_path(name: str, path: Path) -> None:
    """Refuse a name with the suffix of the 0.1 format (any case) for a new artefact."""
    if path.suffix.lower() in LEGACY_SUFFIXES:
        raise ConfigError(
            f"{name}: an artefact is one file now; give a name ending in {SUFFIX} (got "
            f"{str(path)!r}, the suffix of the old two-file format)"
        )


def write_artefact(
    path: str | Path,
    schema: str,
    doc: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    *,
    name: str = "path",
) -> Path:
    """Encode and write an artefact atomically; return its path.

    Parameters
    ----------
    path
        The file; its suffix may be anything but ``.json``, ``.npz`` or ``.safetensors``
        (the old format's), and :data:`SUFFIX` is the documented one.
    name
        The argument's name in error messages.
    """
    from ssme_detect.core.fileio import atomic_write, check_path

    p = check_path(name, path)
    check_artefact_path(name, p)
    blob = encode_artefact(schema, doc, arrays)
    return atomic_write(p, lambda fh: fh.write(blob), binary=True)


def read_artefact(
    path: str | Path, schema: str | Sequence[str], *, name: str = "path"
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read, verify and decode the artefact at ``path`` (see :func:`decode_artefact`)."""
    from ssme_detect.core.fileio import check_path

    p = check_path(name, path)
    where = repr(str(p))
    try:
        blob = p.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{name}: {where} does not exist") from None
    except IsADirectoryError:
        raise DataError(f"{name}: {where} is a folder, not an artefact file") from None
    except OSError as exc:
        raise DataError(f"{name}: {where} cannot be read ({exc.strerror})") from None
    return decode_artefact(blob, schema, where=where)


class Fields:
    """Typed access to an artefact's document and arrays; every miss is a DataError.

    Parameters
    ----------
    doc, arrays
        What :func:`decode_artefact` returned.
    where
        The file, for messages.
    """

    def __init__(
        self, doc: Mapping[str, Any], arrays: Mapping[str, np.ndarray], where: str
    ) -> None:
        self.doc, self.arrays, self.where = doc, arrays, where

    def _get(self, key: str, src: Mapping[str, Any] | None = None) -> Any:
        node: Any = self.doc if src is None else src
        for part in key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise DataError(f"{self.where}: the artefact lacks the entry {key!r}")
            node = node[part]
        return node

    def value(
        self,
        key: str,
        kind: type[T],
        check: Callable[[T], bool] | None = None,
        *,
        expected: str = "",
    ) -> T:
        """``doc[key]`` (dotted keys reach into objects) if it is a ``kind``, checked.

        ``kind`` is ``float`` (any finite JSON number), ``int`` (a JSON integer), ``str``
        or ``bool``; JSON's ``true`` is not a number here.
        """
        raw = self._get(key)
        out: Any = None
        if kind is float:
            ok = isinstance(raw, int | float) and not isinstance(raw, bool)
            out = float(raw) if ok else None
            ok = ok and bool(np.isfinite(out))
        elif kind is int:
            ok = isinstance(raw, int) and not isinstance(raw, bool)
            out = raw
        else:
            ok = isinstance(raw, kind) and (kind is bool or not isinstance(raw, bool))
            out = raw
        if ok and check is not None and not check(out):
            ok = False
        if not ok:
            what = expected or getattr(kind, "__name__", "a value")
            raise DataError(f"{self.where}: entry {key!r} must be {what}; got {describe(raw)}")
        return cast(T, out)

    def strings(self, key: str, n: int | None = None) -> tuple[str, ...]:
        """A list of strings (of length ``n`` if given)."""
        raw = self._get(key)
        if (
            not isinstance(raw, list)
            or not all(isinstance(s, str) for s in raw)
            or (n is not None and len(raw) != n)
        ):
            size = "" if n is None else f" of {n}"
            raise DataError(
                f"{self.where}: entry {key!r} must be a list{size} of strings; got {describe(raw)}"
            )
        return tuple(raw)

    def raw(self, key: str, kind: type | tuple[type, ...]) -> Any:
        """``doc[key]`` as it is, if it is an instance of ``kind`` (dict, list, ...)."""
        raw = self._get(key)
        if not isinstance(raw, kind):
            names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
            raise DataError(f"{self.where}: entry {key!r} must be a {names}; got {describe(raw)}")
        return raw

    def array(
        self,
        key: str,
        *,
        ndim: int | None = None,
        shape: tuple[int | None, ...] | None = None,
        dtype: str | tuple[str, ...] | None = "float64",
        finite: bool = True,
    ) -> np.ndarray:
        """The array ``key``, checked for dimension, shape, dtype and finiteness."""
        if key not in self.arrays:
            raise DataError(f"{self.where}: the artefact lacks the array {key!r}")
        a = self.arrays[key]
        want_dt = (dtype,) if isinstance(dtype, str) else dtype
        problems = []
        if want_dt is not None and a.dtype.name not in want_dt:
            problems.append(f"dtype {' or '.join(want_dt)}")
        if ndim is not None and a.ndim != ndim:
            problems.append(f"{ndim} dimensions")
        if shape is not None and (
            a.ndim != len(shape)
            or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=True))
        ):
            problems.append(
                "shape (" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            )
        if finite and not problems and a.dtype.kind == "f" and not bool(np.all(np.isfinite(a))):
            problems.append("finite values")
        if problems:
            raise DataError(
                f"{self.where}: array {key!r} must have {', '.join(problems)}; got shape "
                f"{a.shape} and dtype {a.dtype}"
            )
        return a
