"""Saving and loading a fitted :class:`TwoLevelClassifier`: one verified artefact file.

:func:`save_classifier` writes one artefact (:mod:`ssme_detect.core.artefact`, suffix ``.sdm``),
atomically:

- its arrays are the state dict of every network (weights, biases, input mean and
  scale), named ``"<network>.<entry>"`` such as ``"pc-opov.w1"``;
- its JSON document holds the schema version, package version, hyper-parameters, the
  channels, fault classes and their training severities, network shapes and input
  scales, and the training reports.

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
from ssme_detect.classify.levels import Layout
from ssme_detect.classify.training import TrainReport
from ssme_detect.classify.two_level import PAPER_CHANNELS, TwoLevelClassifier
from ssme_detect.core.errors import ConfigError, DataError

__all__ = ["SCHEMA", "SCHEMAS", "classifier_from", "load_classifier", "save_classifier"]

#: The schema written: channels, fault classes and severities named in the document.
SCHEMA = "ssme-detect/classifier/3"
#: The schemas read: 2 is the paper's classifier of 0.2 (Pc and MR, the two valves).
SCHEMAS = ("ssme-detect/classifier/2", SCHEMA)  # 0.1's ("/1") via ``ssme-detect upgrade``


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
    params = clf.get_params()
    if params["severities"] is not None:
        params["severities"] = {str(k): list(v) for k, v in params["severities"].items()}
    doc = {
        "kind": "two-level-classifier",
        "params": params,
        "n_inputs": clf.n_inputs_,
        "channels": list(clf.channels_),
        "faults": list(clf.faults_),
        "severities": {k: list(v) for k, v in clf.severities_.items()},
        "networks": {
            name: {**network_spec(net), "training": asdict(clf.reports_[name])}
            for name, net in clf.networks_.items()
        },
    }
    return write_bundle(path, SCHEMA, doc, tensors)


def load_classifier(path: str | Path, *, device: str = "cpu") -> TwoLevelClassifier:
    """Read what :func:`save_classifier` wrote; raise DataError on anything amiss.

    Files of 0.2 (schema ``ssme-detect/classifier/2``, the paper's Pc/MR classifier) load
    as the same classifier with its channels and faults named.

    Parameters
    ----------
    path
        The artefact file.
    device
        Where the networks are placed ("cpu" or "cuda"), whatever device they were
        trained on; it becomes the loaded classifier's ``device`` parameter.
    """
    check_device(device)
    doc, arrays = read_bundle(path, SCHEMAS)
    return classifier_from(doc, arrays, repr(str(path)), device=device)


def _layout(doc: dict[str, Any], params: dict[str, Any]) -> tuple[Layout, dict[str, Any]]:
    """The network layout and the severities a document describes (schema 2 or 3)."""
    if doc.get("schema") != SCHEMA:  # 0.1 and 0.2: the paper's classifier only
        severities = {v: tuple(doc["severities"][v]) for v in ("opov", "fpov")}
        channels: tuple[str, ...] = PAPER_CHANNELS
        for key in ("severities_opov", "severities_fpov"):
            params.pop(key, None)
        params["severities"], params["channels"] = severities, None
    else:
        faults = [str(f) for f in doc["faults"]]  # the order (JSON objects are sorted)
        if set(faults) != set(doc["severities"]):
            raise DataError("its faults do not match its severities")
        severities = {f: tuple(doc["severities"][f]) for f in faults}
        channels = tuple(str(c) for c in doc["channels"])
        given = params.get("severities")
        if given is not None:
            params["severities"] = {f: tuple(given[f]) for f in faults}
        for key in ("channels", "severities_opov", "severities_fpov"):
            if isinstance(params.get(key), list):
                params[key] = tuple(params[key])
    return Layout(channels, tuple(severities)), severities


def classifier_from(
    doc: dict[str, Any], tensors: Mapping[str, Any], where: str, *, device: str = "cpu"
) -> TwoLevelClassifier:
    """The classifier a verified document and its tensors describe (DataError if not)."""
    dev = check_device(device)
    try:
        params = dict(doc["params"])
        layout, severities = _layout(doc, params)
        specs = {name: doc["networks"][name] for name in layout.names}
    except (KeyError, TypeError, ValueError, DataError) as exc:
        raise DataError(f"{where} lacks or mangles the entry {exc}") from None
    params["device"] = device
    try:
        clf = TwoLevelClassifier(**params)
        networks = {name: network_from(name, specs[name], tensors) for name in layout.names}
        reports = {name: TrainReport(**specs[name]["training"]) for name in layout.names}
        clf._set_fitted(
            layout, severities, {name: net.to(dev) for name, net in networks.items()}, reports
        )
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise DataError(f"{where} does not describe a classifier: {exc}") from None
    n_in = {net.n_inputs for net in networks.values()}
    sizes_ok = all(
        networks[f"{c}-{v}"].n_outputs == len(severities[v])
        for c in layout.channels
        for v in layout.faults
    ) and all(networks[c].n_outputs == len(layout.faults) for c in layout.channels)
    if len(n_in) != 1 or not sizes_ok:
        raise DataError(
            f"{where} does not describe a classifier: its networks' sizes do not match "
            "each other or its training severities"
        )
    return clf
