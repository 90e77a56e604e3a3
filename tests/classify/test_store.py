"""save_classifier / load_classifier: exact round trip, safetensors not pickle, refusals."""

from __future__ import annotations

import json
import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch

import ssme_detect
from ssme_detect.classify import NETWORK_NAMES, TwoLevelClassifier, load_classifier, save_classifier
from ssme_detect.classify.store import SCHEMA
from ssme_detect.errors import ConfigError, DataError

Windows = Callable[[str, float, int, np.random.Generator], tuple[np.ndarray, np.ndarray]]


def test_round_trip_gives_identical_outputs(
    fitted: TwoLevelClassifier, windows: Windows, tmp_path: Path
) -> None:
    j, _t = save_classifier(fitted, tmp_path / "clf.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "clf.json",
        "clf.safetensors",
    ]  # no temp files
    back = load_classifier(j)
    assert back.get_params() == fitted.get_params()
    assert back.reports_ == fitted.reports_
    assert back.severities_ == fitted.severities_
    for name in NETWORK_NAMES:
        a, b = fitted.networks_[name].state_dict(), back.networks_[name].state_dict()
        assert a.keys() == b.keys()
        assert all(torch.equal(a[k], b[k]) for k in a), name
    rng = np.random.default_rng(21)
    pc, mr = windows("opov", 46.0, 5, rng)
    np.testing.assert_array_equal(back.predict_proba(pc, mr), fitted.predict_proba(pc, mr))
    e1, e2 = back.predict_severity(pc, mr, "opov"), fitted.predict_severity(pc, mr, "opov")
    np.testing.assert_array_equal(e1.pc, e2.pc)
    np.testing.assert_array_equal(e1.activations_mr, e2.activations_mr)
    assert back.classify(pc[0], mr[0]) == fitted.classify(pc[0], mr[0])


def test_files_are_json_and_safetensors_with_provenance(
    fitted: TwoLevelClassifier, tmp_path: Path
) -> None:
    j, t = save_classifier(fitted, tmp_path / "clf.json")
    doc = json.loads(j.read_text())
    assert doc["schema"] == SCHEMA
    assert doc["version"] == ssme_detect.__version__
    assert doc["severities"] == {"opov": [45.0, 47.0, 50.0], "fpov": [53.0, 57.0, 59.5]}
    assert doc["params"]["hidden"] == 20
    assert doc["n_inputs"] == 200
    scale = fitted.networks_["mr"].input_scale.item()
    assert doc["networks"]["mr"]["input_scale"] == scale
    assert doc["networks"]["pc-fpov"]["n_outputs"] == 3
    raw = t.read_bytes()
    assert raw[:1] != b"\x80"  # not a pickle
    (size,) = struct.unpack("<Q", raw[:8])  # safetensors: u64 header length, JSON header
    header = json.loads(raw[8 : 8 + size])
    assert header["pc.w1"]["dtype"] == "F64"
    assert header["pc.w1"]["shape"] == [20, 200]
    assert header["__metadata__"] == {"schema": SCHEMA}


def test_changed_tensors_wrong_schema_and_missing_files_are_refused(
    fitted: TwoLevelClassifier, tmp_path: Path
) -> None:
    j, t = save_classifier(fitted, tmp_path / "clf.json")
    doc = json.loads(j.read_text())
    data = bytearray(t.read_bytes())
    data[-9] ^= 0x55
    t.write_bytes(bytes(data))
    with pytest.raises(DataError, match="SHA-256"):
        load_classifier(j)
    doc["schema"] = "ssme-detect/classifier/0"
    j.write_text(json.dumps(doc))
    with pytest.raises(
        DataError,
        match="must have schema 'ssme-detect/classifier/1'; got 'ssme-detect/classifier/0'",
    ):
        load_classifier(j)
    j.write_text("{not json")
    with pytest.raises(DataError, match="is not valid JSON"):
        load_classifier(j)
    with pytest.raises(DataError, match="does not exist"):
        load_classifier(tmp_path / "nothing.json")
    t.unlink()
    doc["schema"] = SCHEMA
    j.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"tensors file .* is missing"):
        load_classifier(j)


def test_a_mangled_description_is_a_data_error(fitted: TwoLevelClassifier, tmp_path: Path) -> None:
    j, _ = save_classifier(fitted, tmp_path / "clf.json")
    doc = json.loads(j.read_text())
    doc["networks"]["pc"]["n_hidden"] = 19  # shapes no longer match the tensors
    j.write_text(json.dumps(doc))
    with pytest.raises(DataError, match="does not describe a classifier"):
        load_classifier(j)
    del doc["networks"]["mr-fpov"]
    j.write_text(json.dumps(doc))
    with pytest.raises(DataError, match="lacks or mangles the entry 'mr-fpov'"):
        load_classifier(j)


def test_bad_save_arguments(fitted: TwoLevelClassifier, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"path must end in \.json"):
        save_classifier(fitted, tmp_path / "clf.st")
    with pytest.raises(ConfigError, match="clf must be a fitted TwoLevelClassifier"):
        save_classifier(TwoLevelClassifier(), tmp_path / "clf.json")
    with pytest.raises(ConfigError, match="output folder"):
        save_classifier(fitted, tmp_path / "no" / "clf.json")
    assert list(tmp_path.iterdir()) == []


def test_loading_onto_cuda_without_cuda_is_a_config_error(
    fitted: TwoLevelClassifier, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    j, _ = save_classifier(fitted, tmp_path / "clf.json")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ConfigError, match="device='cuda' was requested"):
        load_classifier(j, device="cuda")
