"""Shared fixtures: one calibrated engine model per test session; a cache of the tests' own.

The tests never read or write the user's cache (``~/.cache/ssme-detect``): before any test
runs, ``SSME_DETECT_CACHE`` points at a fresh folder of this session (inherited by the
commands the tests start), so an entry left by other code can never answer a test, and a
test run leaves nothing behind.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest

from ssme_detect.engine import EngineModel

_CACHE = tempfile.mkdtemp(prefix="ssme-detect-test-cache-")


def pytest_configure(config: pytest.Config) -> None:
    os.environ["SSME_DETECT_CACHE"] = _CACHE


def pytest_unconfigure(config: pytest.Config) -> None:
    shutil.rmtree(_CACHE, ignore_errors=True)


@pytest.fixture(scope="session")
def identify_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """``ssme-detect identify`` run once per session: its JSON and its folder (the linked
    model is ``model.sdm`` there); the identification tests and the shipped-model check
    share it."""
    from ssme_detect.cli import main

    d = tmp_path_factory.mktemp("identify")
    rc = main(["identify", "--out", str(d / "model.sdm"), "--json", str(d / "out.json")])
    assert rc == 0
    return json.loads((d / "out.json").read_text()), d


@pytest.fixture(scope="session")
def model() -> EngineModel:
    """The default calibrated SSME model."""
    return EngineModel()


@pytest.fixture(scope="session")
def linked_model():  # type: ignore[no-untyped-def]
    """The default linked model (cached on disk, identified once otherwise)."""
    from ssme_detect.ssme.engine_residuals import default_linked_model

    return default_linked_model()


def _reencode(path, schema, edit):  # type: ignore[no-untyped-def]
    """Rewrite the artefact at ``path`` with ``edit(doc, arrays)`` applied and a *valid*
    digest: a hostile edit that the digest cannot catch, for the loaders' own checks."""
    from ssme_detect.core.artefact import decode_artefact, encode_artefact

    doc, arrays = decode_artefact(path.read_bytes(), schema)
    arrays = {k: v.copy() for k, v in arrays.items()}
    edit(doc, arrays)
    path.write_bytes(encode_artefact(doc.pop("schema", schema), doc, arrays))
    return path


@pytest.fixture
def reencode():  # type: ignore[no-untyped-def]
    """``reencode(path, schema, edit)``: see :func:`_reencode`."""
    return _reencode
