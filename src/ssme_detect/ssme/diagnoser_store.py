"""Saving and loading a fitted :class:`~ssme_detect.ssme.diagnoser.FaultDiagnoser`.

:func:`save_diagnoser` writes one artefact file (:mod:`ssme_detect.core.artefact`, suffix
``.sdm``): the mode network, every ensemble member, the feature scaling, the gate's means
and precision and the front end's covariance as arrays; everything else as the JSON
document; and the linked model the diagnoser inverts embedded whole, as the bytes of its
own artefact (array ``linked.artefact``), verified again when it is read. Nothing is
pickled and nothing refers to another file.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ssme_detect.classify._bundle import network_from, network_spec, read_bundle, write_bundle
from ssme_detect.classify.ensemble import SeverityEnsemble
from ssme_detect.classify.openset import MahalanobisGate
from ssme_detect.classify.training import TrainReport
from ssme_detect.classify.windows import AlarmWindows
from ssme_detect.core.artefact import Fields
from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.diagnoser import FaultDiagnoser

__all__ = ["SCHEMA", "load_diagnoser", "save_diagnoser"]

SCHEMA = "ssme-detect/diagnoser/2"
_PARAMS = (
    "seed", "hidden", "epochs", "weight_decay", "lr", "gate_alpha", "interval_alpha",
    "n_members",
)  # fmt: skip


def save_diagnoser(diag: FaultDiagnoser, path: str | Path) -> Path:
    """Save ``diag`` as one artefact file (suffix ``.sdm``); return its path."""
    if not isinstance(diag, FaultDiagnoser) or not hasattr(diag, "network_"):
        raise ConfigError(f"diag must be a fitted FaultDiagnoser; got {type(diag).__name__}")
    t: dict[str, torch.Tensor] = {f"mode.{k}": v for k, v in diag.network_.state_dict().items()}
    arrays = {
        "feature_mean": diag.feature_mean_,
        "feature_sd": diag.feature_sd_,
        "gate_means": diag.gate_.means_,
        "gate_precision": diag.gate_.precision_,
        "gate_classes": diag.gate_.classes_.astype(np.float64),
        "front_cov": diag.front_end_.cov,
    }
    t.update(
        {f"array.{k}": torch.as_tensor(np.asarray(v, dtype=np.float64)) for k, v in arrays.items()}
    )
    ensembles: dict[str, Any] = {}
    for mode, ens in diag.ensembles_.items():
        for k, net in enumerate(ens.members_):
            t.update({f"sev.{mode}.{k}.{key}": v for key, v in net.state_dict().items()})
        ensembles[mode] = {
            "params": {
                a: getattr(ens, a)
                for a in ("n_members", "hidden", "epochs", "weight_decay", "alpha", "seed")
            },
            "offset": ens.offset_,
            "scale": ens.scale_,
            "spread_floor": ens.spread_floor_,
            "quantile": ens.quantile_,
            "members": [network_spec(net) for net in ens.members_],
            "range": list(diag.ranges_[mode]),
        }
    fe = diag.front_end_
    doc = {
        "kind": "fault-diagnoser",
        "params": {a: getattr(diag, a) for a in _PARAMS},
        "modes": list(diag.modes_),
        "units": diag.units_,
        "mode_network": {**network_spec(diag.network_), "training": asdict(diag.report_)},
        "gate": {"alpha": diag.gate_.alpha, "threshold": diag.gate_.threshold_},
        "front_end": {
            "threshold": fe.threshold,
            "glr_window": fe.glr.window,
            "length": fe.length,
            "lead": fe.lead,
            "delay": fe.delay,
        },
        "ensembles": ensembles,
        "signed": sorted(diag.signed_),
    }
    linked = np.frombuffer(diag.linked_.to_bytes(), dtype=np.uint8)
    return write_bundle(path, SCHEMA, doc, t, {"linked.artefact": linked})


def load_diagnoser(path: str | Path) -> FaultDiagnoser:
    """Read what :func:`save_diagnoser` wrote; DataError on anything amiss."""
    doc, arrays = read_bundle(path, SCHEMA)
    where = repr(str(path))
    blob = arrays.get("linked.artefact")
    if blob is None or blob.dtype != np.uint8 or blob.ndim != 1:
        raise DataError(f"{where} lacks its linked model (array 'linked.artefact')")
    linked = LinkedModel.from_bytes(blob.tobytes(), where=f"the linked model in {where}")
    return diagnoser_from(doc, arrays, linked, where)


_INT = "an integer"
_POS = "a number > 0"


def _params(f: Fields, key: str, spec: dict[str, tuple[type, Any, str]]) -> dict[str, Any]:
    """The entries ``key.<name>`` of ``spec`` (name -> kind, check, what), each checked."""
    f.raw(key, dict)
    return {n: f.value(f"{key}.{n}", kind, check, expected=what)
            for n, (kind, check, what) in spec.items()}  # fmt: skip


_UNIT = (float, lambda v: 0.0 < v < 1.0, "a number in (0, 1)")
_DIAG_PARAMS: dict[str, tuple[type, Any, str]] = {
    "seed": (int, lambda v: 0 <= v < 2**32, "an integer in [0, 2**32)"),
    "hidden": (int, lambda v: 1 <= v <= 100_000, _INT + " in [1, 100000]"),
    "epochs": (int, lambda v: v >= 1, _INT + " >= 1"),
    "weight_decay": (float, lambda v: v >= 0, "a number >= 0"),
    "lr": (float, lambda v: v > 0, _POS),
    "gate_alpha": _UNIT,
    "interval_alpha": _UNIT,
    "n_members": (int, lambda v: v >= 2, _INT + " >= 2"),
}
_ENS_PARAMS: dict[str, tuple[type, Any, str]] = {
    "n_members": (int, lambda v: v >= 2, _INT + " >= 2"),
    "hidden": (int, lambda v: 1 <= v <= 100_000, _INT + " in [1, 100000]"),
    "epochs": (int, lambda v: v >= 1, _INT + " >= 1"),
    "weight_decay": (float, lambda v: v >= 0, "a number >= 0"),
    "alpha": _UNIT,
    "seed": (int, lambda v: 0 <= v < 2**32, "an integer in [0, 2**32)"),
}


def diagnoser_from(
    doc: dict[str, Any], arrays: dict[str, np.ndarray], linked: LinkedModel, where: str
) -> FaultDiagnoser:
    """The diagnoser a verified document, its arrays and its linked model describe.

    Every entry is checked for its type and range and every array for its dtype and
    finiteness (:class:`~ssme_detect.core.artefact.Fields`); the sizes that must agree are
    checked together at the end. Anything else is a :class:`DataError`.
    """
    f = Fields(doc, {k.removeprefix("array."): v for k, v in arrays.items()}, where)
    t = arrays
    try:
        diag = FaultDiagnoser(**_params(f, "params", _DIAG_PARAMS))
        diag.modes_ = f.strings("modes")
        units = f.raw("units", dict)
        if not all(isinstance(v, str) for v in units.values()):
            raise DataError(f"{where}: entry 'units' must map modes to unit names")
        diag.units_ = dict(units)
        diag.linked_ = linked
        fe = _params(f, "front_end", {
            "threshold": (float, lambda v: v > 0, _POS),
            "glr_window": (int, lambda v: 1 <= v <= 100_000, _INT + " in [1, 100000]"),
            "length": (int, lambda v: 1 <= v <= 100_000, _INT + " in [1, 100000]"),
            "lead": (int, lambda v: v >= 0, _INT + " >= 0"),
            "delay": (int, lambda v: v >= 0, _INT + " >= 0"),
        })  # fmt: skip
        diag.front_end_ = AlarmWindows(
            f.array("front_cov", ndim=2), fe["threshold"], glr_window=fe["glr_window"],
            length=fe["length"], lead=fe["lead"], delay=fe["delay"],
        )  # fmt: skip
        diag.feature_mean_ = np.array(f.array("feature_mean", ndim=1))
        diag.feature_sd_ = np.array(f.array("feature_sd", ndim=1))
        spec = f.raw("mode_network", dict)
        diag.network_ = network_from("mode", spec, t)
        diag.report_ = TrainReport(**f.raw("mode_network.training", dict))
        gate = MahalanobisGate(f.value("gate.alpha", *_UNIT[:2], expected=_UNIT[2]))
        gate.classes_ = np.array(f.array("gate_classes", ndim=1)).astype(np.int64)
        gate.means_ = np.array(f.array("gate_means", ndim=2))
        gate.precision_ = np.array(f.array("gate_precision", ndim=2))
        gate.threshold_ = f.value("gate.threshold", float)
        diag.gate_ = gate
        diag.ensembles_, diag.ranges_ = {}, {}
        for mode in f.raw("ensembles", dict):
            key = f"ensembles.{mode}"
            ens = SeverityEnsemble(**_params(f, f"{key}.params", _ENS_PARAMS))
            ens.offset_ = f.value(f"{key}.offset", float)
            ens.scale_ = f.value(f"{key}.scale", float, lambda v: v > 0, expected=_POS)
            ens.spread_floor_ = f.value(f"{key}.spread_floor", float, lambda v: v >= 0,
                                        expected="a number >= 0")  # fmt: skip
            ens.quantile_ = f.value(f"{key}.quantile", float)
            members = f.raw(f"{key}.members", list)
            ens.members_ = [network_from(f"sev.{mode}.{k}", s, t) for k, s in enumerate(members)]
            lo_hi = f.raw(f"{key}.range", list)
            if len(lo_hi) != 2 or not all(
                isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v)
                for v in lo_hi
            ) or lo_hi[0] > lo_hi[1]:  # fmt: skip
                raise DataError(f"{where}: entry '{key}.range' must be [low, high]")
            diag.ensembles_[mode] = ens
            diag.ranges_[mode] = (float(lo_hi[0]), float(lo_hi[1]))
        signed = f.raw("signed", list)
        if not all(isinstance(m, str) for m in signed):
            raise DataError(f"{where}: entry 'signed' must be a list of modes")
        diag.signed_ = set(signed)
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
        if isinstance(exc, DataError):
            raise
        raise DataError(f"{where} does not describe a diagnoser: {exc}") from None
    _check_consistent(diag, where)
    return diag


def _check_consistent(diag: FaultDiagnoser, where: str) -> None:
    """Sizes that must agree, so a loaded diagnoser cannot fail deep inside a call."""
    k = len(diag.modes_)
    n_feat = diag.feature_mean_.shape[0] if diag.feature_mean_.ndim == 1 else -1
    ok = (
        k >= 1
        and diag.network_.n_outputs == k
        and diag.network_.n_inputs == n_feat
        and diag.feature_sd_.shape == (n_feat,)
        and bool(np.all(diag.feature_sd_ > 0))
        and diag.gate_.means_.ndim == 2
        and diag.gate_.means_.shape[1] == diag.gate_.precision_.shape[0]
        and diag.gate_.precision_.shape == (diag.gate_.means_.shape[1],) * 2
        and set(diag.ensembles_) <= set(diag.modes_)
        and all(np.isfinite(v) for v in (diag.gate_.threshold_,))
    )
    if not ok:
        raise DataError(f"{where} does not describe a diagnoser: its parts' sizes disagree")
