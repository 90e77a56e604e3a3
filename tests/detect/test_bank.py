"""The detector bank: first member to alarm wins, and every member restarts."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.detect import CUSUM, GaussianShift
from ssme_detect.detect.bank import DetectorBank


def _shifts() -> tuple[GaussianShift, GaussianShift]:
    cov = np.eye(2)
    return GaussianShift(np.array([1.0, 0.0]), cov), GaussianShift(np.array([0.0, 1.0]), cov)


def test_a_bank_of_one_is_the_member() -> None:
    rng = np.random.default_rng(0)
    r = rng.standard_normal((5, 300, 2)) + np.r_[0.4, 0.0]
    a, _ = _shifts()
    single = CUSUM(a, 6.0, two_sided=True).run(r)
    bank = DetectorBank([CUSUM(a, 6.0, two_sided=True)]).run(r)
    np.testing.assert_array_equal(bank.alarm, single.alarm)
    np.testing.assert_allclose(bank.statistic, single.statistic)


def test_the_bank_alarms_on_either_member_and_restarts_both() -> None:
    a, b = _shifts()
    r = np.zeros((1, 40, 2))
    r[0, 10:, 1] = 2.0  # only the second hypothesis gains
    bank = DetectorBank([CUSUM(a, 5.0), CUSUM(b, 5.0)], names=("a", "b"))
    res = bank.run(r)
    first = int(np.argmax(res.alarm[0]))
    alone = CUSUM(b, 5.0).run(r)
    assert first == int(np.argmax(alone.alarm[0]))
    # after the alarm both restart from 0, so the next alarm comes as far after as the first
    nxt = first + 1 + int(np.argmax(res.alarm[0, first + 1 :]))
    assert nxt - first == first + 1 - 10
    # the bank statistic is the larger member statistic
    assert res.statistic[0, first - 1] == pytest.approx(alone.statistic[0, first - 1])


def test_bad_members() -> None:
    a, _ = _shifts()
    with pytest.raises(ConfigError, match="members must be a non-empty list"):
        DetectorBank([])
    with pytest.raises(ConfigError, match="share one residual dimension"):
        DetectorBank([CUSUM(a, 1.0), CUSUM(GaussianShift.scalar(1.0), 1.0)])
    with pytest.raises(ConfigError, match="one name per member"):
        DetectorBank([CUSUM(a, 1.0)], names=("x", "y"))


def test_the_block_path_equals_the_per_sample_recursion_with_many_restarts() -> None:
    """The bank runs its members' compiled blocks and re-runs a stream after each alarm;
    the result must be the per-sample recursion's (``update``), restarts, gaps and all."""
    from ssme_detect.detect import GLR, MEWMA

    rng = np.random.default_rng(4)
    a, _ = _shifts()
    r = rng.standard_normal((3, 2000, 2)) + np.r_[0.3, -0.2]
    r[1, 500:520] = np.nan
    members = [
        CUSUM(a, 3.0, two_sided=True),
        MEWMA(np.eye(2), 0.2, 9.0),
        GLR(np.eye(2), 12.0, window=8),
    ]
    bank = DetectorBank(members, names=("cusum", "mewma", "glr"))
    batch = bank.run(r)
    assert batch.alarm.sum() > 100  # restarts are exercised
    for i in range(3):
        bank.reset()
        hits = [k for k in range(2000) if bank.update(r[i, k]) is not None]
        assert hits == list(np.flatnonzero(batch.alarm[i]))
    bank.reset()
    chunks = [bank.run(r[:, k : k + 333], carry=True) for k in range(0, 2000, 333)]
    np.testing.assert_array_equal(np.concatenate([c.alarm for c in chunks], axis=1), batch.alarm)
    np.testing.assert_allclose(
        np.concatenate([c.statistic for c in chunks], axis=1), batch.statistic
    )


def test_the_bank_is_exported() -> None:
    import ssme_detect.detect as detect

    assert detect.DetectorBank is DetectorBank
