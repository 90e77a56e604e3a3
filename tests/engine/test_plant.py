"""Tests of the engine as a Plant (ssme_detect.engine.plant.SSMEPlant)."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.core.plant import Plant
from ssme_detect.engine import EngineModel, SensorModel, SSMEPlant
from ssme_detect.engine import layout as L

# Source: the calibration's design point, SSME at 104.5% RPL, MR 6.03
# (ssme-public-figures.md): Pc 2870 psia, HPFTP 34,360 rpm, HPOTP 22,220 rpm.
DESIGN = {"pc_psia": 2870.0, "mr": 6.03, "s_hpft_rpm": 34360.0, "s_hpot_rpm": 22220.0}


@pytest.fixture(scope="module")
def plant() -> SSMEPlant:
    return SSMEPlant()


@pytest.fixture(scope="module")
def design_angles() -> np.ndarray:
    x = EngineModel().calibration.design_state
    assert (L.X_OPOV, L.X_FPOV) == (6, 7)
    return np.array(x[6:8])


def test_is_a_plant(plant: SSMEPlant) -> None:
    assert isinstance(plant, Plant)
    assert plant.input_names == ("opov_cmd_deg", "fpov_cmd_deg")
    assert plant.input_units == ("deg", "deg")
    assert plant.output_names == ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")
    assert plant.output_units == ("psia", "-", "rpm", "rpm")
    assert plant.dt == 0.04


def test_shapes(plant: SSMEPlant, design_angles: np.ndarray) -> None:
    u = np.tile(design_angles, (25, 1))
    y = plant.simulate(u)
    assert y.shape == (25, 4)
    ub = np.stack([u, u + np.array([0.5, 0.0]), u - np.array([0.0, 0.5])])
    yb = plant.simulate(ub)
    assert yb.shape == (3, 25, 4)
    # runs of a batch are independent: the first equals the single run
    np.testing.assert_array_equal(yb[0], y)
    assert not np.allclose(yb[1], y)


def test_design_command_holds_the_design_point(plant: SSMEPlant, design_angles: np.ndarray) -> None:
    # The design state is an exact steady state of the calibrated model, and the plant
    # starts from the steady state of u[0]; the trim solves to scaled residuals of 1e-10,
    # so the outputs match the design figures to far better than 1e-6.
    y = plant.simulate(np.tile(design_angles, (50, 1)))
    for j, name in enumerate(plant.output_names):
        np.testing.assert_allclose(y[:, j], DESIGN[name], rtol=1e-6, err_msg=name)
        # constant in time
        assert np.ptp(y[:, j]) <= 1e-9 * DESIGN[name]


def test_strictly_proper(plant: SSMEPlant, design_angles: np.ndarray) -> None:
    # y[k] is the output at t = k dt before u[k] acts: a step at k = 10 first shows at 11
    u = np.tile(design_angles, (20, 1))
    u[10:, 0] += 1.0
    y = plant.simulate(u)
    y0 = plant.simulate(np.tile(design_angles, (20, 1)))
    np.testing.assert_array_equal(y[:11], y0[:11])
    assert abs(y[11, 0] - y0[11, 0]) > 1.0  # psia: Pc rises by ~50 psia/deg


def test_other_outputs_and_faults(design_angles: np.ndarray) -> None:
    p = SSMEPlant(outputs=("opov_pos_deg", "p_fpb_psia"), faults=("opov-frozen@0.2",))
    assert p.output_units == ("deg", "psia")
    u = np.tile(design_angles, (20, 1))
    u[10:, 0] += 2.0
    y = p.simulate(u)
    # the frozen OPOV ignores the step commanded after its onset
    np.testing.assert_allclose(y[:, 0], design_angles[0], rtol=0, atol=1e-9)


def test_noise_and_rng(design_angles: np.ndarray) -> None:
    p = SSMEPlant(sensors=SensorModel.default())
    u = np.tile(design_angles, (2, 30, 1))
    a, b = p.simulate(u, rng=3), p.simulate(u, rng=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], a[1])  # each run of a batch gets its own noise
    g1 = p.simulate(u[0], rng=np.random.default_rng(9))
    g2 = p.simulate(u[0], rng=np.random.default_rng(9))
    np.testing.assert_array_equal(g1, g2)
    assert not np.array_equal(p.simulate(u[0], rng=4), p.simulate(u[0], rng=5))


@pytest.mark.parametrize(
    "u",
    [
        np.zeros(10),  # 1-D
        np.zeros((10, 3)),  # three inputs
        np.zeros((10, 1)),
        np.zeros((2, 3, 10, 2)),  # 4-D
        np.zeros((2, 0, 2)),  # no samples
        np.zeros((0, 2)),
    ],
)
def test_bad_shapes(plant: SSMEPlant, u: np.ndarray) -> None:
    with pytest.raises(DataError, match="shape"):
        plant.simulate(u)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_commands(plant: SSMEPlant, design_angles: np.ndarray, bad: float) -> None:
    u = np.tile(design_angles, (10, 1))
    u[4, 1] = bad
    with pytest.raises(DataError, match="finite"):
        plant.simulate(u)


def test_bad_configuration() -> None:
    with pytest.raises(ConfigError, match="outputs"):
        SSMEPlant(outputs=("opov_cmd_deg",))
    with pytest.raises(ConfigError, match="outputs"):
        SSMEPlant(outputs=("nope",))
    with pytest.raises(ConfigError, match="outputs"):
        SSMEPlant(outputs=())
    with pytest.raises(ConfigError, match="dt"):
        SSMEPlant(dt=0.0)
