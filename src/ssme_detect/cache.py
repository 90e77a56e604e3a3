"""An on-disk cache for expensive results that later commands reuse (the linked model).

The cache lives in ``$SSME_DETECT_CACHE`` or, by default, ``~/.cache/ssme-detect``.
Entries are keyed by a hash of the settings that produced them and the package version,
so a change of either misses the cache instead of returning a stale result.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ._version import __version__
from .fileio import config_hash

__all__ = ["cache_dir", "cache_key"]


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


def cache_key(kind: str, settings: Mapping[str, Any]) -> str:
    """File-name-safe key for ``kind`` produced with ``settings`` by this version."""
    return f"{kind}-{config_hash({'version': __version__, **settings})}"
