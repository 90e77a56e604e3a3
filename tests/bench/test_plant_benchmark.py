"""The benchmark on any plant: a plant model as the process, detectors at one rate."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from ssme_detect.bench.plant_benchmark import InjectedFault, plant_benchmark
from ssme_detect.cli import main
from ssme_detect.core.errors import ConfigError
from ssme_detect.ident import AlphaModel, AlphaStructure, random_alpha_model
from ssme_detect.workflow.model import PlantModel

SIGMA = np.array([0.05, 0.02, 0.1])  # sensor noise per output


@pytest.fixture(scope="module")
def plant() -> PlantModel:
    """A random stable 3-output, 2-input model about an operating point, as the process."""
    m = random_alpha_model(AlphaStructure((2, 1, 1), 2), 17, dt=0.05)
    op = AlphaModel(m.structure, m.k, m.h, m.b, dt=0.05, y0=np.array([10.0, 3.0, 250.0]),
                    u0=np.array([40.0, 60.0]))  # fmt: skip
    return PlantModel(op, ("valve0", "valve1"), ("p0", "p1", "t0"), np.zeros(3), 0.9, 0.0, "given")


def test_false_alarms_at_the_target_and_big_faults_found_at_once(plant: PlantModel) -> None:
    faults = ["sensor:p1:0.4", InjectedFault("actuator", "valve0", 2.0)]
    kw = {"detectors": ("chi2", "mewma"), "n_runs": 8, "n_samples": 1500, "seed": 3}
    res = plant_benchmark(plant, plant, faults, noise_sd=SIGMA, amplitude=1.0, **kw)  # type: ignore[arg-type]
    chi2 = res.scores[0]
    assert chi2.detector == "chi2"
    # chi2 alarms are independent Bernoulli(1 %) per sample on the false-alarm set; its
    # threshold is the calibration set's empirical quantile, binomial too: both errors
    n = chi2.samples
    assert n == 8 * (1500 - plant.model.structure.mu)
    se = np.sqrt(0.01 * 0.99 * (1 / n + 1 / n))
    assert abs(chi2.far_per_sample - 0.01) <= 4 * se
    exact = binomtest(chi2.alarms, n).proportion_ci(0.95, method="exact")
    np.testing.assert_allclose(chi2.far_interval, (exact.low, exact.high), rtol=1e-9)
    for score in res.scores:
        # a sensor step of 20 noise SDs shows in the filter residual at once
        big = score.faults["sensor:p1:0.4"]
        assert big.missed == 0
        assert big.median_delay is not None
        assert big.median_delay <= 2
    # an actuator step goes through the dynamics: seen within the model's order of samples
    act = chi2.faults["actuator:valve0:2"]
    assert act.missed == 0
    doc = res.to_dict()
    assert doc["settings"]["faults"] == ["sensor:p1:0.4", "actuator:valve0:2"]
    assert "| chi2 |" in res.markdown()


def test_the_same_seed_gives_the_same_benchmark(plant: PlantModel) -> None:
    kw = {"noise_sd": SIGMA, "amplitude": 1.0, "detectors": ("cusum",), "n_runs": 2,
          "n_samples": 400}  # fmt: skip
    a = plant_benchmark(plant, plant, ["sensor:t0:0.3"], seed=5, **kw)  # type: ignore[arg-type]
    b = plant_benchmark(plant, plant, ["sensor:t0:0.3"], seed=5, **kw)  # type: ignore[arg-type]
    assert a.to_dict() == b.to_dict()


@pytest.mark.parametrize(
    ("faults", "kw", "match"),
    [
        (["sensor:lox:1"], {}, r"faults: a sensor fault's channel must be one of \['p0'"),
        (["valve:p0:1"], {}, "a fault's kind must be 'sensor' or 'actuator'"),
        (["sensor:p0"], {}, "faults entries must be KIND:CHANNEL:SIZE"),
        (["sensor:p0:0"], {}, "size must be finite and non-zero"),
        (["sensor:p0:1"], {"noise_sd": [0.1, 0.1]}, "noise_sd must be one finite value > 0"),
        (["sensor:p0:1"], {"detectors": ("pca",)}, "detectors must be among"),
        (["sensor:p0:1"], {"n_samples": 10}, "n_samples must be an integer >="),
    ],
)
def test_bad_arguments_name_themselves(
    plant: PlantModel, faults: list[str], kw: dict[str, object], match: str
) -> None:
    args: dict[str, object] = {"noise_sd": SIGMA, "amplitude": 1.0, **kw}
    with pytest.raises(ConfigError, match=match):
        plant_benchmark(plant, plant, faults, **args)  # type: ignore[arg-type]


def test_command_line(
    plant: PlantModel, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = plant.save(tmp_path / "m.sdm")
    out = tmp_path / "bench.json"
    argv = ["benchmark-plant", "--model", str(model), "--faults", "sensor:p0:0.5",
            "--noise", "0.05,0.02,0.1", "--amplitude", "1", "--detectors", "chi2,glr",
            "--runs", "3", "--samples", "600", "--json", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    assert [d["detector"] for d in doc["detectors"]] == ["chi2", "glr"]
    assert doc["provenance"]["config"]["plant"] == str(model)
    bad = [a if a != "0.05,0.02,0.1" else "0.05,0.02" for a in argv]
    bad[bad.index("--json") + 1] = str(tmp_path / "bad.json")
    capsys.readouterr()
    assert main(bad) == 2
    assert "--noise must be one finite value > 0, or one per channel" in capsys.readouterr().err
    assert not (tmp_path / "bad.json").exists()


def test_command_line_names_the_option_of_a_bad_length(
    plant: PlantModel, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = plant.save(tmp_path / "m.sdm")
    argv = ["benchmark-plant", "--model", str(model), "--faults", "sensor:p0:0.5",
            "--noise", "0.05", "--amplitude", "1", "--samples", "20", "--quiet"]  # fmt: skip
    assert main(argv) == 2
    assert "--samples must be an integer >= " in capsys.readouterr().err


def test_a_fault_too_small_to_see_is_detected_only_by_chance(plant: PlantModel) -> None:
    """Within the horizon, a 1e-9 step is found no more often than false alarms fall there.

    Runs are independent, so the detected count is binomial with the chance
    1 - (1 - p)^H at most (p the measured rate per sample); 4 SE above it is the bound.
    Without the horizon every run would count as detected (an alarm follows any onset).
    """
    kw = {"detectors": ("chi2",), "n_runs": 40, "n_samples": 600, "horizon": 10, "seed": 9}
    res = plant_benchmark(plant, plant, ["sensor:p1:1e-9"], noise_sd=SIGMA, amplitude=1.0, **kw)  # type: ignore[arg-type]
    (score,) = res.scores
    f = score.faults["sensor:p1:1e-09"]
    chance = score.chance_within_horizon
    detected = 1 - f.missed_share
    assert detected <= chance + 4 * np.sqrt(chance * (1 - chance) / 40)
    assert all(d < 10 for d in f.delays)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"rate": "often", "per": "hour"}, "rate must be a false-alarm rate > 0"),
        ({"rate": 1e-9}, "allows no alarm over the"),
        ({"per": "minute"}, "per must be 'sample' or 'hour'"),
        ({"horizon": 0}, "horizon must be an integer >= 1"),
        ({"detectors": ("chi2", "chi2")}, "detectors must name distinct detectors"),
    ],
)
def test_settings_are_checked_before_any_simulation(
    plant: PlantModel, kw: dict[str, object], match: str
) -> None:
    with pytest.raises(ConfigError, match=match):
        plant_benchmark(plant, plant, ["sensor:p0:1"], noise_sd=SIGMA, amplitude=1.0, **kw)  # type: ignore[arg-type]
