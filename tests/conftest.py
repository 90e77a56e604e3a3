"""Shared fixtures: one calibrated engine model per test session."""

from __future__ import annotations

import pytest

from ssme_detect.engine import EngineModel


@pytest.fixture(scope="session")
def model() -> EngineModel:
    """The default calibrated SSME model."""
    return EngineModel()
