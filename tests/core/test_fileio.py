"""Tests of strict JSON, provenance and atomic writes (ssme_detect.core.fileio)."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ssme_detect import __version__
from ssme_detect.core.errors import ConfigError
from ssme_detect.core.fileio import atomic_write, config_hash, provenance, to_jsonable, write_json


def _strict_loads(text: str) -> Any:
    def refuse(name: str) -> None:
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_floats_become_null() -> None:
    obj = {"a": math.nan, "b": [math.inf, -math.inf, 1.5], "c": np.float32("nan")}
    assert to_jsonable(obj) == {"a": None, "b": [None, None, 1.5], "c": None}
    assert to_jsonable(np.array([1.0, np.nan, np.inf])) == [1.0, None, None]


def test_numpy_types_become_python_types() -> None:
    out = to_jsonable(
        {
            "i": np.int64(3),
            "u": np.uint8(7),
            "f": np.float32(0.5),
            "b": np.bool_(True),
            "arr": np.arange(4).reshape(2, 2),
            "tup": (1, 2),
            "path": Path("x/y.csv"),
            5: "int key",
            "none": None,
        }
    )
    assert out == {
        "i": 3,
        "u": 7,
        "f": 0.5,
        "b": True,
        "arr": [[0, 1], [2, 3]],
        "tup": [1, 2],
        "path": str(Path("x/y.csv")),
        "5": "int key",
        "none": None,
    }
    assert type(out["i"]) is int
    assert type(out["u"]) is int
    assert type(out["f"]) is float
    assert type(out["b"]) is bool
    assert type(out["arr"][0][0]) is int


def test_unsupported_type_is_refused() -> None:
    with pytest.raises(TypeError, match="object"):
        to_jsonable({"x": object()})


def test_write_json_is_strict(tmp_path: Path) -> None:
    payload = {"nan": math.nan, "arr": np.array([np.inf, 2.0]), "n": np.int32(4), "s": "ok"}
    out = write_json(tmp_path / "r.json", payload)
    text = out.read_text()
    assert "NaN" not in text
    assert "Infinity" not in text
    assert _strict_loads(text) == {"nan": None, "arr": [None, 2.0], "n": 4, "s": "ok"}
    # the strict reader does refuse the non-standard constants
    with pytest.raises(ValueError, match="NaN"):
        _strict_loads('{"x": NaN}')


def test_config_hash_is_stable_and_order_independent() -> None:
    a = {"command": "simulate", "faults": ["opov-stuck:47.5"], "dt": 0.04, "seed": None}
    b = {"seed": None, "dt": 0.04, "faults": ["opov-stuck:47.5"], "command": "simulate"}
    h = config_hash(a)
    assert len(h) == 16
    int(h, 16)  # hexadecimal
    assert config_hash(a) == h
    assert config_hash(b) == h
    # numpy and python spellings of the same configuration agree
    assert config_hash({**a, "dt": np.float64(0.04)}) == h
    # any change shows
    assert config_hash({**a, "dt": 0.02}) != h
    assert config_hash({**a, "faults": ["opov-stuck:47"]}) != h
    assert config_hash({"nested": {"x": 1, "y": 2}}) == config_hash({"nested": {"y": 2, "x": 1}})


def test_provenance_block() -> None:
    cfg = {"command": "steady", "power": 104.5}
    p = provenance(cfg, seed=11, command="ssme-detect steady --power 104.5")
    assert {"version", "command", "seed", "config_hash", "config"} <= set(p)
    assert p["version"] == __version__
    assert p["command"] == "ssme-detect steady --power 104.5"
    assert p["seed"] == 11
    assert p["config"] == cfg
    assert p["config_hash"] == config_hash(cfg)
    # the block itself is strict JSON
    _strict_loads(json.dumps(p, allow_nan=False))


def test_atomic_write_failure_leaves_nothing(tmp_path: Path) -> None:
    def half(fh: Any) -> None:
        fh.write("partial")
        raise OSError("interrupted")

    with pytest.raises(OSError, match="interrupted"):
        atomic_write(tmp_path / "out.txt", half)
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_replaces_existing_file(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    atomic_write(target, lambda fh: fh.write("new"))
    assert target.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]
    atomic_write(target, lambda fh: fh.write(b"\x00\x01"), binary=True)
    assert target.read_bytes() == b"\x00\x01"


def test_atomic_write_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        atomic_write(tmp_path / "nope" / "out.txt", lambda fh: fh.write("x"))


def test_atomic_write_gives_ordinary_file_permissions(tmp_path: Path) -> None:
    # A file written in place gets 0o666 & ~umask; the atomic write must not hand back the
    # owner-only mode of its private temporary file.
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    out = atomic_write(tmp_path / "atomic.txt", lambda fh: fh.write("x"))
    assert stat.S_IMODE(os.stat(out).st_mode) == stat.S_IMODE(os.stat(plain).st_mode)
