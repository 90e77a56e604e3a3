"""``step_streams``: the rows of many streams kept by the caller, stepped like ``run``."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import DataError
from ssme_detect.detect import CUSUM, GLR, DetectorBank, GaussianShift


@pytest.mark.parametrize(
    "make",
    [
        lambda: CUSUM(GaussianShift(np.array([0.8, 0.0]), np.eye(2)), 4.0),
        lambda: GLR(np.eye(2), 12.0, window=10),
        lambda: DetectorBank(
            [CUSUM(GaussianShift(np.array([s, 0.0]), np.eye(2)), 5.0) for s in (0.5, -0.5)]
        ),
    ],
)
def test_stepping_a_subset_of_streams_equals_the_batch_run(make) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(7)
    r = rng.normal(size=(3, 400, 2)) + np.array([0.6, 0.0]) * (np.arange(400) > 200)[None, :, None]
    r[1, 50:53] = np.nan  # a dropout: skipped as the batch skips it
    det = make()
    batch = det.run(r)
    assert batch.alarm.sum() > 5  # restarts happen: the comparison covers them
    state = det.new_state(3)
    alarm = np.zeros((3, 400), dtype=bool)
    for k in range(400):
        rows = np.array([0, 2]) if k % 3 else np.array([0, 1, 2])
        sub = {key: val[rows] for key, val in state.items()}
        kept = {key: val.copy() for key, val in sub.items()}
        new, _stat, hit, _skip = det.step_streams(sub, r[rows, k])
        for key, val in kept.items():  # the state passed in is left as it was
            np.testing.assert_array_equal(sub[key], val)
        for key, val in new.items():
            state[key][rows] = val
        alarm[rows, k] = hit
        if k % 3:  # stream 1 missed this tick: give it its sample now, alone
            sub = {key: val[[1]] for key, val in state.items()}
            new, _stat, hit, _skip = det.step_streams(sub, r[[1], k])
            for key, val in new.items():
                state[key][[1]] = val
            alarm[1, k] = hit[0]
    np.testing.assert_array_equal(alarm, batch.alarm)
    with pytest.raises(DataError, match="r must have shape"):
        det.step_streams(det.new_state(1), np.zeros(2))
