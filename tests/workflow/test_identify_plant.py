"""Identification takes a Plant: experiments on the plant itself, then the fit."""

from __future__ import annotations

import numpy as np
import pytest
from _plants import LinearPlant  # tests/workflow/_plants.py

from ssme_detect.core.errors import ConfigError
from ssme_detect.core.plant import Plant
from ssme_detect.ident import AlphaStructure, random_alpha_model
from ssme_detect.workflow import identify_plant


def test_a_users_plant_is_identified_from_its_own_experiments() -> None:
    truth = random_alpha_model(AlphaStructure((2, 1, 1), 2), 5, dt=0.1)
    plant = LinearPlant(truth, np.array([40.0, 60.0]), np.array([10.0, 3.0, 250.0]))
    assert isinstance(plant, Plant)
    pm = identify_plant(plant, plant.u0, [2.0, 1.0], n_samples=1500, n_runs=2, max_index=3)
    assert pm.model.structure.indices == (2, 1, 1)  # the structure, chosen from the data
    assert pm.inputs == ("valve0", "valve1")
    assert pm.outputs == ("p0", "p1", "p2")
    assert pm.dt == 0.1
    mk = truth.markov(12)
    err = np.max(np.abs(pm.model.markov(12) - mk)) / np.max(np.abs(mk))
    assert err < 1e-6  # noise-free experiments: the model itself
    assert float(np.max(pm.nrmse)) < 1e-6


def test_a_plant_and_its_operating_point_are_checked() -> None:
    truth = random_alpha_model(AlphaStructure((1,), 1), 0)
    plant = LinearPlant(truth, np.zeros(1), np.zeros(1))
    with pytest.raises(ConfigError, match="plant must implement the Plant protocol"):
        identify_plant(object(), [0.0], 1.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="u0 must give 1 finite inputs \\(valve0\\)"):
        identify_plant(plant, [0.0, 1.0], 1.0)
    with pytest.raises(ConfigError, match="amplitude must be finite and > 0"):
        identify_plant(plant, [0.0], 0.0)


@pytest.mark.slow
def test_the_ssme_is_a_plant_too() -> None:
    """The engine at 100 % power, MR 6: identified by experiment like any plant."""
    from ssme_detect.engine import SSMEPlant, trim

    plant = SSMEPlant()
    point = trim(plant.model, 100.0, 6.0)
    u0 = [point.opov_deg, point.fpov_deg]
    pm = identify_plant(plant, u0, [1.0, 1.0], n_samples=1000, n_runs=2, max_index=2)
    assert pm.outputs == ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
    assert pm.spectral_radius < 1.0
    assert float(np.max(pm.nrmse)) < 0.05  # one-step prediction of a nearly linear response
