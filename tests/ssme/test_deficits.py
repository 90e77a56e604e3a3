"""Valve-position deficits from the residual of eq. (12): the linked model inverted."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ssme_detect.classify.windows import AlarmWindows
from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.engine.profiles import steady_profile
from ssme_detect.ident.linked import ExtrapolationWarning
from ssme_detect.residuals.generators import StateSpaceModel
from ssme_detect.ssme.deficits import deficit_response, estimate_deficits, stuck_severity
from ssme_detect.ssme.scenarios import corner_sweeps, draw_cases, simulate_cases

NOISE_VAR = np.array([6.0, 0.018, 35.0, 22.0]) ** 2  # engine.sensors default 1-sigma


def _schedule(n: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(length) * 0.04
    power = 104.0 + 4.0 * np.sin(0.5 * t)
    mr = 6.0 + 0.4 * np.cos(0.3 * t)
    r = np.broadcast_to(np.stack([power, mr], axis=1), (n, length, 2)).copy()
    u = np.broadcast_to(
        np.stack([47.0 + 2 * np.sin(0.5 * t), 57.0 + 3 * np.cos(0.3 * t)], 1), (n, length, 2)
    ).copy()
    return r, u


def test_response_is_the_exact_linear_response_of_the_scheduled_model(linked_model) -> None:  # type: ignore[no-untyped-def]
    # the state-space model's prediction is affine in its input for a fixed schedule,
    # so Phi d must equal the change of the prediction to rounding
    rng = np.random.default_rng(0)
    r, u = _schedule(3, 120)
    d = np.cumsum(rng.normal(0.0, 0.1, size=u.shape), axis=1)
    ssm = StateSpaceModel(linked_model)
    y = np.zeros((3, 120, 4))
    change = ssm.run(u + d, y, r).prediction - ssm.run(u, y, r).prediction
    phi = deficit_response(linked_model, r)
    pred = np.einsum("nij,nj->ni", phi, d.reshape(3, -1)).reshape(change.shape)
    np.testing.assert_allclose(pred, change, rtol=0, atol=1e-9 * np.abs(change).max())
    assert np.all(phi.reshape(3, 120, 4, 120, 2)[:, np.arange(120), :, np.arange(120)] == 0)


def test_deficit_error_is_the_regularisation_bias_plus_the_predicted_noise(linked_model) -> None:  # type: ignore[no-untyped-def]
    # d_hat = K y with K = (Phi'W Phi + lam D'D)^-1 Phi'W, so with y = Phi d + e the
    # error is the bias (K Phi - I) d plus noise of covariance K Sigma K'
    rng = np.random.default_rng(1)
    n, length = 60, 100
    r, u = _schedule(n, length)
    t = np.arange(length) * 0.04
    d = np.zeros((n, length, 2))
    d[:, 20:, 0] = -2.0 * (1 - np.exp(-(t[20:] - t[20]) / 0.3))  # OPOV driven 2 deg down
    d[:, 50:, 1] = 0.8 * (t[50:] - t[50])  # FPOV drifting 0.8 deg/s
    phi = deficit_response(linked_model, r[:1])[0]
    clean = (phi @ d[0].reshape(-1)).reshape(length, 4)
    bias = estimate_deficits(linked_model, clean[None], u[:1], r[:1], NOISE_VAR).deficit[0]
    inner = slice(5, length - 15)  # the last samples barely reach the residual
    assert np.sqrt(np.mean((bias[inner] - d[0, inner]) ** 2)) < 0.05  # deg
    noise = rng.normal(size=(n, length, 4)) * np.sqrt(NOISE_VAR)
    est = estimate_deficits(linked_model, clean + noise, u, r, NOISE_VAR)
    w = np.tile(1.0 / NOISE_VAR, length)
    d2 = np.diff(np.eye(length), 2, axis=0)
    k = np.linalg.solve(phi.T @ (w[:, None] * phi) + np.kron(d2.T @ d2, np.eye(2)), phi.T * w)
    sd = np.sqrt(np.einsum("ij,j,ij->i", k, np.tile(NOISE_VAR, length), k))
    z = (est.deficit - bias).reshape(n, -1) / sd  # standardised noise part, N(0, 1)
    # each window's mean square has expectation 1; the windows are independent, so the
    # Monte-Carlo se of their average is their sample sd / sqrt(n)
    per_window = np.mean(z**2, axis=1)
    se = per_window.std(ddof=1) / np.sqrt(n)
    assert abs(per_window.mean() - 1.0) <= 4 * se
    assert se < 0.02  # the check has teeth: a 10% error in the predicted sd is 10 se
    np.testing.assert_allclose(est.position, u + est.deficit)


@pytest.fixture(scope="module")
def stuck_grid(linked_model):  # type: ignore[no-untyped-def]
    """Stuck-valve windows at 10 unseen angles per valve on the two corner sweeps."""
    duration = 18.0
    profiles = list(corner_sweeps(duration))
    grid = {
        "opov-stuck": list(np.linspace(45.25, 49.75, 10)),
        "fpov-stuck": list(np.linspace(53.4, 59.1, 10)),
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)  # 109 %: the hull's edge
        nominal = draw_cases(["none"], 60, seed=1, duration=duration, profiles=profiles)
        aw = AlarmWindows.calibrate(
            simulate_cases(nominal, linked_model, duration=duration)[1].dy2, alpha=0.05
        )
        out = []
        for k, prof in enumerate(profiles):
            cases = draw_cases(
                ["opov-stuck", "fpov-stuck"],
                10,
                seed=2 + k,
                duration=duration,
                profiles=[prof],
                magnitudes=grid,
                onset=(1.0, 3.0),
            )
            _, res = simulate_cases(cases, linked_model, duration=duration)
            sel = aw.select(res.dy2)
            assert sel.complete.all()
            dy, u, r = (aw.extract(a, sel) for a in (res.dy2, res.u, res.r))
            truth = np.array([c.magnitude for c in cases])
            valve = np.array([0 if c.label == "opov-stuck" else 1 for c in cases])
            out.append((dy, u, r, np.diag(aw.cov), truth, valve))
    return out


def test_stuck_angle_from_deficits_on_two_unseen_profiles(linked_model, stuck_grid) -> None:  # type: ignore[no-untyped-def]
    # stuck valves at 10 angles per valve between the paper's training extremes, on two
    # profiles other than the paper's, onsets random in 1-3 s, default sensor noise;
    # no training: the angle is read off the estimated valve position
    for dy, u, r, var, truth, valve in stuck_grid:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            mid = estimate_deficits(linked_model, dy, u, r, var)
            req = estimate_deficits(linked_model, dy, u, r, var, operating_point="request")
        for v in (0, 1):
            sel = valve == v
            err_mid = np.abs(stuck_severity(mid, v)[sel] - truth[sel])
            err_req = np.abs(stuck_severity(req, v)[sel] - truth[sel])
            # measured MAE 0.04 (OPOV) and 0.10-0.18 deg (FPOV); the FPOV angle scheduled
            # on the request alone is 0.7-1.6 deg low: the gain at the midpoint matters
            assert err_mid.mean() < 0.3
            if v == 1:
                assert err_req.mean() > 2 * err_mid.mean()


def test_sensor_bias_is_left_unexplained_by_valve_deficits(linked_model) -> None:  # type: ignore[no-untyped-def]
    prof = steady_profile(106.0, 6.0, 12.0)
    cases = [
        *draw_cases(["sensor-bias:pc_psia"], 6, seed=3, duration=12.0, profiles=[prof]),
        *draw_cases(["opov-frozen"], 6, seed=4, duration=12.0, profiles=[prof]),
    ]
    _, res = simulate_cases(cases, linked_model, duration=12.0)
    est = estimate_deficits(
        linked_model, res.dy2[:, 100:250], res.u[:, 100:250], res.r[:, 100:250], NOISE_VAR
    )
    rms = np.sqrt(np.mean(est.unexplained[:, :, 0] ** 2, axis=1))
    # a step on the Pc sensor alone has no valve explanation: its Pc residual stays
    # (bias 25-60 psia); a frozen valve on a steady profile leaves only noise (6 psia)
    assert rms[:6].min() > 2 * rms[6:].max()


def test_bad_inputs_are_clear_errors(linked_model) -> None:  # type: ignore[no-untyped-def]
    r, u = _schedule(1, 20)
    dy = np.zeros((1, 20, 4))
    with pytest.raises(DataError, match="dy, u and r must be"):
        estimate_deficits(linked_model, dy[:, :, :3], u, r, NOISE_VAR)
    with pytest.raises(ConfigError, match="noise_var must be 4 positive"):
        estimate_deficits(linked_model, dy, u, r, NOISE_VAR[:3])
    with pytest.raises(ConfigError, match="smoothing must be finite and > 0"):
        estimate_deficits(linked_model, dy, u, r, NOISE_VAR, smoothing=0.0)
    with pytest.raises(DataError, match="u must be finite"):
        estimate_deficits(linked_model, dy, np.full_like(u, np.nan), r, NOISE_VAR)
    with pytest.raises(ConfigError, match="operating_point must be 'midpoint' or 'request'"):
        estimate_deficits(linked_model, dy, u, r, NOISE_VAR, operating_point="actual")
    with pytest.raises(ConfigError, match="linked must be a LinkedModel"):
        deficit_response("model", r)  # type: ignore[arg-type]
