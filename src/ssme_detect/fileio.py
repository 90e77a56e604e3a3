"""Safe file output: atomic writes and strict JSON with provenance.

Every file the package writes goes through :func:`atomic_write`: the content is written
to a temporary file in the destination's folder and moved into place only once it is
complete, so a failure never leaves a half-written file behind.

JSON is strict: NaN and infinities become ``null`` (never the non-standard ``NaN``),
numpy scalars and arrays become plain numbers and lists. :func:`provenance` gives the
block every CLI result carries: package version, command, seed and a hash of the
configuration.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import math
import os
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from ._version import __version__
from .errors import ConfigError

__all__ = [
    "atomic_write",
    "config_hash",
    "load_json_arrays",
    "provenance",
    "save_json_arrays",
    "to_jsonable",
    "write_json",
]


def to_jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON types; non-finite floats become ``None``."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def config_hash(config: Mapping[str, Any]) -> str:
    """SHA-256 (hex, first 16 characters) of the canonical JSON of ``config``."""
    text = json.dumps(to_jsonable(config), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def provenance(
    config: Mapping[str, Any], seed: int | None = None, command: str | None = None
) -> dict[str, Any]:
    """The provenance block: version, command line, seed, configuration and its hash."""
    return {
        "package": "ssme-detect",
        "version": __version__,
        "command": command
        if command is not None
        else " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "seed": seed,
        "config": to_jsonable(config),
        "config_hash": config_hash(config),
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def _target_mode(path: Path) -> int:
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def _temp_beside(path: Path, mode: str) -> Iterator[IO[Any]]:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"output folder {str(parent)!r} does not exist (for {str(path)!r})")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file 0600; give it the mode a plain open() would (or keep
        # the mode of the file it replaces)
        os.chmod(tmp, _target_mode(path))
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write(
    path: str | Path, write: Callable[[IO[Any]], object], *, binary: bool = False
) -> Path:
    """Call ``write(fh)`` on a temporary file and move it to ``path`` when it succeeds."""
    p = Path(path)
    with _temp_beside(p, "wb" if binary else "w") as fh:
        write(fh)
    return p


def write_json(path: str | Path, payload: Mapping[str, Any]) -> Path:
    """Write ``payload`` as strict, indented JSON, atomically."""
    text = json.dumps(to_jsonable(payload), indent=2, allow_nan=False, sort_keys=False)
    return atomic_write(path, lambda fh: fh.write(text + "\n"))


def save_json_arrays(
    path: str | Path, doc: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> tuple[Path, Path]:
    """Save a model as ``<path>`` (JSON) and ``<path stem>.npz`` beside it, atomically.

    The JSON records the arrays file's name and SHA-256, so :func:`load_json_arrays`
    refuses arrays that were changed or belong to another model. Never pickle.
    """
    import hashlib
    import io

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
    """A JSON document of ``schema`` and the file beside it that it names and hashes.

    The document holds ``entry`` (the side file's name) and ``<entry>_sha256``; the
    side file's bytes are returned only if they match. Raises DataError for a missing
    or malformed document, a missing side file, or a hash mismatch (a changed file, or
    one that belongs to another model). Shared by every model format of the package
    (:func:`load_json_arrays`, the classifiers' safetensors bundles).
    """
    import hashlib

    from .errors import DataError

    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise DataError(f"model file {str(p)!r} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"model file {str(p)!r} is not valid JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("schema") != schema:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise DataError(f"model file {str(p)!r} must have schema {schema!r}; got {got!r}")
    try:
        side = p.parent / str(doc[entry])
        expected = str(doc[f"{entry}_sha256"])
    except KeyError as exc:
        raise DataError(f"model file {str(p)!r} lacks the key {exc}") from None
    try:
        blob = side.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{entry} file of {str(p)!r} is missing: {str(side)!r}") from None
    if hashlib.sha256(blob).hexdigest() != expected:
        raise DataError(
            f"{entry} file {str(side)!r} does not match the SHA-256 recorded in "
            f"{str(p)!r}: it was changed or belongs to another model"
        )
    return doc, blob, side


def load_json_arrays(path: str | Path, schema: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read what :func:`save_json_arrays` wrote; raise DataError on anything amiss."""
    import io

    from .errors import DataError

    doc, blob, arrays_path = read_hashed_pair(path, schema, "arrays")
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as z:
            arrays = {k: np.asarray(z[k]) for k in z.files}
    except ValueError as exc:
        raise DataError(f"arrays file {str(arrays_path)!r} is unreadable: {exc}") from None
    return doc, arrays
