"""Hypothesis-fit features and base estimates on valve traces whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.classify.windows import WindowSelection
from ssme_detect.core.errors import DataError
from ssme_detect.ssme.deficits import DeficitEstimate
from ssme_detect.ssme.evidence import Evidence, base_estimate, component_of
from ssme_detect.ssme.features import FEATURE_NAMES, window_features

L, LEAD, DT = 200, 10, 0.04
SD = np.array([6.0, 0.018, 35.0, 22.0])


def _traces() -> tuple[DeficitEstimate, np.ndarray]:
    """Three windows: OPOV stuck at 48, OPOV frozen at 47, FPOV drifting at -1 deg/s."""
    t = np.arange(L) * DT
    u = np.empty((3, L, 2))
    u[:, :, 0] = 45.0 + 7.0 * t / t[-1]  # OPOV command ramps 45 -> 52 deg
    u[:, :, 1] = 57.0 - 2.0 * np.sin(t)
    pos = u.copy()
    pos[0, :, 0] = np.minimum(u[0, :, 0], 48.0)
    pos[1, LEAD:, 0] = 47.0
    pos[2, LEAD:, 1] += -1.0 * (t[LEAD:] - t[LEAD])
    unexplained = np.zeros((3, L, 4))
    unexplained[2, :, 0] = 3.0 * t  # 3 psia/s on Pc
    return DeficitEstimate(pos - u, pos, unexplained), u


def _evidence(est: DeficitEstimate, u: np.ndarray) -> Evidence:
    n = est.deficit.shape[0]
    sel = WindowSelection(np.zeros(n, int), np.full(n, LEAD), np.zeros(n, int), np.ones(n, bool))
    feats = window_features(est, u, SD, lead=LEAD)
    return Evidence(sel, np.arange(n), feats, est, SD)


def test_features_read_each_hypothesis_off_its_trace() -> None:
    est, u = _traces()
    f = dict(zip(FEATURE_NAMES, window_features(est, u, SD, lead=LEAD).T, strict=True))
    assert len(FEATURE_NAMES) == 32
    umax = u[0, LEAD:-10, 0].max()
    assert f["opov.stuck_gap"][0] == pytest.approx(48.0 - umax, abs=1e-9)
    assert f["opov.stuck_rms"][0] == pytest.approx(0.0, abs=1e-9)  # the stuck fit is exact
    assert f["opov.frozen_rms"][1] == pytest.approx(0.0, abs=1e-9)  # the frozen fit is exact
    assert f["opov.frozen_rms"][0] > 0.5  # a stuck valve is no frozen one here
    assert f["fpov.drift_rate"][2] == pytest.approx(-1.0, rel=1e-9)
    assert f["fpov.drift_rms"][2] == pytest.approx(0.0, abs=1e-9)
    assert f["pc.slope"][2] == pytest.approx(3.0 / 6.0, rel=1e-9)  # in sigma per second
    assert f["opov.max"][0] == pytest.approx(0.0, abs=1e-12)  # stuck: never above command


def test_base_estimates_and_components() -> None:
    est, u = _traces()
    ev = _evidence(est, u)
    assert base_estimate("opov-stuck", ev)[0] == pytest.approx(48.0)
    assert base_estimate("opov-frozen", ev)[1] == pytest.approx(47.0)
    assert base_estimate("fpov-drift", ev)[2] == pytest.approx(-1.0)
    assert base_estimate("sensor-drift:pc_psia", ev)[2] == pytest.approx(3.0)
    np.testing.assert_array_equal(base_estimate("fuel-leak", ev), 0.0)
    assert component_of("opov-frozen") == "opov"
    assert component_of("sensor-bias:pc_psia") == "pc_psia"
    assert component_of("hpft-efficiency") == "hpft"
    assert component_of("fuel-leak") == "fuel-leak"
    sub = ev.take(np.array([2]))
    assert len(sub) == 1
    assert base_estimate("fpov-drift", sub)[0] == pytest.approx(-1.0)


def test_features_reject_mismatched_commands() -> None:
    est, u = _traces()
    with pytest.raises(DataError, match="u must be"):
        window_features(est, u[:, :100], SD, lead=LEAD)
    with pytest.raises(DataError, match="leave fewer than 5"):
        window_features(est, u, SD, lead=195)


def test_stuck_and_frozen_are_told_apart_only_when_the_command_dips() -> None:
    from ssme_detect.ssme.evidence import stuck_or_frozen

    t = np.arange(L) * DT
    u = np.empty((2, L, 2))
    u[:, :, 1] = 57.0
    u[0, :, 0] = 48.0 + 3.0 * t / t[-1]  # rises through 48.5 and on: never back below
    u[1, :, 0] = 49.0 + 2.0 * np.sin(t)  # binds, then dips to 47 and back
    pos = u.copy()
    pos[:, :, 0] = np.minimum(u[:, :, 0], 48.5)  # stuck at 48.5 in both
    est = DeficitEstimate(pos - u, pos, np.zeros((2, L, 4)))
    twins = stuck_or_frozen(_evidence(est, u), 0)
    # rising command: a valve frozen at 48.5 when it got there would sit exactly where
    # this stuck one does; dipping command: the stuck valve followed it down after
    # binding, a frozen one would not have
    assert twins.tolist() == [True, False]
