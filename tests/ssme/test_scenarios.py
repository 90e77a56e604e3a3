"""Fault-case libraries: random profiles and faults of every mode, drawn reproducibly."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.engine.faults import FAULT_MODES, parse_fault
from ssme_detect.ssme.scenarios import (
    DIAGNOSIS_MODES,
    draw_cases,
    mode_draw,
    random_profile,
    simulate_cases,
)


def test_random_profiles_stay_in_their_box_and_are_valid() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = random_profile(rng, 12.0, n_segments=int(rng.integers(1, 6)))
        assert p.t_s[0] == 0.0
        assert p.t_s[-1] == pytest.approx(12.0)
        assert np.all(np.diff(p.t_s) > 0)
        assert p.power_pct.min() >= 100.0
        assert p.power_pct.max() <= 109.0
        assert p.mr.min() >= 5.5
        assert p.mr.max() <= 6.5


def test_random_profiles_are_reproducible_and_reject_a_short_duration() -> None:
    a = random_profile(np.random.default_rng(3), 10.0)
    b = random_profile(np.random.default_rng(3), 10.0)
    assert a == b
    with pytest.raises(ConfigError, match="duration must exceed"):
        random_profile(np.random.default_rng(0), 3.0, n_segments=4)
    with pytest.raises(ConfigError, match="rng must be a numpy Generator"):
        random_profile(0, 10.0)  # type: ignore[arg-type]


def test_every_engine_fault_mode_has_a_diagnosis_label() -> None:
    covered = {parse_fault(m.spec(m.hi, 0.0)).mode for m in DIAGNOSIS_MODES}
    assert covered == set(FAULT_MODES)


def test_drawn_cases_follow_their_ranges_signs_and_grids() -> None:
    labels = ["opov-stuck", "sensor-bias:pc_psia", "opov-frozen", "none"]
    cases = draw_cases(labels, 60, seed=1, duration=12.0, onset=(1.0, 4.0))
    assert [c.label for c in cases] == [lab for lab in labels for _ in range(60)]
    stuck = np.array([c.magnitude for c in cases[:60]])
    assert stuck.min() >= 45.0
    assert stuck.max() <= 50.0
    bias = np.array([c.magnitude for c in cases[60:120]])
    assert np.abs(bias).min() >= 25.0
    assert np.abs(bias).max() <= 60.0
    # signed magnitudes take both signs: P(all 60 one sign) = 2 * 2^-60
    assert (bias > 0).any()
    assert (bias < 0).any()
    assert all(np.isnan(c.magnitude) for c in cases[120:])  # frozen and none
    onsets = np.array([c.onset_s for c in cases[:180]])
    assert onsets.min() >= 1.0
    assert onsets.max() <= 4.0
    assert all(np.isnan(c.onset_s) for c in cases[180:])
    assert draw_cases(labels, 60, seed=1, duration=12.0)[5] == cases[5]
    grid = draw_cases(
        ["fpov-stuck"], 6, seed=2, duration=12.0, magnitudes={"fpov-stuck": [54.0, 56.0]}
    )
    assert [c.magnitude for c in grid] == [54.0, 56.0] * 3


def test_bad_labels_and_onsets_are_clear_errors() -> None:
    with pytest.raises(ConfigError, match="label must be one of"):
        draw_cases(["opov-sticky"], 2, seed=0, duration=10.0)
    with pytest.raises(ConfigError, match="onset must satisfy"):
        draw_cases(["opov-stuck"], 2, seed=0, duration=10.0, onset=(2.0, 11.0))
    with pytest.raises(ConfigError, match="label must be one of"):
        mode_draw("leak")


def test_simulated_cases_carry_their_fault_and_schedule(linked_model) -> None:  # type: ignore[no-untyped-def]
    cases = draw_cases(["fpov-stuck", "none"], 2, seed=4, duration=6.0, onset=(1.0, 2.0))
    runs, res = simulate_cases(cases, linked_model, duration=6.0)
    assert res.dy2.shape == (4, 150, 4)
    for i, c in enumerate(cases):
        power, mr = c.profile.at(res.t_s)
        np.testing.assert_allclose(res.r[i], np.stack([power, mr], axis=1))
        faults = runs[i].meta["faults"]
        if c.label == "none":
            assert faults == []
        else:
            assert faults[0]["mode"] == "fpov-stuck"
            assert faults[0]["args"][0] == pytest.approx(c.magnitude, rel=1e-5)
            assert faults[0]["onset_s"] == pytest.approx(c.onset_s, rel=1e-5)
