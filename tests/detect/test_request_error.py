"""The schedule-driven prediction of a model's transient error (``RequestErrorModel``)."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect import RequestErrorModel

DT = 0.1


def _ramps(rng: np.random.Generator, n_runs: int, n: int) -> np.ndarray:
    """Schedules of two variables that hold and ramp at random (R, N, 2)."""
    steps = rng.choice([0.0, 0.0, 1.0, -1.0], size=(n_runs, n, 2)) * rng.uniform(
        0, 2, (n_runs, n, 2)
    )
    return 50.0 + np.cumsum(steps, axis=1)


def test_an_exact_response_is_recovered() -> None:
    # residual = b + sum_j B_j rate_{k-j}, noise-free, within the memory: the fit with a
    # negligible ridge returns b and B to rounding
    rng = np.random.default_rng(3)
    model = RequestErrorModel(memory_s=0.5, ridge=1e-12)
    lags = 5
    sched = _ramps(rng, 6, 200)
    rate = np.diff(sched, axis=1, prepend=sched[:, :1]) / DT
    b = np.array([0.3, -1.0, 2.0])
    taps = rng.normal(size=(lags, 2, 3))
    res = np.broadcast_to(b, (6, 200, 3)).copy()
    for j in range(lags):
        res[:, j:] += rate[:, : 200 - j] @ taps[j]
    res[:, :3] = np.nan  # a burn-in: left out of the fit
    model.fit([res[:3], res[3:]], [sched[:3], sched[3:]], DT)
    want = np.concatenate([b[None], taps.reshape(-1, 3)])
    np.testing.assert_allclose(model.coef_, want, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(model.predict(sched, DT)[:, 3:], res[:, 3:], rtol=1e-6, atol=1e-8)
    # a schedule held from its start is at rest: the prediction is the intercept
    held = np.full((40, 2), 70.0)
    np.testing.assert_allclose(model.predict(held, DT), np.broadcast_to(b, (40, 3)), atol=1e-8)


def test_bad_input_is_refused_by_name() -> None:
    model = RequestErrorModel(memory_s=0.3)
    with pytest.raises(ConfigError, match="must be fitted before predict"):
        model.predict(np.zeros((5, 2)), DT)
    with pytest.raises(ConfigError, match="memory_s"):
        RequestErrorModel(memory_s=0.0)
    with pytest.raises(ConfigError, match="ridge"):
        RequestErrorModel(ridge=-1.0)
    rng = np.random.default_rng(0)
    sched = _ramps(rng, 2, 50)
    res = rng.normal(size=(2, 50, 3))
    with pytest.raises(ConfigError, match="one schedule per residual"):
        model.fit([res], [sched, sched], DT)
    with pytest.raises(DataError, match=r"residuals\[0\] must be \(R, N, p\) with the N = 50"):
        model.fit([res[:, :40]], [sched], DT)
    with pytest.raises(
        DataError, match=r"scheds\[0\] must be \(N, c\), \(1, N, c\) or one schedule per run"
    ):
        model.fit([res], [np.concatenate([sched, sched[:1]])], DT)
    with pytest.raises(DataError, match="sched must be a finite"):
        model.fit([res], [np.full((2, 50, 2), np.nan)], DT)
    model.fit([res], [sched], DT)
    with pytest.raises(DataError, match=r"dt must be the fitted 0\.1 s; got 0\.04"):
        model.predict(sched, 0.04)
    with pytest.raises(DataError, match="sched must have 2 variables"):
        model.predict(np.zeros((50, 3)), DT)
