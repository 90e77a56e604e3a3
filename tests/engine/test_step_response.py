"""Step responses: a time to 63 % only where the response is monotone (issue 19)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine import CommandHistory, EngineModel, SSMEPlant, step_response
from ssme_detect.engine.analysis import describe_response

DT = 0.004


def test_a_first_order_response_has_its_time_constant() -> None:
    t = np.arange(2000) * DT
    tau = 0.1
    dy = 3.0 * (1.0 - np.exp(-t / tau))
    t63, mono, peak, _, settle = describe_response(dy, 3.0, DT)
    assert mono
    assert t63 == pytest.approx(tau, abs=DT)
    assert peak == pytest.approx(3.0, rel=1e-6)
    assert settle == pytest.approx(-tau * math.log(0.02), abs=DT)  # within 2 %: 3.9 tau


def test_an_underdamped_response_reports_its_overshoot_not_a_time_constant() -> None:
    zeta, wn = 0.3, 20.0
    t = np.arange(2000) * DT
    wd = wn * math.sqrt(1 - zeta**2)
    dy = 1.0 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    t63, mono, peak, t_peak, _ = describe_response(dy, 1.0, DT)
    assert not mono
    assert math.isnan(t63)
    # the textbook overshoot exp(-zeta pi / sqrt(1 - zeta^2)) at t = pi / wd
    assert peak - 1.0 == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-3)
    assert t_peak == pytest.approx(math.pi / wd, abs=DT)


def test_the_fpov_to_hpot_response_is_not_monotone(model: EngineModel) -> None:
    """0.3 reported a t63 of 0.012 s for it: the time of its dip, not of its settling."""
    s = step_response(model, 104.5, 6.03, "fpov")
    assert not s.monotone["s_hpot_rpm"]
    assert math.isnan(s.t63_s["s_hpot_rpm"])
    final = s.gain["s_hpot_rpm"] * s.step_deg
    assert final < 0
    assert s.peak["s_hpot_rpm"] < 3.0 * final
    assert s.monotone["s_hpft_rpm"]
    assert s.t63_s["s_hpft_rpm"] > 0


def test_a_command_history_carries_a_ccv_demand() -> None:
    h = CommandHistory(np.array([0.0, 1.0]), np.array([40.0, 41.0]), np.array([50.0, 50.0]),
                       ccv_frac=np.array([0.9, 0.95]))  # fmt: skip
    np.testing.assert_array_equal(h.ccv_on_grid(0.5, 4), [0.9, 0.9, 0.95, 0.95])
    plain = CommandHistory(np.array([0.0]), np.array([40.0]), np.array([50.0]))
    assert np.all(np.isnan(plain.ccv_on_grid(0.5, 3)))
    assert h != CommandHistory(h.t_s, h.opov_deg, h.fpov_deg)
    with pytest.raises(ConfigError, match="ccv_frac"):
        CommandHistory(h.t_s, h.opov_deg, h.fpov_deg, ccv_frac=np.array([0.5, 1.5]))
    with pytest.raises(ConfigError, match="ccv_frac"):
        CommandHistory(h.t_s, h.opov_deg, h.fpov_deg, ccv_frac=np.array([0.5]))


def test_the_plant_holds_the_ccv_at_its_operating_point(model: EngineModel) -> None:
    """At 80 % power the CCV is partly open and would follow every Pc excursion."""
    from ssme_detect.engine import trim

    tp = trim(model, 80.0, 6.0)
    n = 100
    u = np.tile([tp.opov_deg, tp.fpov_deg], (n, 1))
    u[20:] += [2.0, 0.0]  # a 2 deg OPOV step raises Pc
    hold = SSMEPlant(model, outputs=("pc_psia", "ccv_pos_frac"))
    follow = SSMEPlant(model, outputs=("pc_psia", "ccv_pos_frac"), ccv="pc")
    yh, yf = hold.simulate(u), follow.simulate(u)
    assert np.ptp(yh[:, 1]) < 1e-9
    assert np.ptp(yf[:, 1]) > 1e-3
    assert yh[-1, 0] > yh[0, 0] + 20.0
    with pytest.raises(ConfigError, match="ccv"):
        SSMEPlant(model, ccv="command")  # type: ignore[arg-type]
