"""`ssme-detect reproduce`: the paper's pipeline and its two tests, checked from outside."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from ssme_detect.cli import main

# the paper's two test faults and the bracketing training severities (Duyar & Merrill,
# "Results"): OPOV 47.5 between 47 and 50, FPOV 55 between 53 and 57
TESTS = {
    "opov-stuck:47.5": ("opov", 47.5, (47.0, 50.0)),
    "fpov-stuck:55": ("fpov", 55.0, (53.0, 57.0)),
}


@pytest.fixture(scope="module")
def result(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    d = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(d / "figs"), "--json", str(d / "out.json")]) == 0
    return json.loads((d / "out.json").read_text()), d


def test_contract(result: tuple[dict[str, Any], Path]) -> None:
    doc, _ = result
    assert [t["fault"] for t in doc["tests"]] == list(TESTS)
    for t in doc["tests"]:
        assert t["predicted"] in ("opov", "fpov", "none")
        assert set(t["classifier"]) == {"pc", "mr"}
        assert all(len(t["classifier"][k]) == 2 for k in ("pc", "mr"))
        assert set(t["severity_deg"]) == {"pc", "mr"}
    assert doc["provenance"]["config"]["command"] == "reproduce"
    names = sorted(Path(f).name for f in doc["figures"])
    assert names == ["fig4_residuals.png", "fig6_opov_47.5.png", "fig7_fpov_55.png"]
    for f in doc["figures"]:
        assert Path(f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_both_classifier_networks_activate_the_right_output(
    result: tuple[dict[str, Any], Path],
) -> None:
    doc, _ = result
    for t in doc["tests"]:
        valve = TESTS[t["fault"]][0]
        right, wrong = (0, 1) if valve == "opov" else (1, 0)
        assert t["predicted"] == valve
        for net in ("pc", "mr"):
            assert t["classifier"][net][right] >= 0.9
            assert t["classifier"][net][wrong] <= 0.1


def test_severity_within_half_a_degree(result: tuple[dict[str, Any], Path]) -> None:
    doc, _ = result
    for t in doc["tests"]:
        truth = TESTS[t["fault"]][1]
        for net in ("pc", "mr"):
            assert abs(t["severity_deg"][net] - truth) <= 0.5
        assert not t["extrapolation"]


def test_paper_training_interpolates_better_than_the_nearest_severity(
    result: tuple[dict[str, Any], Path],
) -> None:
    # trained on the three severities alone (as in the paper), the weighted readout still
    # beats snapping to the nearest training severity and stays inside the bracket
    doc, _ = result
    for t in doc["tests"]:
        _, truth, (lo, hi) = TESTS[t["fault"]]
        snap = min(abs(truth - lo), abs(truth - hi))
        for net in ("pc", "mr"):
            est = t["severity_deg_paper_training"][net]
            assert lo < est < hi
            assert abs(est - truth) < snap


def test_deterministic_for_a_seed(result: tuple[dict[str, Any], Path], tmp_path: Path) -> None:
    doc, _ = result
    assert main(["reproduce", "--out", str(tmp_path), "--json", str(tmp_path / "o.json")]) == 0
    again = json.loads((tmp_path / "o.json").read_text())
    assert again["tests"] == doc["tests"]


def test_bad_settings() -> None:
    from ssme_detect.core.errors import ConfigError
    from ssme_detect.ssme.reproduce import PaperSettings

    with pytest.raises(ConfigError, match="test_noise must be"):
        PaperSettings(test_noise="loud")
    with pytest.raises(ConfigError, match=r"tests\[0\] must be a \(valve, severity_deg\)"):
        PaperSettings(tests=(("mov", 40.0),))
    with pytest.raises(ConfigError, match="seed must be"):
        PaperSettings(seed=-1)
    assert main(["reproduce", "--seed", "x"]) == 2  # typer names the option
