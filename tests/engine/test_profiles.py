"""Tests of request profiles and command histories (ssme_detect.engine.profiles)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.engine import (
    CommandHistory,
    RequestProfile,
    flight_profile,
    paper_profile,
    steady_profile,
)
from ssme_detect.engine.trim import MR_RANGE, POWER_RANGE


def test_paper_profile_break_points() -> None:
    # Source: the profiles.py module docstring (this project's stand-in for Fig. 1 of
    # Duyar & Merrill): t = 0, 1, 2.5, 4, 5, 6, 7, 8 s; power 100, 100, 109, 109, 109,
    # 90, 90, 100 %; MR 6.0, 6.0, 6.0, 6.0, 5.5, 5.5, 6.5, 6.0.
    p = paper_profile()
    np.testing.assert_array_equal(p.t_s, [0.0, 1.0, 2.5, 4.0, 5.0, 6.0, 7.0, 8.0])
    np.testing.assert_array_equal(p.power_pct, [100, 100, 109, 109, 109, 90, 90, 100])
    np.testing.assert_array_equal(p.mr, [6.0, 6.0, 6.0, 6.0, 5.5, 5.5, 6.5, 6.0])
    assert p.name == "paper"
    assert p.duration == 8.0


def test_paper_profile_interpolates_linearly() -> None:
    p = paper_profile()
    pw, mr = p.at(np.array([0.5, 1.75, 4.5, 5.5, 6.5, 7.5, 9.0]))
    np.testing.assert_allclose(pw, [100.0, 104.5, 109.0, 99.5, 90.0, 95.0, 100.0])
    np.testing.assert_allclose(mr, [6.0, 6.0, 5.75, 5.5, 6.0, 6.25, 6.0])


def test_flight_profile_shape() -> None:
    # Source: profiles.py docstring / ssme-public-figures.md "Flight profile": 100% at
    # ignition, 104% by 3 s, 67% for max-Q around 30 s, 104% by 60 s, a throttle-down
    # at the end of the 520 s mainstage; MR 6.03 throughout.
    p = flight_profile()
    assert p.duration == 520.0
    pw, mr = p.at(np.array([0.0, 3.0, 30.0, 60.0, 520.0]))
    np.testing.assert_allclose(pw, [100.0, 104.0, 67.0, 104.0, 67.0])
    np.testing.assert_allclose(mr, 6.03)


def test_profiles_are_value_objects() -> None:
    assert paper_profile() == paper_profile()
    assert hash(paper_profile()) == hash(paper_profile())
    assert paper_profile() != flight_profile()
    assert paper_profile() != "paper"


@pytest.mark.parametrize(
    ("t", "pw", "mr", "match"),
    [
        ([0.0, 1.0, 1.0], [100, 100, 100], [6, 6, 6], "increase strictly"),
        ([0.0, 2.0, 1.0], [100, 100, 100], [6, 6, 6], "increase strictly"),
        ([0.5, 1.0], [100, 100], [6, 6], "start at 0"),
        ([0.0, 1.0], [100, 120], [6, 6], "power_pct.*120"),
        ([0.0, 1.0], [50, 100], [6, 6], "power_pct.*50"),
        ([0.0, 1.0], [100, 100], [6, 8], "mr.*8"),
        ([0.0, 1.0], [100, 100], [4.5, 6], "mr.*4.5"),
        ([0.0, 1.0, 2.0], [100, 100], [6, 6, 6], "same length"),
        ([0.0, 1.0], [100, np.nan], [6, 6], "power_pct must be finite"),
        ([], [], [], "non-empty"),
        ([[0.0, 1.0]], [[100, 100]], [[6, 6]], "1-D"),
    ],
)
def test_request_profile_validation(
    t: list[float], pw: list[float], mr: list[float], match: str
) -> None:
    with pytest.raises(ConfigError, match=match):
        RequestProfile(np.array(t), np.array(pw, dtype=float), np.array(mr, dtype=float))


def test_request_profile_envelope_limits_are_inclusive() -> None:
    RequestProfile(np.array([0.0, 1.0]), np.array(POWER_RANGE), np.array(MR_RANGE))


@pytest.mark.parametrize(
    ("t", "o", "f", "match"),
    [
        ([0.0, 0.1, 0.1], [40, 41, 42], [50, 50, 50], "increase strictly"),
        ([0.1, 0.2], [40, 41], [50, 50], "start at 0"),
        ([0.0, 0.1], [40, 95], [50, 50], "opov_cmd_deg.*95"),
        ([0.0, 0.1], [40, 41], [-1, 50], "fpov_cmd_deg.*-1"),
        ([0.0, 0.1], [40, 41, 42], [50, 50], "same length"),
        ([0.0, 0.1], [40, np.inf], [50, 50], "finite"),
    ],
)
def test_command_history_validation(
    t: list[float], o: list[float], f: list[float], match: str
) -> None:
    with pytest.raises(ConfigError, match=match):
        CommandHistory(np.array(t), np.array(o, dtype=float), np.array(f, dtype=float))


def test_on_grid_is_a_zero_order_hold() -> None:
    h = CommandHistory(
        np.array([0.0, 0.1, 0.25]), np.array([10.0, 20.0, 30.0]), np.array([50.0, 60.0, 70.0])
    )
    g = h.on_grid(0.05, 8)  # t = 0, 0.05, ..., 0.35
    assert g.shape == (8, 2)
    # each entry takes effect at its own time and holds until the next; after the last
    # entry it holds for ever
    np.testing.assert_array_equal(g[:, 0], [10, 10, 20, 20, 20, 30, 30, 30])
    np.testing.assert_array_equal(g[:, 1], [50, 50, 60, 60, 60, 70, 70, 70])


def test_on_grid_entry_times_off_the_grid() -> None:
    h = CommandHistory(np.array([0.0, 0.03]), np.array([10.0, 20.0]), np.array([1.0, 2.0]))
    # 0.03 s falls between the 0.02 and 0.04 samples: it shows from 0.04 on
    np.testing.assert_array_equal(h.on_grid(0.02, 4)[:, 0], [10, 10, 20, 20])


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_from_csv_good_file(tmp_path: Path) -> None:
    p = _write(
        tmp_path / "cmds.csv",
        "t_s,opov_cmd_deg,fpov_cmd_deg,extra\n0,47.5,56.5,x\n0.5,48,57,y\n1.25,49.25,58,z\n",
    )
    h = CommandHistory.from_csv(p)
    np.testing.assert_array_equal(h.t_s, [0.0, 0.5, 1.25])
    np.testing.assert_array_equal(h.opov_deg, [47.5, 48.0, 49.25])
    np.testing.assert_array_equal(h.fpov_deg, [56.5, 57.0, 58.0])
    assert h.name == "cmds.csv"
    # column order does not matter
    q = _write(tmp_path / "swapped.csv", "fpov_cmd_deg,t_s,opov_cmd_deg\n56.5,0,47.5\n57,0.5,48\n")
    g = CommandHistory.from_csv(q)
    np.testing.assert_array_equal(g.fpov_deg, [56.5, 57.0])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t_s,opov_cmd_deg\n0,47\n", "missing.*fpov_cmd_deg"),
        ("t_s,opov_cmd_deg,fpov_cmd_deg\n0,abc,56\n", "non-numeric"),
        ("t_s,opov_cmd_deg,fpov_cmd_deg\n0,47,56\n0.04,47,56,1,2\n", "not a readable CSV"),
        ("", "not a readable CSV"),
        ("t_s,opov_cmd_deg,fpov_cmd_deg\n0,47,56\n0.04,,56\n", "finite"),
        ("t_s,opov_cmd_deg,fpov_cmd_deg\n0,47,56\n0.04,120,56\n", "opov_cmd_deg.*120"),
        ("t_s,opov_cmd_deg,fpov_cmd_deg\n0.1,47,56\n", "start at 0"),
    ],
)
def test_from_csv_bad_files(tmp_path: Path, text: str, match: str) -> None:
    p = _write(tmp_path / "bad.csv", text)
    with pytest.raises(DataError, match=match) as info:
        CommandHistory.from_csv(p)
    assert "bad.csv" in str(info.value)


def test_from_csv_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"nope\.csv.*does not exist"):
        CommandHistory.from_csv(tmp_path / "nope.csv")
    with pytest.raises(DataError, match="does not exist"):
        CommandHistory.from_csv(tmp_path)  # a folder is not a file


def test_steady_profile() -> None:
    p = steady_profile(90.0, 6.0, 2.0)
    np.testing.assert_array_equal(p.t_s, [0.0, 2.0])
    np.testing.assert_array_equal(p.power_pct, [90.0, 90.0])
    np.testing.assert_array_equal(p.mr, [6.0, 6.0])
    assert p.duration == 2.0
    assert steady_profile(100, 6).duration == 8.0


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((100.0, 6.0, -1.0), "duration.*-1"),
        ((100.0, 6.0, 0.0), "duration"),
        ((100.0, 6.0, float("nan")), "duration"),
        ((150.0, 6.0, 1.0), "power.*150"),
        ((100.0, 7.5, 1.0), "mr.*7.5"),
    ],
)
def test_steady_profile_errors(args: tuple[float, float, float], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        steady_profile(*args)
