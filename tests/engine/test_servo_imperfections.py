"""Per-valve servo imperfections (none by default): play, added lag, slew limit, and the
flow characteristic, each checked against its definition on open-loop command steps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine import CommandHistory, EngineModel, simulate
from ssme_detect.engine import layout as L

DT = 0.01


@pytest.fixture(scope="module")
def base() -> EngineModel:
    return EngineModel()


def _run(model: EngineModel, t: np.ndarray, opov: np.ndarray, fpov: np.ndarray, dur: float):  # type: ignore[no-untyped-def]
    r = simulate(CommandHistory(t, opov, fpov), noise="none", seed=None, model=model,
                 duration=dur, dt=DT)  # fmt: skip
    return r.select(["opov_pos_deg", "fpov_pos_deg", "pc_psia"])


def test_defaults_are_no_imperfection(base: EngineModel) -> None:
    c = base.coef
    assert c[L.C_OPOV_K_X] == c[L.C_FPOV_K_X] == 1.0
    assert c[L.C_OPOV_TAU_X] == c[L.C_FPOV_TAU_X] == 0.0
    assert c[L.C_OPOV_PLAY] == c[L.C_FPOV_PLAY] == 0.0
    assert math.isinf(c[L.C_OPOV_SLEW])
    assert math.isinf(c[L.C_FPOV_SLEW])
    with pytest.raises(ConfigError, match=r"layout\.C_"):
        base.off_design({99: 1.0})


def test_play_stops_half_its_width_short_and_holds_over_a_reversal(base: EngineModel) -> None:
    w = 1.0
    eng = base.off_design({L.C_OPOV_PLAY: w})
    t = np.array([0.0, 0.5, 1.5, 2.5])
    o = np.array([60.0, 62.0, 61.6, 61.6])  # step up 2 deg, then back 0.4 deg (< w)
    f = np.full(4, 55.0)
    x = _run(eng, t, o, f, 2.5)
    k1, k2 = int(1.45 / DT), int(2.45 / DT)
    # after the step the valve settles w/2 short of its command ...
    assert x[k1, 0] == pytest.approx(62.0 - w / 2, abs=0.01)
    # ... and does not follow a reversal smaller than the play
    assert x[k2, 0] == pytest.approx(x[k1, 0], abs=1e-6)
    assert x[k2, 1] == pytest.approx(55.0, abs=1e-9)  # the other valve has none


def test_added_lag_slows_the_step_response(base: EngineModel) -> None:
    tau0 = base.coef[L.C_ACT_TAU]
    extra = 0.2
    eng = base.off_design({L.C_FPOV_TAU_X: extra})
    t = np.array([0.0, 0.2])
    o = np.full(2, 60.0)
    f = np.array([55.0, 55.5])  # 0.5 deg: well inside the slew-rate limit's linear range
    x = _run(eng, t, o, f, 1.5)
    frac = (x[:, 1] - 55.0) / 0.5
    t63 = (np.argmax(frac >= 1.0 - math.exp(-1.0)) * DT) - 0.2
    assert t63 == pytest.approx(tau0 + extra, abs=2 * DT)


def test_slew_limit_bounds_the_position_rate(base: EngineModel) -> None:
    slew = 5.0
    eng = base.off_design({L.C_OPOV_SLEW: slew})
    t = np.array([0.0, 0.2])
    x = _run(eng, t, np.array([55.0, 65.0]), np.full(2, 55.0), 3.0)
    rate = np.diff(x[:, 0]) / DT
    assert rate.max() <= slew * (1 + 1e-6)
    assert rate.max() == pytest.approx(slew, rel=0.02)  # it reaches the limit on a 10 deg step
    assert x[-1, 0] == pytest.approx(65.0, abs=0.05)


def test_flow_characteristic_changes_flow_off_the_design_angle(base: EngineModel) -> None:
    th_d = base.coef[L.C_TH_OPOV_D]
    eng = base.off_design({L.C_OPOV_K_X: 1.2})
    t = np.array([0.0])
    f = np.full(1, base.coef[L.C_TH_FPOV_D])
    at_design = [_run(m, t, np.full(1, th_d), f, 0.1)[0, 2] for m in (base, eng)]
    assert at_design[1] == pytest.approx(at_design[0], rel=1e-9)  # same area at theta_d
    below = [_run(m, t, np.full(1, th_d - 8.0), f, 0.1)[0, 2] for m in (base, eng)]
    assert below[1] < below[0] - 1.0  # a steeper characteristic: less area below theta_d
