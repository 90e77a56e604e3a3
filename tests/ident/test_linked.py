"""The linked model: regression, evaluation, files."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.ident.alpha import AlphaModel, AlphaStructure
from ssme_detect.ident.fit import AlphaFit
from ssme_detect.ident.linked import (
    ExtrapolationWarning,
    LinkedModel,
    OperatingPoint,
    link_point_models,
)
from ssme_detect.residuals.generators import StateVariableFilter

ST = AlphaStructure((1, 1), 1)


def _truth(p: float, m: float) -> np.ndarray:
    # parameters that are exact quadratics of the schedule: the regression must find them
    s1, s2 = (p - 88.0) / 21.0, (m - 6.0) / 0.5
    return np.array(
        [0.5 + 0.1 * s1, 0.05 * s2, -0.02 * s1 * s2, 0.3 - 0.05 * s1**2, 1.0 + 0.2 * s2, 0.4]
    )


@pytest.fixture(scope="module")
def linked() -> LinkedModel:
    points, fits = [], []
    for p in np.linspace(67, 109, 5):
        for m in np.linspace(5.5, 6.5, 5):
            theta = _truth(p, m)
            model = AlphaModel.from_params(ST, theta, dt=0.04)
            pt = OperatingPoint(
                (float(p), float(m)), np.array([40 + 0.1 * p]), np.array([p * 27.0, m])
            )
            points.append(pt)
            fits.append(
                AlphaFit(
                    model=model,
                    rank=(3, 3),
                    n_regressors=(3, 3),
                    residual_std=np.zeros(2),
                    n_samples_used=100,
                    condition=(1.0, 1.0),
                )
            )
    return link_point_models(points, fits, output_names=("a", "b"), input_names=("u",))


def test_regression_recovers_polynomial_parameters(linked: LinkedModel) -> None:
    for p, m in [(70.0, 5.6), (95.5, 6.33), (108.0, 6.0)]:
        np.testing.assert_allclose(linked.at(p, m).params(), _truth(p, m), atol=1e-10)
        q = linked.quantities(np.array([p, m]))
        np.testing.assert_allclose(q[-3:], [p * 27.0, m, 40 + 0.1 * p], atol=1e-9)
    for d in linked.diagnostics:
        assert d["r2"] > 1 - 1e-9, d


def test_scheduled_matrices_equal_point_models(linked: LinkedModel) -> None:
    r = np.array([[[80.0, 5.9], [100.0, 6.2]]])
    mats = linked.scheduled(r)
    for j, (p, m) in enumerate(r[0]):
        pm = linked.at(p, m)
        np.testing.assert_allclose(mats.gain[0, j], pm.l, atol=1e-12)
        np.testing.assert_allclose(mats.b[0, j], pm.b, atol=1e-12)
        np.testing.assert_allclose(mats.c[0, j], pm.c, atol=1e-12)


def test_constant_schedule_matches_the_point_model(linked: LinkedModel) -> None:
    rng = np.random.default_rng(0)
    pm = linked.at(90.0, 6.1)
    u = pm.u0 + rng.normal(size=(50, 1))
    y = pm.y0 + rng.normal(size=(50, 2))
    r = np.tile([90.0, 6.1], (50, 1))
    a = StateVariableFilter(linked).run(u, y, r).residual
    b = StateVariableFilter(pm).run(u, y).residual
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_extrapolation_warns(linked: LinkedModel) -> None:
    with pytest.warns(ExtrapolationWarning, match="outside the hull"):
        linked.at(120.0, 6.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        linked.at(109.0, 6.5)  # on the hull: no warning


def test_save_load_round_trip_and_tamper(linked: LinkedModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    f = linked.save(tmp_path / "m.sdm")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.sdm"]  # one file, nothing beside
    back = LinkedModel.load(f)
    np.testing.assert_array_equal(back.coef, linked.coef)
    np.testing.assert_allclose(back.at(80.0, 6.0).params(), linked.at(80.0, 6.0).params())
    assert back.dt == linked.dt
    assert back.output_names == linked.output_names
    # one changed byte anywhere: refused before parsing
    blob = bytearray(f.read_bytes())
    blob[len(blob) // 2] ^= 0x01
    (tmp_path / "t.sdm").write_bytes(bytes(blob))
    with pytest.raises(DataError, match="SHA-256"):
        LinkedModel.load(tmp_path / "t.sdm")
    (tmp_path / "bad.sdm").write_text("{not json")
    with pytest.raises(DataError, match="not an ssme-detect artefact"):
        LinkedModel.load(tmp_path / "bad.sdm")
    with pytest.raises(DataError, match="does not exist"):
        LinkedModel.load(tmp_path / "missing.sdm")
    with pytest.raises(ConfigError, match=r"\.sdm"):
        linked.save(tmp_path / "m.json")  # the old format's suffix
