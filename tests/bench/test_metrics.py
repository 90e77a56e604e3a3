"""The benchmark's metrics on cases whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import poisson

from ssme_detect.bench.metrics import (
    confusion,
    detection_delays,
    garwood_rate,
    roc,
    summarise_delays,
)
from ssme_detect.core.errors import ConfigError, DataError


def test_delays_count_from_binding_and_sort_out_early_and_missed_runs() -> None:
    alarm = np.array([60, 40, -1, 500, 75, 30])
    bind = np.array([50, 50, 50, 50, np.nan, -1])
    delay, early = detection_delays(alarm, bind, dt=0.04, horizon_s=8.0)
    assert delay[0] == pytest.approx(0.4)  # 10 samples after binding
    assert np.isnan(delay[1])
    assert early[1]
    assert np.isnan(delay[2])
    assert not early[2]
    assert np.isnan(delay[3])  # 18 s after binding: beyond the horizon, a miss
    assert np.isnan(delay[4])
    assert np.isnan(delay[5])
    with pytest.raises(DataError, match=r"bind must be \(6,\)"):
        detection_delays(alarm, bind[:3], dt=0.04, horizon_s=8.0)


def test_delay_summary() -> None:
    d = np.r_[np.linspace(0.1, 2.0, 20), [np.nan] * 5]
    s = summarise_delays(d)
    assert s.n == 25
    assert s.missed_rate == pytest.approx(0.2)
    assert s.median_s == pytest.approx(np.median(d[:20]))
    assert s.p95_s == pytest.approx(np.percentile(d[:20], 95))
    none = summarise_delays(np.full(4, np.nan))
    assert none.median_s is None
    assert none.missed_rate == 1.0


def test_garwood_interval_matches_its_table_and_covers() -> None:
    # 0 events: upper 95 % limit 3.689 (Garwood 1936); 1 event: 0.0253 .. 5.572
    r0 = garwood_rate(0, 1.0)
    assert r0.lo == 0.0
    assert r0.hi == pytest.approx(3.689, abs=5e-4)
    r1 = garwood_rate(1, 1.0)
    assert r1.lo == pytest.approx(0.0253, abs=5e-4)
    assert r1.hi == pytest.approx(5.572, abs=5e-4)
    assert garwood_rate(4, 10.0).per_hour == pytest.approx(0.4)
    # exact coverage of the exact interval, summed over the Poisson law: >= 95 %
    for mu in (0.5, 3.0, 12.0):
        k = np.arange(0, 80)
        cover = sum(
            poisson.pmf(j, mu)
            for j in k
            if garwood_rate(int(j), 1.0).lo <= mu <= garwood_rate(int(j), 1.0).hi
        )
        assert cover >= 0.95
    with pytest.raises(ConfigError, match="hours must be > 0"):
        garwood_rate(1, 0.0)


def test_roc_auc_is_one_when_separated_and_half_when_not() -> None:
    rng = np.random.default_rng(0)
    fpr, tpr, _, auc = roc(rng.normal(10, 1, 50), rng.normal(0, 1, 50))
    assert auc == 1.0
    assert fpr[0] == 0.0
    assert tpr[-1] == 1.0
    n1 = n2 = 400
    _, _, _, auc = roc(rng.normal(size=n1), rng.normal(size=n2))
    se = np.sqrt((n1 + n2 + 1) / (12 * n1 * n2))  # Mann-Whitney, no difference
    assert abs(auc - 0.5) <= 4 * se
    with pytest.raises(DataError, match="must both hold runs"):
        roc(np.array([]), np.array([1.0]))


def test_confusion_matrix_rows_are_true_labels() -> None:
    out = confusion(["a", "a", "b", "c"], ["a", "b", "b", "a"], ["a", "b", "c"])
    assert out == {"labels": ["a", "b", "c"], "matrix": [[1, 1, 0], [0, 1, 0], [1, 0, 0]]}
    with pytest.raises(DataError, match="missing"):
        confusion(["a"], ["z"], ["a"])


def test_rate_check_names_the_detectors_whose_interval_misses_the_target() -> None:
    from ssme_detect.bench.metrics import garwood_rate
    from ssme_detect.bench.report import rate_check

    hours = 10.0

    def det(k: int) -> dict:  # type: ignore[type-arg]
        r = garwood_rate(k, hours)
        return {"false_alarms": k, "far_ci_per_hour": [r.lo, r.hi]}

    # at 1/h over 10 h: 10 is on target, 0 (0-0.37/h) and 25 (1.62-3.69/h) miss it, and
    # both miss it at the simultaneous level of three too (98.3 %: 0-0.48/h, 1.46-3.98/h)
    doc = {"settings": {"target_per_hour": 1.0, "false_alarms": "firing"}, "engine_hours": hours,
           "detectors": {"a": det(10), "b": det(0), "c": det(25)}}  # fmt: skip
    text = rate_check(doc)
    assert text.startswith("False alarms against the target: 2 of 3 detectors' 95 % intervals")
    assert "(`b`, `c`;" in text
    assert "2 lie outside the simultaneous intervals (98.3 % each" in text
    assert "Out of reach" not in text
    # a deterministic statistic: no calibration alarm at its threshold of 40 allowed
    doc["detectors"]["b"]["calibration_alarms"] = {"x1": [0, 40]}
    doc["detectors"]["c"]["calibration_alarms"] = {"x1": [40, 40]}
    tail = rate_check(doc).split(" Out of reach of the target: ")[1]
    assert tail.startswith("`b` (fewer calibration alarms than allowed")
    # restarted after each alarm, a count may step past the allowed one: not a sign
    doc["settings"]["false_alarms"] = "restart"
    assert "Out of reach" not in rate_check(doc)
    doc["detectors"] = {"a": det(10)}
    assert "0 of 1 detectors' 95 % intervals exclude 1/h (none;" in rate_check(doc)
