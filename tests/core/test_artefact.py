"""The artefact format: every byte verified before parsing, hostile content refused, 0.1 files.

Issue 16: editing a saved detector's JSON (``h`` 5 -> 1e9), a classifier's severities or a
linked model's ``dt`` loaded silently, because the digest covered only the arrays. Now any
change of any byte of any artefact makes loading fail with the package's DataError. The
exhaustive test flips every byte of a detector file in turn; the hypothesis tests edit,
truncate and extend the linked model and the diagnoser (with its embedded linked model) at
random positions, and replace document entries with arbitrary JSON under a recomputed
(valid) digest, which the loaders' own field checks must refuse.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ssme_detect.core.artefact import (
    HEADER,
    LegacyArtefactError,
    decode_artefact,
    encode_artefact,
    read_artefact,
    write_artefact,
)
from ssme_detect.core.cache import SHIPPED
from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect import CUSUM, GLR, GaussianShift, load_detector, save_detector
from ssme_detect.detect.store import SCHEMA as DETECTOR_SCHEMA
from ssme_detect.ident.linked import SCHEMA as LINKED_SCHEMA
from ssme_detect.ident.linked import LinkedModel
from ssme_detect.ssme.diagnoser_store import load_diagnoser

COV = np.array([[1.5, 0.2], [0.2, 0.8]])
FIXTURE = HealthCheck.function_scoped_fixture  # tmp_path is only written to, per example


def _detector_file(tmp: Path) -> Path:
    return save_detector(CUSUM(GaussianShift(np.array([0.7, -0.4]), COV), 4.2), tmp / "d.sdm")


def test_format_round_trip_and_header() -> None:
    arrays = {"a": np.arange(6.0).reshape(2, 3), "i": np.array([1, 2], dtype=np.int64)}
    blob = encode_artefact("ssme-detect/test/1", {"x": 1.5, "names": ["p", "q"]}, arrays)
    head, _, payload = blob.partition(b"\n")
    assert head.startswith(HEADER + b" ")
    assert head.split(b" ")[1] == hashlib.sha256(payload).hexdigest().encode()
    doc, back = decode_artefact(blob, "ssme-detect/test/1")
    assert (doc["x"], doc["names"]) == (1.5, ["p", "q"])
    assert (doc["schema"], doc["package"]) == ("ssme-detect/test/1", "ssme-detect")
    np.testing.assert_array_equal(back["a"], arrays["a"])
    assert back["i"].dtype == np.int64
    with pytest.raises(DataError, match="holds 'ssme-detect/test/1', not 'other/1'"):
        decode_artefact(blob, "other/1")


def test_encoding_refuses_what_it_cannot_store() -> None:
    with pytest.raises(ConfigError, match="not plain JSON"):
        encode_artefact("s/x/1", {"x": object()}, {})
    with pytest.raises(ConfigError, match="must have one of the dtypes"):
        encode_artefact("s/x/1", {}, {"s": np.array(["a", "b"])})


def test_every_single_byte_edit_of_a_detector_is_refused(tmp_path: Path) -> None:
    blob = _detector_file(tmp_path).read_bytes()
    target = tmp_path / "edited.sdm"
    for i in range(len(blob)):
        edited = bytearray(blob)
        edited[i] ^= 0x01  # the smallest change a byte can have
        target.write_bytes(bytes(edited))
        with pytest.raises(DataError):
            load_detector(target)
    assert len(blob) > 400  # the header, the document and the arrays: every part was edited
    assert b"__metadata__" in blob


def _shipped(kind: str) -> Path:
    files = sorted(SHIPPED.glob(f"{kind}-*.sdm"))
    assert len(files) == 1, f"one shipped {kind} expected in {SHIPPED}, found {files}"
    return files[0]


LOADERS: dict[str, Any] = {"linked": LinkedModel.load, "diagnoser": load_diagnoser}


@pytest.mark.parametrize("kind", sorted(LOADERS))
@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_random_edits_truncations_and_extensions_are_refused(
    kind: str, data: st.DataObject, tmp_path: Path
) -> None:
    blob = _shipped(kind).read_bytes()
    how = data.draw(st.sampled_from(["flip", "truncate", "extend", "insert", "delete"]))
    i = data.draw(st.integers(0, len(blob) - 1))
    if how == "flip":
        edited = bytearray(blob)
        edited[i] ^= data.draw(st.integers(1, 255))
        out = bytes(edited)
    elif how == "truncate":
        out = blob[:i]
    elif how == "extend":
        out = blob + data.draw(st.binary(min_size=1, max_size=64))
    elif how == "insert":
        out = blob[:i] + data.draw(st.binary(min_size=1, max_size=8)) + blob[i:]
    else:
        out = blob[:i] + blob[i + data.draw(st.integers(1, 8)) :]
    f = tmp_path / f"{kind}.sdm"
    f.write_bytes(out)
    with pytest.raises(DataError):
        LOADERS[kind](f)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**40), 2**40) | st.floats(allow_nan=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=12,
)  # fmt: skip


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for k, v in enumerate(doc[:3]):
            out += _paths(v, (*prefix, k))
    return out


def _set(doc: Any, path: tuple[Any, ...], value: Any) -> None:
    for k in path[:-1]:
        doc = doc[k]
    doc[path[-1]] = value


@pytest.mark.parametrize(
    ("kind", "schema"), [("linked", LINKED_SCHEMA), ("detector", DETECTOR_SCHEMA)]
)
@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_hostile_content_under_a_valid_digest_is_a_data_error(
    kind: str, schema: str, data: st.DataObject, tmp_path: Path
) -> None:
    # the digest is not a signature: whoever edits can recompute it, so the loaders check
    # every field themselves and never fail deep inside numpy or torch
    if kind == "linked":
        blob, load = _shipped("linked").read_bytes(), LinkedModel.load
    else:
        sig = np.array([[1.0], [0.3]])
        blob = save_detector(GLR(COV, 11.0, window=12, signature=sig), tmp_path / "g.sdm")
        blob, load = blob.read_bytes(), load_detector
    doc, arrays = decode_artefact(blob, schema)
    paths = [p for p in _paths(doc) if p[0] not in ("schema", "package", "version")]
    path = data.draw(st.sampled_from(paths))
    _set(doc, path, data.draw(json_values))
    if data.draw(st.booleans()):  # and an array of another shape, dtype or content
        name = data.draw(st.sampled_from(sorted(arrays)))
        arrays[name] = data.draw(
            st.sampled_from([np.zeros((0,)), np.full((3, 3), np.inf), np.ones((2,), np.int64),
                             np.ones((1, 1, 1)), -arrays[name]])
        )  # fmt: skip
    f = tmp_path / "hostile.sdm"
    f.write_bytes(encode_artefact(doc.pop("schema"), doc, arrays))
    # refused with the package's error, or loaded (a value that happens to be valid): both
    # fine; any other exception fails the test
    with contextlib.suppress(DataError):
        load(f)


def test_an_artefact_refers_to_no_other_file(tmp_path: Path) -> None:
    # a diagnoser embeds its linked model: moving the file alone keeps it whole
    src = _shipped("diagnoser")
    moved = tmp_path / "elsewhere" / "diag.sdm"
    moved.parent.mkdir()
    moved.write_bytes(src.read_bytes())
    diag = load_diagnoser(moved)
    assert diag.linked_.n_outputs == 4
    doc, _ = read_artefact(moved, "ssme-detect/diagnoser/2")
    text = json.dumps(doc)
    assert not any(suffix in text for suffix in (".json", ".npz", ".sdm"))


def test_write_artefact_refuses_the_old_suffixes_and_bad_paths(tmp_path: Path) -> None:
    for suffix in (".json", ".npz", ".safetensors"):
        with pytest.raises(ConfigError, match=r"ending in \.sdm"):
            write_artefact(tmp_path / f"m{suffix}", "s/x/1", {}, {})
    with pytest.raises(ConfigError, match="must be a non-empty file path"):
        write_artefact("", "s/x/1", {}, {})
    with pytest.raises(ConfigError, match="must be a file path"):
        write_artefact(5, "s/x/1", {}, {})  # type: ignore[arg-type]
    with pytest.raises(DataError, match="is a folder"):
        read_artefact(tmp_path, "s/x/1")
    assert list(tmp_path.iterdir()) == []


# -- the format of 0.1 ---------------------------------------------------------------------
def _legacy_linked(linked: LinkedModel, path: Path) -> Path:
    from ssme_detect.core._legacy import save_json_arrays

    doc, arrays = linked._parts()
    j, _ = save_json_arrays(path, {"schema": "ssme-detect/linked-model/1", **doc}, arrays)
    return j


def test_a_0_1_file_is_refused_with_how_to_re_create_or_convert_it(
    linked_model: LinkedModel, tmp_path: Path
) -> None:
    old = _legacy_linked(linked_model, tmp_path / "model.json")
    with pytest.raises(LegacyArtefactError, match=r"saved by ssme-detect 0\.1") as info:
        LinkedModel.load(old)
    assert "ssme-detect upgrade" in str(info.value)
    assert "Re-create it" in str(info.value)


def test_upgrade_converts_a_0_1_linked_model_exactly(
    linked_model: LinkedModel, tmp_path: Path
) -> None:
    from ssme_detect.upgrade import upgrade_artefact

    old = _legacy_linked(linked_model, tmp_path / "model.json")
    kind, new = upgrade_artefact(old, tmp_path / "model.sdm")
    assert kind == "linked-model"
    back = LinkedModel.load(new)
    np.testing.assert_array_equal(back.coef, linked_model.coef)
    assert (back.output_names, back.dt) == (linked_model.output_names, linked_model.dt)


@pytest.mark.parametrize("name", ["../outside.npz", "/etc/passwd", "sub/model.npz", ".."])
def test_upgrade_reads_no_side_file_outside_the_model_folder(
    linked_model: LinkedModel, tmp_path: Path, name: str
) -> None:
    from ssme_detect.upgrade import upgrade_artefact

    (tmp_path / "in").mkdir()
    old = _legacy_linked(linked_model, tmp_path / "in" / "model.json")
    doc = json.loads(old.read_text())
    (tmp_path / "outside.npz").write_bytes((tmp_path / "in" / "model.npz").read_bytes())
    doc["arrays"] = name
    old.write_text(json.dumps(doc))
    with pytest.raises(DataError, match="only a plain file name"):
        upgrade_artefact(old, tmp_path / "new.sdm")
    assert not (tmp_path / "new.sdm").exists()


def test_upgrade_of_an_edited_0_1_side_file_or_a_foreign_file_is_refused(
    linked_model: LinkedModel, tmp_path: Path
) -> None:
    from ssme_detect.upgrade import upgrade_artefact

    old = _legacy_linked(linked_model, tmp_path / "model.json")
    z = tmp_path / "model.npz"
    z.write_bytes(z.read_bytes()[:-10])  # truncated
    with pytest.raises(DataError, match="does not match the SHA-256"):
        upgrade_artefact(old, tmp_path / "new.sdm")
    (tmp_path / "other.json").write_text('{"schema": "someone-else/1"}')
    with pytest.raises(DataError, match=r"not a 0\.1 model file"):
        upgrade_artefact(tmp_path / "other.json", tmp_path / "new.sdm")
    with pytest.raises(ConfigError, match="an artefact is one file now"):
        upgrade_artefact(old, z)
    # a side file under a name an artefact may have is still never the converted file
    doc = json.loads(old.read_text())
    (tmp_path / "side.sdm").write_bytes(z.read_bytes())
    doc["arrays"] = "side.sdm"
    old.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="must not be the old model's file"):
        upgrade_artefact(old, tmp_path / "side.sdm")


def _legacy_bundle(path: Path, schema: str, doc: dict[str, Any],
                   arrays: dict[str, np.ndarray]) -> Path:  # fmt: skip
    """A 0.1 JSON + safetensors pair, as 0.1's ``write_bundle`` made it."""
    from safetensors.numpy import save

    blob = save(
        {k: np.ascontiguousarray(v) for k, v in arrays.items()}, metadata={"schema": schema}
    )
    path.with_suffix(".safetensors").write_bytes(blob)
    full = {**doc, "schema": schema, "tensors": path.with_suffix(".safetensors").name,
            "tensors_sha256": hashlib.sha256(blob).hexdigest()}  # fmt: skip
    path.write_text(json.dumps(full))
    return path


def test_upgrade_converts_a_0_1_detector(tmp_path: Path) -> None:
    from ssme_detect.core._legacy import save_json_arrays
    from ssme_detect.upgrade import upgrade_artefact

    saved = _detector_file(tmp_path)
    det = load_detector(saved)
    doc, arrays = decode_artefact(saved.read_bytes(), DETECTOR_SCHEMA)
    for k in ("schema", "package", "version"):
        doc.pop(k)
    old, _ = save_json_arrays(tmp_path / "det.json", {"schema": "ssme-detect/detector/1", **doc},
                              arrays)  # fmt: skip
    with pytest.raises(LegacyArtefactError, match=r"a detector saved by ssme-detect 0\.1"):
        load_detector(old)
    kind, new = upgrade_artefact(old, tmp_path / "det2.sdm")
    assert kind == "detector"
    r = np.random.default_rng(1).normal(size=(300, 2))
    np.testing.assert_array_equal(load_detector(new).run(r).statistic, det.run(r).statistic)


def test_upgrade_converts_a_0_1_diagnoser_and_its_linked_model(tmp_path: Path) -> None:
    # the 0.1 diagnoser was three files: JSON, tensors, and its linked model's own pair
    from ssme_detect.core._legacy import save_json_arrays
    from ssme_detect.upgrade import upgrade_artefact

    src = _shipped("diagnoser")
    doc, arrays = read_artefact(src, "ssme-detect/diagnoser/2")
    ldoc, larr = decode_artefact(arrays.pop("linked.artefact").tobytes(), LINKED_SCHEMA)
    for d in (doc, ldoc):
        for k in ("schema", "package", "version"):
            d.pop(k)
    lj, lz = save_json_arrays(tmp_path / "diag.linked.json",
                              {"schema": "ssme-detect/linked-model/1", **ldoc}, larr)  # fmt: skip
    doc["linked"] = lj.name
    doc["linked_sha256"] = hashlib.sha256(lj.read_bytes() + lz.read_bytes()).hexdigest()
    old = _legacy_bundle(tmp_path / "diag.json", "ssme-detect/diagnoser/1", doc, arrays)
    with pytest.raises(LegacyArtefactError):
        load_diagnoser(old)
    kind, new = upgrade_artefact(old, tmp_path / "diag.sdm")
    assert kind == "diagnoser"
    a, b = load_diagnoser(new), load_diagnoser(src)
    np.testing.assert_array_equal(a.linked_.coef, b.linked_.coef)
    np.testing.assert_array_equal(a.feature_mean_, b.feature_mean_)
    assert a.modes_ == b.modes_
    # the 0.1 linked model beside it is verified too
    lj.write_text(lj.read_text().replace('"dt"', '"dt" ', 1))
    with pytest.raises(DataError, match="does not match the SHA-256"):
        upgrade_artefact(old, tmp_path / "diag3.sdm")


def _with_document(blob: bytes, schema: str, text: str) -> bytes:
    """The artefact ``blob`` with its document replaced by the raw JSON ``text``, re-hashed."""
    from safetensors.numpy import save

    _, arrays = decode_artefact(blob, schema)
    payload = save({k: np.ascontiguousarray(v) for k, v in arrays.items()},
                   metadata={"ssme_detect": text})  # fmt: skip
    return HEADER + f" {hashlib.sha256(payload).hexdigest()} {len(payload)}\n".encode() + payload


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d["front_end"].update(glr_window="INF"), "holds Infinity|glr_window"),
        (lambda d: d["params"].update(seed="x"), "entry 'params.seed' must be an integer"),
        (lambda d: d["front_end"].update(glr_window=25.7), "entry 'front_end.glr_window'"),
        (lambda d: d["gate"].update(alpha=2.0), "entry 'gate.alpha' must be a number in"),
        (lambda d: d["modes"].append(3), "entry 'modes' must be a list"),
    ],
)
def test_a_hostile_diagnoser_document_is_refused_field_by_field(
    edit: Any, match: str, tmp_path: Path
) -> None:
    schema = "ssme-detect/diagnoser/2"
    blob = _shipped("diagnoser").read_bytes()
    doc, _ = decode_artefact(blob, schema)
    edit(doc)
    text = json.dumps(doc).replace('"INF"', "Infinity")
    f = tmp_path / "d.sdm"
    f.write_bytes(_with_document(blob, schema, text))
    with pytest.raises(DataError, match=match):
        load_diagnoser(f)


def test_nan_in_a_diagnoser_array_is_refused(tmp_path: Path, reencode) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "d.sdm"
    f.write_bytes(_shipped("diagnoser").read_bytes())
    reencode(f, "ssme-detect/diagnoser/2",
             lambda d, a: a["array.feature_mean"].__setitem__(0, np.nan))  # fmt: skip
    with pytest.raises(DataError, match="array 'feature_mean' must have finite values"):
        load_diagnoser(f)


def test_a_0_1_side_file_given_for_the_model_says_what_to_do(
    linked_model: LinkedModel, tmp_path: Path
) -> None:
    _legacy_linked(linked_model, tmp_path / "model.json")
    with pytest.raises(LegacyArtefactError, match=r"convert that model's \.json file"):
        LinkedModel.load(tmp_path / "model.npz")
