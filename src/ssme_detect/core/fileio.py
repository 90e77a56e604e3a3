"""Safe file output: atomic writes and strict JSON with provenance.

Every file the package writes goes through :func:`atomic_write`: the content is written
to a temporary file in the destination's folder and moved into place only once it is
complete, so a failure never leaves a half-written file behind. Inside a command's
:class:`~ssme_detect.core.outputs.OutputPlan` the write is staged instead, and every output of
the command appears together when it succeeds, or none does.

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

from ssme_detect._version import __version__
from ssme_detect.core.errors import ConfigError, describe

__all__ = [
    "atomic_write",
    "check_csv_header",
    "check_path",
    "config_hash",
    "ensure_folder",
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


def check_path(name: str, value: Any) -> Path:
    """``value`` as a Path, or ConfigError naming ``name`` unless it is a usable path.

    A path is a ``str`` or :class:`os.PathLike`, not empty, with no NUL character.
    """
    if isinstance(value, bytes) or not isinstance(value, str | os.PathLike):
        raise ConfigError(f"{name} must be a file path (str or Path); got {describe(value)}")
    text = os.fspath(value)
    if not isinstance(text, str) or text == "":
        raise ConfigError(f"{name} must be a non-empty file path; got {describe(value)}")
    if "\x00" in text:
        raise ConfigError(f"{name} must not contain a NUL character; got {describe(text)}")
    return Path(text)


def check_csv_header(path: str | Path) -> None:
    """Refuse a CSV file whose header names a column twice.

    pandas would read the second ``p1`` as ``p1.1``, so a duplicate would pass
    every later check under another name; the header is read here as it is written.

    Raises
    ------
    DataError
        Naming the file and the repeated columns.
    """
    import csv

    from ssme_detect.core.errors import DataError

    header: list[str] = []
    try:
        with open(path, newline="", encoding="utf-8", errors="replace") as fh:
            for row in csv.reader(fh):
                if any(cell.strip() for cell in row):  # pandas skips blank lines too
                    header = row
                    break
    except csv.Error as exc:  # a header cell beyond the csv module's field limit, a NUL
        raise DataError(f"{str(path)!r}: its header is not readable CSV ({exc})") from None
    except OSError as exc:
        raise DataError(f"{str(path)!r} cannot be read ({exc.strerror})") from None
    names = [h.strip() for h in header]
    dup = sorted({h for h in names if names.count(h) > 1})
    if dup:
        raise DataError(f"{str(path)!r} names the columns {dup} more than once in its header")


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
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
    except OSError as exc:
        raise ConfigError(
            f"cannot write {str(path)!r}: {exc.strerror or type(exc).__name__}"
        ) from None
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
    """Call ``write(fh)`` on a temporary file and move it to ``path`` when it succeeds.

    Inside an :class:`~ssme_detect.core.outputs.OutputPlan` that declares ``path`` (or a folder
    holding it), the file is staged and appears only when the plan commits.
    """
    from ssme_detect.core.outputs import active_plan

    p = check_path("path", path)
    plan = active_plan()
    staged = plan.route(p) if plan is not None else None
    if staged is None:
        with _temp_beside(p, "wb" if binary else "w") as fh:
            write(fh)
        return p
    with open(staged, "wb" if binary else "w") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.chmod(staged, _target_mode(p))
    return p


def ensure_folder(path: str | Path) -> Path:
    """Make the folder ``path`` (and its parents), or let the active plan make it.

    Raises ConfigError when a file stands where a folder is wanted.
    """
    from ssme_detect.core.outputs import active_plan

    p = check_path("path", path)
    plan = active_plan()
    if plan is not None and plan.folder(p):
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ConfigError(f"{str(p)!r} is a file; expected a folder") from None
    except OSError as exc:
        raise ConfigError(
            f"cannot make the folder {str(p)!r}: {exc.strerror or type(exc).__name__}"
        ) from None
    return p


def write_json(path: str | Path, payload: Mapping[str, Any]) -> Path:
    """Write ``payload`` as strict, indented JSON, atomically."""
    text = json.dumps(to_jsonable(payload), indent=2, allow_nan=False, sort_keys=False)
    return atomic_write(path, lambda fh: fh.write(text + "\n"))


def save_json_arrays(
    path: str | Path, doc: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> tuple[Path, Path]:
    """Deprecated: the two-file format of ssme-detect 0.1 (see :mod:`ssme_detect.core._legacy`).

    Use :func:`ssme_detect.core.artefact.write_artefact`; this name goes in 0.3.
    """
    import warnings

    from ssme_detect.core._legacy import save_json_arrays as _save

    warnings.warn(
        "save_json_arrays writes the 0.1 two-file format, whose JSON no digest covers; "
        "use ssme_detect.core.artefact.write_artefact",
        DeprecationWarning,
        stacklevel=2,
    )
    return _save(path, doc, arrays)


def load_json_arrays(path: str | Path, schema: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Deprecated: read the two-file format of ssme-detect 0.1 (its JSON is not verified).

    Use :func:`ssme_detect.core.artefact.read_artefact`; this name goes in 0.3.
    """
    import warnings

    from ssme_detect.core._legacy import load_json_arrays as _load

    warnings.warn(
        "load_json_arrays reads the 0.1 two-file format, whose JSON no digest covers; "
        "use ssme_detect.core.artefact.read_artefact",
        DeprecationWarning,
        stacklevel=2,
    )
    return _load(path, schema)
