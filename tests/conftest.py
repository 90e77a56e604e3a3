"""Shared fixtures: one calibrated engine model per test session."""

from __future__ import annotations

import pytest

from ssme_detect.engine import EngineModel


@pytest.fixture(scope="session")
def model() -> EngineModel:
    """The default calibrated SSME model."""
    return EngineModel()


@pytest.fixture(scope="session")
def linked_model():  # type: ignore[no-untyped-def]
    """The default linked model (cached on disk, identified once otherwise)."""
    from ssme_detect.pipeline import default_linked_model

    return default_linked_model()
