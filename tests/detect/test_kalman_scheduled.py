"""The scheduled Kalman filter equals filterpy run on each record, and reduces to dy2."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect.kalman_scheduled import ScheduledKalman
from ssme_detect.engine.sensors import DEFAULT_NOISE
from ssme_detect.engine.simulate import Scenario, simulate_batch
from ssme_detect.ssme.engine_residuals import engine_residuals

R = np.array([DEFAULT_NOISE[c] ** 2 for c in ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")])


@pytest.fixture(scope="module")
def records(linked_model):  # type: ignore[no-untyped-def]
    runs = simulate_batch([Scenario("paper", seed=i) for i in range(3)], duration=4.0)
    return engine_residuals(runs, linked_model, "paper")


def _filterpy_reference(lm, q: float, u, y, sched):  # type: ignore[no-untyped-def]
    """filterpy on one record, the affine terms folded into its control input."""
    from filterpy.kalman import KalmanFilter

    mats = lm.scheduled(sched)
    n, p, m = lm.n_states, lm.n_outputs, lm.n_inputs
    kf = KalmanFilter(dim_x=n, dim_z=p, dim_u=m + p)
    kf.Q, kf.R, kf.x, kf.P = q * np.eye(n), np.diag(R), np.zeros((n, 1)), q * np.eye(n)
    out = np.empty_like(y)
    for k in range(y.shape[0]):
        j = max(k - 1, 0)
        kf.H = mats.c[j]
        kf.update((y[k] - mats.y0[j])[:, None])
        out[k] = np.asarray(kf.y).ravel()
        kf.F = mats.a0 + mats.gain[k] @ mats.c[j]
        kf.B = np.hstack([mats.b[k], mats.gain[k]])
        ctrl = np.r_[u[k] - mats.u0[k], mats.y0[j] - mats.y0[k]]
        kf.predict(u=ctrl[:, None])
    return out


def test_equals_filterpy_on_each_record(linked_model, records) -> None:  # type: ignore[no-untyped-def]
    kf = ScheduledKalman(linked_model, 1e-4, R)
    got = kf.run(records.u, records.y, records.r).innovations
    for i in range(2):
        ref = _filterpy_reference(linked_model, 1e-4, records.u[i], records.y[i], records.r[i])
        np.testing.assert_allclose(got[i], ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    shared = kf.run(records.u, records.y, records.r[:1]).innovations
    np.testing.assert_allclose(shared, got, rtol=1e-9, atol=1e-9)


def test_without_correction_the_innovations_are_dy2(linked_model, records) -> None:  # type: ignore[no-untyped-def]
    # a vanishing Q over a huge R gives K = 0: the filter is the state-space model (12)
    kf = ScheduledKalman(linked_model, 1e-30, R * 1e30)
    got = kf.run(records.u, records.y, records.r[:1]).innovations
    np.testing.assert_allclose(got, records.dy2, atol=1e-8 * np.abs(records.dy2).max())


def test_bad_input(linked_model, records) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match="q must be"):
        ScheduledKalman(linked_model, np.eye(3), R)
    kf = ScheduledKalman(linked_model, 1e-4, R)
    with pytest.raises(DataError, match=r"r \(the schedule\) is required"):
        kf.run(records.u, records.y)
    with pytest.raises(DataError, match="u must be"):
        kf.run(records.u[..., :1], records.y, records.r)
