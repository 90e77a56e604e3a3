"""An on-disk cache for expensive results that later commands reuse (the linked model).

The cache lives in ``$SSME_DETECT_CACHE`` or, by default, ``~/.cache/ssme-detect``.
Entries are artefact files (:mod:`ssme_detect.core.artefact`: one file each, written
atomically, every byte verified when read), keyed by a hash of the settings that produced
them and of the code that did (:func:`~ssme_detect.core.fingerprint.code_fingerprint`), so a
change of either misses the cache instead of returning a stale result. A damaged entry is
made again and replaced; so is a damaged shipped file (from the cache, or built).

Results the package ships (:data:`SHIPPED`, made by ``scripts/make_shipped_models.py``) are
keyed the same way and looked up first: they are used only while the code and settings
are those they were made with.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.core.fileio import config_hash
from ssme_detect.core.fingerprint import code_fingerprint

__all__ = ["SHIPPED", "cache_dir", "cache_key", "cached"]

SHIPPED = Path(__file__).resolve().parent.parent / "shipped"
"""Folder of the results shipped with the package."""

T = TypeVar("T")


def cache_dir() -> Path:
    """The cache folder (created on first use).

    ``$SSME_DETECT_CACHE`` if set, else ``~/.cache/ssme-detect``; where the home folder is
    unknown or not writable, a folder in the system's temporary directory.
    """
    root = os.environ.get("SSME_DETECT_CACHE")
    candidates = [Path(root)] if root else []
    with contextlib.suppress(RuntimeError, KeyError):  # no home folder in this environment
        candidates.append(Path.home() / ".cache" / "ssme-detect")
    candidates.append(Path(tempfile.gettempdir()) / "ssme-detect-cache")
    for path in candidates:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(path, os.W_OK):
            return path
    raise OSError(f"no writable cache folder among {[str(c) for c in candidates]}")


def cache_key(kind: str, settings: Mapping[str, Any], *, code: str) -> str:
    """File-name-safe key for ``kind`` made with ``settings`` by the code of module ``code``."""
    return f"{kind}-{config_hash({'code': code_fingerprint(code), **settings})}"


def cached(
    kind: str,
    settings: Mapping[str, Any],
    *,
    code: str,
    build: Callable[[], T],
    load: Callable[[Path], T],
    save: Callable[[T, Path], object],
    say: Callable[[str], None] | None = None,
) -> T:
    """The result ``kind`` of ``settings``: shipped, cached, or built and cached.

    Parameters
    ----------
    kind, settings, code
        What the key is made of (:func:`cache_key`).
    build
        Makes the result when neither a shipped nor a cached one exists.
    load, save
        Read and write one artefact file.
    say
        Told where the result came from.
    """
    tell = say or (lambda _m: None)
    key = cache_key(kind, settings, code=code)
    name = f"{key}.sdm"
    shipped = SHIPPED / name
    if shipped.is_file():
        try:
            out = load(shipped)
        except DataError as exc:  # a damaged installation: fall back on the cache
            tell(f"{kind}: the shipped file is damaged ({exc}); using the cache instead")
        else:
            tell(f"{kind}: shipped with the package ({shipped.name})")
            return out
    path: Path | None = None
    with contextlib.suppress(OSError):
        path = cache_dir() / name
    if path is not None and path.is_file():
        try:
            out = load(path)
        except DataError as exc:
            tell(f"{kind}: the cache entry is damaged ({exc}); making it again")
        else:
            tell(f"{kind}: from the cache ({path})")
            return out
    result = build()
    if path is not None:
        try:
            save(result, path)
        except (OSError, ConfigError) as exc:  # the cache is a convenience: never lose the result
            tell(f"{kind}: could not write the cache ({exc})")
    return result
