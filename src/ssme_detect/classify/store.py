"""Saving and loading a fitted :class:`TwoLevelClassifier`: one verified artefact file.

:func:`save_classifier` writes one artefact (:mod:`ssme_detect.core.artefact`, suffix ``.sdm``),
atomically:

- its arrays are the state dict of every network (weights, biases, input mean and
  scale), named ``"<network>.<entry>"`` such as ``"pc-opov.w1"``;
- its JSON document holds the schema version, package version, hyper-parameters,
  training severities, network shapes and input scales, and the training reports.

The SHA-256 in the file's header covers every byte, the document included, and is
checked before anything is parsed. Nothing is pickled: the payload is safetensors, raw
little-endian arrays behind a JSON header.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ssme_detect.classify._bundle import network_from, network_spec, read_bundle, write_bundle
from ssme_detect.classify._checks import check_device
from ssme_detect.classify.levels import NETWORK_NAMES
from ssme_detect.classify.training import TrainReport
from ssme_detect.classify.two_level import TwoLevelClassifier
from ssme_detect.core.errors import ConfigError, DataError

__all__ = ["SCHEMA", "classifier_from", "load_classifier", "save_classifier"]

SCHEMA = "ssme-detect/classifier/2"

_TUPLE_PARAMS = ("severities_opov", "severities_fpov")


def save_classifier(clf: TwoLevelClassifier, path: str | Path) -> Path:
    """Save a fitted classifier as one artefact file (suffix ``.sdm``), atomically.

    Returns
    -------
    Path
        The file written.
    """
    if not isinstance(clf, TwoLevelClassifier) or not hasattr(clf, "networks_"):
        raise ConfigError(f"clf must be a fitted TwoLevelClassifier; got {type(clf).__name__}")
    tensors = {
        f"{name}.{key}": value
        for name, net in clf.networks_.items()
        for key, value in net.state_dict().items()
    }
    doc = {
        "kind": "two-level-classifier",
        "params": clf.get_params(),
        "n_inputs": clf.n_inputs_,
        "severities": clf.severities_,
        "networks": {
            name: {**network_spec(net), "training": asdict(clf.reports_[name])}
            for name, net in clf.networks_.items()
        },
    }
    return write_bundle(path, SCHEMA, doc, tensors)


def load_classifier(path: str | Path, *, device: str = "cpu") -> TwoLevelClassifier:
    """Read what :func:`save_classifier` wrote; raise DataError on anything amiss.

    Parameters
    ----------
    path
        The artefact file.
    device
        Where the networks are placed ("cpu" or "cuda"), whatever device they were
        trained on; it becomes the loaded classifier's ``device`` parameter.
    """
    check_device(device)
    doc, arrays = read_bundle(path, SCHEMA)
    return classifier_from(doc, arrays, repr(str(path)), device=device)


def classifier_from(
    doc: dict[str, Any], tensors: Mapping[str, Any], where: str, *, device: str = "cpu"
) -> TwoLevelClassifier:
    """The classifier a verified document and its tensors describe (DataError if not)."""
    dev = check_device(device)
    try:
        params = dict(doc["params"])
        specs = {name: doc["networks"][name] for name in NETWORK_NAMES}
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{where} lacks or mangles the entry {exc}") from None
    for key in _TUPLE_PARAMS:
        if isinstance(params.get(key), list):
            params[key] = tuple(params[key])
    params["device"] = device
    try:
        clf = TwoLevelClassifier(**params)
        networks = {name: network_from(name, specs[name], tensors) for name in NETWORK_NAMES}
        reports = {name: TrainReport(**specs[name]["training"]) for name in NETWORK_NAMES}
        clf._set_fitted({name: net.to(dev) for name, net in networks.items()}, reports)
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise DataError(f"{where} does not describe a classifier: {exc}") from None
    n_in = {net.n_inputs for net in networks.values()}
    sizes_ok = all(
        networks[f"{c}-{v}"].n_outputs == len(clf.severities_[v])
        for c in ("pc", "mr")
        for v in ("opov", "fpov")
    ) and all(networks[c].n_outputs == 2 for c in ("pc", "mr"))
    if len(n_in) != 1 or not sizes_ok:
        raise DataError(
            f"{where} does not describe a classifier: its networks' sizes do not match "
            "each other or its training severities"
        )
    return clf
