"""Saving and loading calibrated detectors: JSON plus arrays, never pickle.

:func:`save_detector` writes ``<name>.json`` (schema version, detector kind, scalar
settings, SHA-256 of the arrays) and ``<name>.npz`` beside it (covariances, shifts,
signatures); :func:`load_detector` rebuilds the detector and refuses a malformed or
tampered file.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, DataError
from ..fileio import load_json_arrays, save_json_arrays
from .base import SequentialDetector
from .cusum import CUSUM
from .gaussian import GaussianShift
from .glr import GLR
from .sprt import SPRT
from .threshold import NPThreshold

__all__ = ["SCHEMA", "load_detector", "save_detector"]

SCHEMA = "ssme-detect/detector/1"


def _describe(det: SequentialDetector) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    if isinstance(det, CUSUM):
        return (
            {"kind": "cusum", "h": det.h, "two_sided": det.two_sided, "restart": det.restart},
            {"nu": det.shift.nu, "cov": det.shift.cov},
        )
    if isinstance(det, SPRT):
        return (
            {
                "kind": "sprt",
                "alpha": det.alpha,
                "beta": det.beta,
                "upper": det.upper,
                "two_sided": det.two_sided,
                "restart": det.restart,
            },
            {"nu": det.shift.nu, "cov": det.shift.cov},
        )
    if isinstance(det, NPThreshold):
        return (
            {"kind": "np", "alpha": det.alpha, "mode": det.mode},
            {"cov": det._chol @ det._chol.T, "threshold": np.asarray(det.threshold)},
        )
    if isinstance(det, GLR):
        sig = np.einsum("pk,ikq->ipq", det._chol, det._w)  # G_i = L W_i
        return (
            {
                "kind": "glr",
                "threshold": det.threshold,
                "window": det.window,
                "restart": det.restart,
            },
            {"cov": det._chol @ det._chol.T, "signature": sig},
        )
    raise ConfigError(f"cannot save a detector of type {type(det).__name__}")


_BUILD: dict[str, Callable[[dict[str, Any], dict[str, np.ndarray]], SequentialDetector]] = {
    "cusum": lambda d, a: CUSUM(
        GaussianShift(a["nu"], a["cov"]),
        float(d["h"]),
        two_sided=bool(d["two_sided"]),
        restart=bool(d["restart"]),
    ),
    "sprt": lambda d, a: SPRT(
        GaussianShift(a["nu"], a["cov"]),
        float(d["alpha"]),
        float(d["beta"]),
        two_sided=bool(d["two_sided"]),
        restart=bool(d["restart"]),
        upper=float(d["upper"]) if "upper" in d else None,
    ),
    "np": lambda d, a: NPThreshold(
        a["cov"], float(d["alpha"]), mode=str(d["mode"]), threshold=a["threshold"]
    ),
    "glr": lambda d, a: GLR(
        a["cov"],
        float(d["threshold"]),
        window=int(d["window"]),
        signature=a["signature"],
        restart=bool(d["restart"]),
    ),
}


def save_detector(det: SequentialDetector, path: str | Path) -> tuple[Path, Path]:
    """Write a calibrated detector to ``path`` (``.json``) and the arrays beside it."""
    doc, arrays = _describe(det)
    return save_json_arrays(path, {"schema": SCHEMA, **doc}, arrays)


def load_detector(path: str | Path) -> SequentialDetector:
    """Read a detector written by :func:`save_detector`."""
    doc, arrays = load_json_arrays(path, SCHEMA)
    kind = doc.get("kind")
    if kind not in _BUILD:
        raise DataError(f"detector file {str(path)!r} has unknown kind {kind!r}")
    try:
        return _BUILD[kind](doc, {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()})
    except KeyError as exc:
        raise DataError(f"detector file {str(path)!r} lacks {exc}") from None
    except ConfigError as exc:
        raise DataError(f"detector file {str(path)!r} holds an invalid detector: {exc}") from None
