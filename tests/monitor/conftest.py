"""A plant that is not the SSME for the monitor's tests: the Silverbox excerpt (real data).

Its model and a CUSUM bank calibrated to 1 % per sample are made once per session with
the command line, as a user would (``identify --data``, ``calibrate``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ssme_detect.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXCERPT = ROOT / "tests" / "data" / "silverbox_excerpt"


@pytest.fixture(scope="session")
def silverbox(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("silverbox")
    model, det = root / "m.sdm", root / "d.sdm"
    ident = ["identify", "--data", str(EXCERPT / "train"), "--inputs", "force_v"]
    assert main([*ident, "--outputs", "displacement_v", "--out", str(model), "--quiet"]) == 0
    cal = ["calibrate", "--model", str(model), "--data", str(EXCERPT / "normal")]
    cal += ["--detector", "cusum", "--rate", "0.01", "--out", str(det), "--quiet"]
    assert main(cal) == 0
    return {"model": model, "detector": det, "arrow": EXCERPT / "arrow" / "arrow_end.csv",
            "normal": EXCERPT / "normal" / "multisine4.csv"}  # fmt: skip
