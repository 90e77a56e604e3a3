"""save_classifier / load_classifier: exact round trip, one verified file, refusals."""

from __future__ import annotations

import hashlib
import json
import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ssme_detect
from ssme_detect.classify import Layout, TwoLevelClassifier, load_classifier, save_classifier
from ssme_detect.classify.store import SCHEMA
from ssme_detect.core.errors import ConfigError, DataError

Windows = Callable[[str, float, int, np.random.Generator], tuple[np.ndarray, np.ndarray]]
NETWORK_NAMES = Layout(("pc", "mr"), ("opov", "fpov")).names


def _as_0_2(doc: dict, schema: str) -> None:  # type: ignore[type-arg]
    """Turn a document of today into what 0.2 wrote: the paper's classifier, no names."""
    params = doc["params"]
    for key in ("severities", "channels", "severities_opov", "severities_fpov"):
        params.pop(key)
    params.update(severities_opov=[45.0, 47.0, 50.0], severities_fpov=[53.0, 57.0, 59.5])
    del doc["channels"], doc["faults"]
    doc["schema"] = schema


def test_round_trip_gives_identical_outputs(
    fitted: TwoLevelClassifier, windows: Windows, tmp_path: Path
) -> None:
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clf.sdm"]  # one file, no temp files
    back = load_classifier(f)
    assert back.get_params() == fitted.get_params()
    assert back.reports_ == fitted.reports_
    assert back.severities_ == fitted.severities_
    for name in NETWORK_NAMES:
        a, b = fitted.networks_[name].state_dict(), back.networks_[name].state_dict()
        assert a.keys() == b.keys()
        assert all(torch.equal(a[k], b[k]) for k in a), name
    rng = np.random.default_rng(21)
    pc, mr = windows("opov", 46.0, 5, rng)
    w = {"pc": pc, "mr": mr}
    np.testing.assert_array_equal(back.predict_proba(w), fitted.predict_proba(w))
    e1, e2 = back.predict_severity(w, "opov"), fitted.predict_severity(w, "opov")
    np.testing.assert_array_equal(e1.estimates["pc"], e2.estimates["pc"])
    np.testing.assert_array_equal(e1.activations["mr"], e2.activations["mr"])
    one = {"pc": pc[0], "mr": mr[0]}
    assert back.classify(one).to_dict() == fitted.classify(one).to_dict()
    assert (back.channels_, back.faults_) == (fitted.channels_, fitted.faults_)


def test_a_0_2_classifier_still_loads(
    fitted: TwoLevelClassifier,
    windows: Windows,
    tmp_path: Path,
    reencode,  # type: ignore[no-untyped-def]
) -> None:
    """Schema 2 (0.2: the paper's Pc/MR classifier, severities as two parameters) loads."""
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    reencode(f, SCHEMA, lambda d, a: _as_0_2(d, "ssme-detect/classifier/2"))
    back = load_classifier(f)
    assert back.channels_ == ("pc", "mr")
    assert back.severities_ == fitted.severities_
    assert back.get_params() == fitted.get_params()
    pc, mr = windows("fpov", 55.0, 4, np.random.default_rng(5))
    w = {"pc": pc, "mr": mr}
    np.testing.assert_array_equal(back.predict_proba(w), fitted.predict_proba(w))


def test_the_file_is_a_verified_safetensors_payload_with_provenance(
    fitted: TwoLevelClassifier, tmp_path: Path
) -> None:
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    raw = f.read_bytes()
    head, _, payload = raw.partition(b"\n")
    tag, digest, size = head.split(b" ")
    assert tag == b"SSMEDETECT-ARTEFACT/1"
    assert hashlib.sha256(payload).hexdigest().encode() == digest
    assert int(size) == len(payload)
    assert payload[:1] != b"\x80"  # not a pickle
    (n,) = struct.unpack("<Q", payload[:8])  # safetensors: u64 header length, JSON header
    header = json.loads(payload[8 : 8 + n])
    assert header["pc.w1"]["dtype"] == "F64"
    assert header["pc.w1"]["shape"] == [20, 200]
    doc = json.loads(header["__metadata__"]["ssme_detect"])
    assert doc["schema"] == SCHEMA
    assert doc["version"] == ssme_detect.__version__
    assert doc["severities"] == {"opov": [45.0, 47.0, 50.0], "fpov": [53.0, 57.0, 59.5]}
    assert doc["params"]["hidden"] == 20
    assert doc["n_inputs"] == 200
    scale = fitted.networks_["mr"].input_scale.item()
    assert doc["networks"]["mr"]["input_scale"] == scale
    assert doc["networks"]["pc-fpov"]["n_outputs"] == 3


def test_an_edited_severity_is_refused(fitted: TwoLevelClassifier, tmp_path: Path) -> None:
    # the case of issue 16: 45.3 deg in the JSON read as 11.5 deg, silently
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    raw = f.read_bytes()
    at = raw.index(b"45.0")
    f.write_bytes(raw[:at] + b"11.5" + raw[at + 4 :])
    with pytest.raises(DataError, match="SHA-256"):
        load_classifier(f)
    with pytest.raises(DataError, match="does not exist"):
        load_classifier(tmp_path / "nothing.sdm")
    f.write_text("{not json")
    with pytest.raises(DataError, match="not an ssme-detect artefact"):
        load_classifier(f)


def test_a_mangled_description_is_a_data_error(
    fitted: TwoLevelClassifier,
    tmp_path: Path,
    reencode,  # type: ignore[no-untyped-def]
) -> None:
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    reencode(f, SCHEMA, lambda d, a: d["networks"]["pc"].update(n_hidden=19))
    with pytest.raises(DataError, match="tensor 'w1' must have shape"):
        load_classifier(f)
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    reencode(f, SCHEMA, lambda d, a: d["networks"].pop("mr-fpov"))
    with pytest.raises(DataError, match="lacks or mangles the entry 'mr-fpov'"):
        load_classifier(f)
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    reencode(f, SCHEMA, lambda d, a: d["severities"].update(opov=[45.0, 47.0]))
    with pytest.raises(DataError, match="sizes do not match"):
        load_classifier(f)
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    reencode(f, SCHEMA, lambda d, a: a.update({"pc.w1": a["pc.w1"] * np.nan}))
    with pytest.raises(DataError, match="non-finite"):
        load_classifier(f)


def test_bad_save_arguments(fitted: TwoLevelClassifier, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"ending in \.sdm"):
        save_classifier(fitted, tmp_path / "clf.json")
    with pytest.raises(ConfigError, match="clf must be a fitted TwoLevelClassifier"):
        save_classifier(TwoLevelClassifier({"a": (1.0, 2.0)}), tmp_path / "clf.sdm")
    with pytest.raises(ConfigError, match="output folder"):
        save_classifier(fitted, tmp_path / "no" / "clf.sdm")
    assert list(tmp_path.iterdir()) == []


def test_loading_onto_cuda_without_cuda_is_a_config_error(
    fitted: TwoLevelClassifier, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    f = save_classifier(fitted, tmp_path / "clf.sdm")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ConfigError, match="device='cuda' was requested"):
        load_classifier(f, device="cuda")


def test_a_0_1_classifier_is_refused_then_upgraded_exactly(
    fitted: TwoLevelClassifier, windows: Windows, tmp_path: Path
) -> None:
    from safetensors.torch import save

    from ssme_detect.core.artefact import LegacyArtefactError, decode_artefact
    from ssme_detect.upgrade import upgrade_artefact

    doc, _ = decode_artefact(save_classifier(fitted, tmp_path / "c.sdm").read_bytes(), SCHEMA)
    tensors = {f"{n}.{k}": v for n, net in fitted.networks_.items()
               for k, v in net.state_dict().items()}  # fmt: skip
    blob = save(tensors, metadata={"schema": "ssme-detect/classifier/1"})
    (tmp_path / "old.safetensors").write_bytes(blob)
    _as_0_2(doc, "ssme-detect/classifier/1")
    doc.update(tensors="old.safetensors", tensors_sha256=hashlib.sha256(blob).hexdigest())
    (tmp_path / "old.json").write_text(json.dumps(doc))
    with pytest.raises(LegacyArtefactError, match="ssme-detect upgrade"):
        load_classifier(tmp_path / "old.json")
    kind, new = upgrade_artefact(tmp_path / "old.json", tmp_path / "new.sdm")
    assert kind == "classifier"
    pc, mr = windows("fpov", 55.0, 4, np.random.default_rng(5))
    w = {"pc": pc, "mr": mr}
    np.testing.assert_array_equal(load_classifier(new).predict_proba(w), fitted.predict_proba(w))


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_any_edited_byte_of_a_classifier_is_refused(
    fitted: TwoLevelClassifier, tmp_path: Path, data: st.DataObject
) -> None:
    blob = bytearray(save_classifier(fitted, tmp_path / "c.sdm").read_bytes())
    i = data.draw(st.integers(0, len(blob) - 1))
    blob[i] ^= data.draw(st.integers(1, 255))
    (tmp_path / "e.sdm").write_bytes(bytes(blob))
    with pytest.raises(DataError):
        load_classifier(tmp_path / "e.sdm")
