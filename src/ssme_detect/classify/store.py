"""Saving and loading a fitted :class:`TwoLevelClassifier`: JSON plus safetensors.

:func:`save_classifier` writes two files beside each other, each atomically (a
temporary file in the same folder moved into place with :func:`os.replace`, through
:func:`ssme_detect.fileio.atomic_write`):

- ``<name>.safetensors``: the state dict of every network (weights, biases, input mean
  and scale), tensors named ``"<network>.<entry>"`` such as ``"pc-opov.w1"``;
- ``<name>.json``: schema version, package version, hyper-parameters, training
  severities, network shapes and input scales, training reports, and the SHA-256 of the
  tensors file, so a tensors file changed or taken from another model is refused.

Nothing is pickled: safetensors holds raw little-endian arrays behind a JSON header.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from ..errors import ConfigError, DataError
from ._bundle import network_from, network_spec, read_bundle, write_bundle
from ._checks import check_device
from .levels import NETWORK_NAMES
from .training import TrainReport
from .two_level import TwoLevelClassifier

__all__ = ["SCHEMA", "load_classifier", "save_classifier"]

SCHEMA = "ssme-detect/classifier/1"

_TUPLE_PARAMS = ("severities_opov", "severities_fpov")


def save_classifier(clf: TwoLevelClassifier, path: str | Path) -> tuple[Path, Path]:
    """Save a fitted classifier as ``path`` (JSON) and ``<stem>.safetensors`` beside it.

    Returns
    -------
    (Path, Path)
        The JSON file and the tensors file.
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
        The JSON file.
    device
        Where the networks are placed ("cpu" or "cuda"), whatever device they were
        trained on; it becomes the loaded classifier's ``device`` parameter.
    """
    dev = check_device(device)
    p = Path(path)
    doc, tensors = read_bundle(p, SCHEMA)
    try:
        params = dict(doc["params"])
        specs = {name: doc["networks"][name] for name in NETWORK_NAMES}
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"model file {str(p)!r} lacks or mangles the entry {exc}") from None

    for key in _TUPLE_PARAMS:
        if key in params:
            params[key] = tuple(params[key])
    params["device"] = device
    try:
        clf = TwoLevelClassifier(**params)
        networks = {name: network_from(name, specs[name], tensors) for name in NETWORK_NAMES}
        reports = {name: TrainReport(**specs[name]["training"]) for name in NETWORK_NAMES}
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise DataError(f"model file {str(p)!r} does not describe a classifier: {exc}") from None
    clf._set_fitted({name: net.to(dev) for name, net in networks.items()}, reports)
    return clf
