"""Converting models saved by ssme-detect 0.1, and describing any artefact file.

:func:`upgrade_artefact` reads a model of the 0.1 two-file format (a JSON document with a
``.npz`` or ``.safetensors`` file beside it; :mod:`ssme_detect.core._legacy`), rebuilds it, so
every field is checked as a freshly loaded model's would be, and saves it as one verified
artefact (:mod:`ssme_detect.core.artefact`). The 0.1 format verified its side file but not its
JSON, so converting is a statement that the JSON is trusted: re-creating the model with
this version is the safer way, and the command line says so.

:func:`describe_artefact` verifies an artefact and reports what it holds, for
``ssme-detect inspect``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError

__all__ = ["describe_artefact", "upgrade_artefact"]


def _linked(doc: dict[str, Any], arrays: dict[str, np.ndarray], where: str) -> Any:
    from ssme_detect.core.artefact import Fields
    from ssme_detect.ident.linked import LinkedModel

    return LinkedModel._from_fields(Fields(doc, arrays, where))


def upgrade_artefact(old: str | Path, new: str | Path) -> tuple[str, Path]:
    """Convert the 0.1 model ``old`` (its ``.json`` file) into the artefact ``new``.

    Returns
    -------
    (str, Path)
        The model's kind (``"linked-model"``, ``"detector"``, ``"classifier"``,
        ``"diagnoser"``) and the file written.

    Raises
    ------
    DataError
        When ``old`` is not a readable 0.1 model, its side file is missing or changed, or
        its content does not describe a valid model.
    ConfigError
        When ``new`` is ``old`` or one of its side files.
    """
    from ssme_detect.core._legacy import read_legacy, side_files
    from ssme_detect.core.artefact import check_artefact_path
    from ssme_detect.core.fileio import check_path

    src, dst = check_path("old", old), check_path("new", new)
    check_artefact_path("new", dst)
    for side in (src, *side_files(src)):
        if dst.resolve() == side.resolve():
            raise ConfigError(f"new must not be the old model's file {str(side)!r}")
    kind, doc, arrays = read_legacy(src)
    where = repr(str(src))
    if kind == "linked-model":
        obj: Any = _linked(doc, arrays, where)
        return kind, obj.save(dst)
    if kind == "detector":
        from ssme_detect.detect.store import detector_from, save_detector

        return kind, save_detector(detector_from(doc, arrays, where), dst)
    if kind == "classifier":
        from ssme_detect.classify.store import classifier_from, save_classifier

        return kind, save_classifier(classifier_from(doc, arrays, where), dst)
    from ssme_detect.ssme.diagnoser_store import diagnoser_from, save_diagnoser

    ldoc = doc.get("linked_model")
    if not isinstance(ldoc, dict):
        raise DataError(f"{where}: the diagnoser's linked model is missing")
    larr = {k.removeprefix("linked."): v for k, v in arrays.items() if k.startswith("linked.")}
    linked = _linked(ldoc, larr, f"the linked model of {where}")
    rest = {k: v for k, v in arrays.items() if not k.startswith("linked.")}
    return kind, save_diagnoser(diagnoser_from(doc, rest, linked, where), dst)


_SCHEMAS = (
    "ssme-detect/linked-model/2",
    "ssme-detect/detector/2",
    "ssme-detect/classifier/2",
    "ssme-detect/classifier/3",
    "ssme-detect/diagnoser/2",
    "ssme-detect/plant-model/1",
    "ssme-detect/plant-detector/1",
    "ssme-detect/monitor-checkpoint/1",
)


def describe_artefact(path: str | Path) -> dict[str, Any]:
    """Verify the artefact at ``path`` and describe it (schema, version, size, arrays).

    Raises
    ------
    DataError
        For a damaged, foreign or 0.1-format file
        (:func:`~ssme_detect.core.artefact.read_artefact`).
    """
    from ssme_detect.core.artefact import read_artefact

    p = Path(path)
    doc, arrays = read_artefact(p, _SCHEMAS)
    return {
        "file": str(p),
        "bytes": p.stat().st_size,
        "schema": doc["schema"],
        "package_version": doc.get("version"),
        "kind": doc.get("kind", str(doc["schema"]).split("/")[1]),
        "arrays": {k: {"shape": list(v.shape), "dtype": v.dtype.name} for k, v in arrays.items()},
        "entries": sorted(k for k in doc if k not in ("schema", "package", "version")),
    }
