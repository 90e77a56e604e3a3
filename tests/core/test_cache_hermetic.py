"""The tests run on a cache of their own (tests/conftest.py), never the user's."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ssme_detect.core.cache import cache_dir


def test_the_cache_is_a_fresh_folder_of_this_test_session() -> None:
    here = cache_dir()
    assert here == Path(os.environ["SSME_DETECT_CACHE"])
    assert here.name.startswith("ssme-detect-test-cache-")
    assert Path(tempfile.gettempdir()) in here.parents
    assert Path.home() / ".cache" / "ssme-detect" not in (here, *here.parents)
