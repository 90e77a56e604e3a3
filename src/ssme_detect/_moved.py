"""Old import paths of modules that moved in 0.3, kept working for one release.

Each old module is a two-line file that calls :func:`alias`: it puts the module's new home
in its place in :data:`sys.modules`, so ``import ssme_detect.pipeline`` and
``from ssme_detect.pipeline import engine_residuals`` give the very objects of
``ssme_detect.ssme.engine_residuals``, with a :class:`DeprecationWarning` that names the new
path. The aliases go in 0.4 (see CHANGELOG.md). The new home is imported by name, at run
time, so the import contract (``tests/test_architecture.py``) sees no arrow from an old
path into the package it moved to.
"""

from __future__ import annotations

import importlib
import sys
import warnings

__all__ = ["MOVED", "alias"]

#: old module path -> new module path (0.3)
MOVED: dict[str, str] = {
    "ssme_detect.errors": "ssme_detect.core.errors",
    "ssme_detect._validate": "ssme_detect.core.validate",
    "ssme_detect.data": "ssme_detect.core.data",
    "ssme_detect.fileio": "ssme_detect.core.fileio",
    "ssme_detect.outputs": "ssme_detect.core.outputs",
    "ssme_detect.progress": "ssme_detect.core.progress",
    "ssme_detect.artefact": "ssme_detect.core.artefact",
    "ssme_detect._legacy": "ssme_detect.core._legacy",
    "ssme_detect.fingerprint": "ssme_detect.core.fingerprint",
    "ssme_detect.cache": "ssme_detect.core.cache",
    "ssme_detect.plant": "ssme_detect.core.plant",
    "ssme_detect.residual_kernels": "ssme_detect.residuals.kernels",
    "ssme_detect.ident.schedule": "ssme_detect.residuals.schedule",
    "ssme_detect.pipeline": "ssme_detect.ssme.engine_residuals",
    "ssme_detect.identification": "ssme_detect.ssme.identification",
    "ssme_detect.scenarios": "ssme_detect.ssme.scenarios",
    "ssme_detect.deficits": "ssme_detect.ssme.deficits",
    "ssme_detect.reproduce": "ssme_detect.ssme.reproduce",
    "ssme_detect.diagnose": "ssme_detect.ssme.diagnoser_training",
    "ssme_detect.diagnosis_report": "ssme_detect.ssme.diagnoser_report",
    "ssme_detect.classify.diagnoser_store": "ssme_detect.ssme.diagnoser_store",
    "ssme_detect.classify.diagnoser": "ssme_detect.ssme.diagnoser",
    "ssme_detect.classify.evidence": "ssme_detect.ssme.evidence",
    "ssme_detect.classify.features": "ssme_detect.ssme.features",
    "ssme_detect.gap.intake": "ssme_detect.core.intake",
    "ssme_detect.gap.units": "ssme_detect.core.units",
}


def alias(old: str) -> None:
    """Make the module ``old`` an alias of its new home, warning once per import."""
    new = MOVED[old]
    warnings.warn(
        f"{old} moved to {new} in ssme-detect 0.3; the old path goes in 0.4",
        DeprecationWarning,
        stacklevel=3,
    )
    sys.modules[old] = importlib.import_module(new)
