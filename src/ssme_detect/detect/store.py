"""Saving and loading calibrated detectors: one verified artefact file, never pickle.

:func:`save_detector` writes one artefact (:mod:`ssme_detect.core.artefact`, suffix ``.sdm``):
the detector kind and its scalar settings as the JSON document, covariances, shifts and
signatures as arrays, the whole file covered by its SHA-256. :func:`load_detector`
verifies every byte, then rebuilds the detector, and refuses a damaged, foreign or
malformed file with a :class:`~ssme_detect.core.errors.DataError`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.artefact import Fields, read_artefact, write_artefact
from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect.base import SequentialDetector
from ssme_detect.detect.cusum import CUSUM
from ssme_detect.detect.gaussian import GaussianShift
from ssme_detect.detect.glr import GLR
from ssme_detect.detect.mewma import MEWMA
from ssme_detect.detect.sprt import SPRT
from ssme_detect.detect.threshold import NPThreshold

__all__ = ["SCHEMA", "detector_document", "detector_from", "load_detector", "save_detector"]

SCHEMA = "ssme-detect/detector/2"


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
    if isinstance(det, MEWMA):
        return (
            {"kind": "mewma", "lam": det.lam, "h": det.h, "restart": det.restart},
            {"cov": det.cov},
        )
    raise ConfigError(f"cannot save a detector of type {type(det).__name__}")


def detector_document(det: SequentialDetector) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The document and arrays that describe ``det`` (what :func:`detector_from` reads)."""
    return _describe(det)


def _shift(f: Fields) -> GaussianShift:
    return GaussianShift(f.array("nu", ndim=1), f.array("cov", ndim=2))


_KINDS = ("cusum", "sprt", "np", "glr", "mewma")


def _build(f: Fields) -> SequentialDetector:
    kind = f.value("kind", str, lambda k: k in _KINDS, expected=f"one of {list(_KINDS)}")
    flag = lambda key: f.value(key, bool)  # noqa: E731
    num = lambda key: f.value(key, float)  # noqa: E731
    if kind == "cusum":
        return CUSUM(_shift(f), num("h"), two_sided=flag("two_sided"), restart=flag("restart"))
    if kind == "sprt":
        upper = num("upper") if f.doc.get("upper") is not None else None
        return SPRT(
            _shift(f),
            num("alpha"),
            num("beta"),
            two_sided=flag("two_sided"),
            restart=flag("restart"),
            upper=upper,
        )
    if kind == "np":
        return NPThreshold(
            f.array("cov", ndim=2),
            num("alpha"),
            mode=f.value("mode", str),
            threshold=f.array("threshold"),
        )
    if kind == "mewma":
        return MEWMA(f.array("cov", ndim=2), num("lam"), num("h"), restart=flag("restart"))
    return GLR(
        f.array("cov", ndim=2),
        num("threshold"),
        window=f.value("window", int, lambda w: w >= 1, expected="an integer >= 1"),
        signature=f.array("signature", ndim=3),
        restart=flag("restart"),
    )


def save_detector(det: SequentialDetector, path: str | Path) -> Path:
    """Write a calibrated detector to one artefact file (suffix ``.sdm``), atomically.

    Returns
    -------
    Path
        The file written.
    """
    doc, arrays = _describe(det)
    return write_artefact(
        path, SCHEMA, doc, {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}
    )


def load_detector(path: str | Path) -> SequentialDetector:
    """Read a detector written by :func:`save_detector`; DataError on anything amiss."""
    doc, arrays = read_artefact(path, SCHEMA)
    return detector_from(doc, arrays, repr(str(path)))


def detector_from(
    doc: dict[str, Any], arrays: dict[str, np.ndarray], where: str
) -> SequentialDetector:
    """The detector a verified document and its arrays describe (DataError if invalid)."""
    try:
        return _build(Fields(doc, arrays, where))
    except ConfigError as exc:
        raise DataError(f"{where} holds an invalid detector: {exc}") from None
