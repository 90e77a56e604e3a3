"""ssme-detect: model-based fault detection and diagnosis for liquid rocket engines.

The flagship process is the Space Shuttle Main Engine (RS-25), after Duyar & Merrill,
"Fault Diagnosis for the Space Shuttle Main Engine" (J. Guidance, 1992). The package is
organised as the paper's data flow: ``engine`` (the nonlinear process) -> ``ident``
(alpha-canonical point models, linked model) -> ``residuals`` -> ``detect`` ->
``classify``; ``bench`` and ``gap`` compose them.
"""

from ssme_detect._version import __version__
from ssme_detect.core.data import Run, RunBatch
from ssme_detect.core.errors import (
    ConfigError,
    DataError,
    FaultSpecError,
    SimulationError,
    SSMEDetectError,
)
from ssme_detect.core.plant import Plant
from ssme_detect.engine import (
    EngineModel,
    EngineParameters,
    Scenario,
    SensorModel,
    SSMEPlant,
    simulate,
    simulate_batch,
    trim,
)

__all__ = [
    "ConfigError",
    "DataError",
    "EngineModel",
    "EngineParameters",
    "FaultSpecError",
    "Plant",
    "Run",
    "RunBatch",
    "SSMEDetectError",
    "SSMEPlant",
    "Scenario",
    "SensorModel",
    "SimulationError",
    "__version__",
    "simulate",
    "simulate_batch",
    "trim",
]
