"""The generic stages on real measured data of a plant that is not the SSME: Silverbox.

Silverbox (Wigren & Schoukens 2013) is an electronic mass-spring-damper with a hardening
(cubic) spring; its README (../shared/data/silverbox/) states the known unmodelled effect of a
linear model: an error that grows with the displacement amplitude. A linear model identified
on multisines and a detector calibrated on other multisines must therefore stay near its
false-alarm rate on held-out multisines and alarm more and more along the arrow test, whose
amplitude grows. The excerpt the project carries (tests/data/silverbox_excerpt) runs
everywhere; the whole data set only where ../shared is present.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from ssme_detect.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXCERPT = ROOT / "tests" / "data" / "silverbox_excerpt"
SHARED = ROOT.parent / "shared" / "data" / "silverbox"


def test_the_excerpt_identifies_calibrates_and_sees_the_hardening_spring(tmp_path: Path) -> None:
    model, det = tmp_path / "m.sdm", tmp_path / "d.sdm"
    q = ["--quiet"]
    ident = ["identify", "--data", str(EXCERPT / "train"), "--inputs", "force_v"]
    assert (
        main(
            [
                *ident,
                "--outputs",
                "displacement_v",
                "--out",
                str(model),
                "--json",
                str(tmp_path / "i.json"),
                *q,
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "i.json").read_text())
    assert doc["records"]["dt_s"] == pytest.approx(2**14 / 1e7, rel=1e-6)  # fs = 610.35 Hz
    assert doc["nrmse"]["displacement_v"] < 0.1
    cal = ["calibrate", "--model", str(model), "--data", str(EXCERPT / "normal"), "--rate", "0.02"]
    assert main([*cal, "--out", str(det), *q]) == 0
    out = tmp_path / "arrow.json"
    run = ["detect", "--model", str(model), "--detector", str(det), "--json", str(out), *q]
    assert main([*run, "--data", str(EXCERPT / "arrow")]) == 0
    (arrow,) = json.loads(out.read_text())["runs"]
    # the high-amplitude end of the arrow test: far above the 2 % the detector was set to
    assert arrow["alarm_fraction"] > 5 * 0.02


@pytest.mark.slow
@pytest.mark.skipif(
    not (SHARED / "SNLS80mV.csv").is_file(), reason="needs ../shared/data/silverbox"
)
def test_the_whole_tutorial(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location(
        "tutorial", ROOT / "scripts" / "own_plant_tutorial.py"
    )
    assert spec is not None
    assert spec.loader is not None
    tutorial = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tutorial)
    fig = tutorial.run(SHARED, tmp_path)
    assert fig["identify"]["spectral_radius"] < 1.0
    test = fig["chi2"]["test"]
    # chi-square alarms on held-out multisines: binomial error of the count and of the
    # calibrated 99 % quantile (three runs each of about 9,000 samples)
    n = test["samples"]
    se = 2 * np.sqrt(0.01 * 0.99 / n)
    assert abs(test["alarm_fraction"] - 0.01) <= 4 * se
    for name in ("chi2", "mewma"):
        quarters = fig[name]["arrow"]["alarm_fraction_by_quarter"]
        assert quarters == sorted(quarters)  # more alarms as the amplitude grows
        assert quarters[-1] > 5 * 0.01
    # the gap tool on the arrow pieces (issue 18's "done when"): the linear model's error
    # is largest at large |displacement| (the README's hardening spring), both signs of it
    # in the level bins and one bin of amplitude; where it lies says amplitude; the verdict
    # is the amplitude-dependent stiffness, fed back from the displacement to the force,
    # and it shrinks the held-out error by at least 1.3
    gap = fig["gap"]
    low, inner_lo, inner_hi, high = gap["nrmse_by_level_quartile"]
    assert min(low, high) > 1.5 * max(inner_lo, inner_hi)
    amp = gap["nrmse_by_amplitude_quartile"]
    assert amp == sorted(amp)
    assert (gap["where"]["dimension"], gap["where"]["group"]) == ("amplitude", "large")
    assert (gap["verdict"], gap["verdict_channel"]) == ("stiffness", "displacement_v->force_v")
    assert gap["best"]["shrink_ratio"] >= 1.3
    before, after = gap["heldout_nrmse"]
    assert before / after >= 1.3
    assert gap["best"]["params"]["cubic force"] > 0  # hardening, not softening
    # the benchmark on the identified model: a sensor step of 3.4 noise SDs is in the
    # free-running model's residual (eq. 12) from its first sample, for every detector
    bench = fig["benchmark"]
    for name, row in bench["model"].items():
        missed, delay = row["sensor:displacement_v:0.003"]
        assert missed == 0, name
        assert delay <= 1, name
    # chi2 alarms on fresh normal runs: binomial, as is its calibrated quantile
    n = 10 * (2000 - 3)
    far = bench["model"]["chi2"]["false_alarms_per_sample"]
    assert abs(far - 0.01) <= 4 * np.sqrt(0.01 * 0.99 * 2 / n)
