"""ssme-detect: model-based fault detection and diagnosis, for liquid rocket engines and any plant.

The flagship process is the Space Shuttle Main Engine (RS-25), after Duyar & Merrill,
"Fault Diagnosis for the Space Shuttle Main Engine" (J. Guidance, 1992); the generic stages
serve any plant from its records. One obvious way to do each job:

=====================  ==================================================================
simulate the SSME      :func:`simulate`, :func:`simulate_batch`, :class:`EngineModel`
your own plant         :func:`read_records`, :func:`identify_records`, :func:`identify_plant`,
                       :func:`calibrate_records`, :func:`detect_records`
identify               :func:`fit_alpha`, :func:`select_indices` (alpha-canonical models)
residuals              :class:`StateVariableFilter` (eq. 11), :class:`StateSpaceModel` (eq. 12)
detect                 :class:`NPThreshold`, :class:`CUSUM`, :class:`SPRT`, :class:`GLR`,
                       :class:`MEWMA`, :class:`DetectorBank`
calibrate              :func:`calibrate_rate` (a rate per sample or per hour, on records)
classify               :class:`TwoLevelClassifier` (the paper's two levels, any channels),
                       :class:`NeuralFaultClassifier` (its first level, scikit-learn)
benchmark              :func:`plant_benchmark` (any :class:`Plant`), :func:`run_benchmark`
                       (the SSME campaign)
sim-to-real gap        :func:`diagnose_gap` (paired runs, a simulator or any :class:`Plant`)
live streams           :class:`Monitor` of a :class:`Chain` (:func:`plant_chain` for your
                       own plant; ``ssme_detect.ssme.monitor.ssme_chain`` for the SSME)
=====================  ==================================================================

Names are loaded when first used, so ``import ssme_detect`` stays light (no torch, no Dask).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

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

#: name -> the module it is loaded from on first use
_LAZY: dict[str, str] = {
    "fit_alpha": "ssme_detect.ident.fit",
    "AlphaModel": "ssme_detect.ident.alpha",
    "AlphaStructure": "ssme_detect.ident.alpha",
    "select_indices": "ssme_detect.ident.selection",
    "LinkedModel": "ssme_detect.ident.linked",
    "StateVariableFilter": "ssme_detect.residuals.generators",
    "StateSpaceModel": "ssme_detect.residuals.generators",
    "NPThreshold": "ssme_detect.detect.threshold",
    "CUSUM": "ssme_detect.detect.cusum",
    "SPRT": "ssme_detect.detect.sprt",
    "GLR": "ssme_detect.detect.glr",
    "MEWMA": "ssme_detect.detect.mewma",
    "DetectorBank": "ssme_detect.detect.bank",
    "GaussianShift": "ssme_detect.detect.gaussian",
    "calibrate_rate": "ssme_detect.detect.calibrate",
    "TwoLevelClassifier": "ssme_detect.classify.two_level",
    "NeuralFaultClassifier": "ssme_detect.classify.sklearn_api",
    "identify_plant": "ssme_detect.workflow.model",
    "plant_benchmark": "ssme_detect.bench.plant_benchmark",
    "read_records": "ssme_detect.workflow.records",
    "identify_records": "ssme_detect.workflow.model",
    "calibrate_records": "ssme_detect.workflow.detection",
    "detect_records": "ssme_detect.workflow.detection",
    "run_benchmark": "ssme_detect.bench.benchmark",
    "diagnose_gap": "ssme_detect.gap.diagnosis",
    "Monitor": "ssme_detect.monitor.monitor",
    "Chain": "ssme_detect.monitor.chain",
    "plant_chain": "ssme_detect.monitor.plant",
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from ssme_detect.bench.benchmark import run_benchmark
    from ssme_detect.bench.plant_benchmark import plant_benchmark
    from ssme_detect.classify.sklearn_api import NeuralFaultClassifier
    from ssme_detect.classify.two_level import TwoLevelClassifier
    from ssme_detect.detect.bank import DetectorBank
    from ssme_detect.detect.calibrate import calibrate_rate
    from ssme_detect.detect.cusum import CUSUM
    from ssme_detect.detect.gaussian import GaussianShift
    from ssme_detect.detect.glr import GLR
    from ssme_detect.detect.mewma import MEWMA
    from ssme_detect.detect.sprt import SPRT
    from ssme_detect.detect.threshold import NPThreshold
    from ssme_detect.gap.diagnosis import diagnose_gap
    from ssme_detect.ident.alpha import AlphaModel, AlphaStructure
    from ssme_detect.ident.fit import fit_alpha
    from ssme_detect.ident.linked import LinkedModel
    from ssme_detect.ident.selection import select_indices
    from ssme_detect.monitor.chain import Chain
    from ssme_detect.monitor.monitor import Monitor
    from ssme_detect.monitor.plant import plant_chain
    from ssme_detect.residuals.generators import StateSpaceModel, StateVariableFilter
    from ssme_detect.workflow.detection import calibrate_records, detect_records
    from ssme_detect.workflow.model import identify_plant, identify_records
    from ssme_detect.workflow.records import read_records


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ssme_detect' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "CUSUM",
    "GLR",
    "MEWMA",
    "SPRT",
    "AlphaModel",
    "AlphaStructure",
    "Chain",
    "ConfigError",
    "DataError",
    "DetectorBank",
    "EngineModel",
    "EngineParameters",
    "FaultSpecError",
    "GaussianShift",
    "LinkedModel",
    "Monitor",
    "NPThreshold",
    "NeuralFaultClassifier",
    "Plant",
    "Run",
    "RunBatch",
    "SSMEDetectError",
    "SSMEPlant",
    "Scenario",
    "SensorModel",
    "SimulationError",
    "StateSpaceModel",
    "StateVariableFilter",
    "TwoLevelClassifier",
    "__version__",
    "calibrate_rate",
    "calibrate_records",
    "detect_records",
    "diagnose_gap",
    "fit_alpha",
    "identify_plant",
    "identify_records",
    "plant_benchmark",
    "plant_chain",
    "read_records",
    "run_benchmark",
    "select_indices",
    "simulate",
    "simulate_batch",
    "trim",
]
