"""MEWMA: run lengths against published tables, direction invariance, streaming == batch.

Reference values: Rigdon (1995b), *Stat. Probab. Lett.* 24, Tab. 1 (as quoted in the
examples of R's ``spc::mewma.arl``, S. Knoth): lambda = 0.1, p = 4, h = 12.73 gives
ARL0 = 200; p = 5, h = 14.56, delta = 1 gives ARL1 = 12.9. Prabhu & Runger (1997), *J.
Qual. Technol.* 29, Tab. (Montgomery, *Introduction to Statistical Quality Control*,
Table 11.3): p = 2, lambda = 0.1, h = 8.64 gives ARL0 = 199.98.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError, DataError
from ssme_detect.detect import MEWMA, mewma_arl0, mewma_threshold_for_arl0


def _run_lengths(
    det: MEWMA,
    mean: np.ndarray,
    n_runs: int,
    rng: np.random.Generator,
    chol: np.ndarray | None = None,
) -> np.ndarray:
    det.reset()
    first = np.full(n_runs, -1)
    done = 0
    while np.any(first < 0) and done < 50_000:
        r = rng.standard_normal((n_runs, 1000, det.dim))
        if chol is not None:
            r = r @ chol.T
        res = det.run(r + mean, carry=True)
        new = (first < 0) & (res.first_alarm >= 0)
        first[new] = done + res.first_alarm[new] + 1
        done += 1000
    assert np.all(first > 0)  # none censored
    return first


def test_the_markov_chain_reproduces_the_published_in_control_arls() -> None:
    assert mewma_arl0(12.73, 0.1, 4) == pytest.approx(200.0, rel=0.01)
    assert mewma_arl0(8.64, 0.1, 2) == pytest.approx(199.98, rel=0.01)
    assert mewma_arl0(11.0, 1.0, 3) == pytest.approx(1 / 0.011725, rel=1e-3)  # chi2(3).sf(11)
    # the chain converges: Richardson estimates from 40 and 80 cells agree to 1e-4
    assert mewma_arl0(12.73, 0.1, 4, cells=40) == pytest.approx(mewma_arl0(12.73, 0.1, 4), rel=1e-4)
    h = mewma_threshold_for_arl0(500.0, 0.2, 6)
    assert mewma_arl0(h, 0.2, 6) == pytest.approx(500.0, rel=1e-6)


def test_simulated_run_lengths_match_the_chain_and_the_published_delay() -> None:
    rng = np.random.default_rng(7)
    det = MEWMA(np.eye(4), 0.1, 12.73, restart=False)
    rl0 = _run_lengths(det, np.zeros(4), 4000, rng)
    se0 = rl0.std() / np.sqrt(rl0.size)  # about 1.5 % of the mean
    assert abs(rl0.mean() - mewma_arl0(12.73, 0.1, 4)) <= 4.0 * se0
    det5 = MEWMA(np.eye(5), 0.1, 14.56, restart=False)
    rl1 = _run_lengths(det5, np.array([1.0, 0, 0, 0, 0]), 4000, rng)
    se1 = rl1.std() / np.sqrt(rl1.size)
    assert abs(rl1.mean() - 12.9) <= 4.0 * se1 + 0.05  # published to 0.1


def test_the_delay_depends_on_the_shift_only_through_its_mahalanobis_length() -> None:
    """Same delta in two directions under a correlated covariance: equal mean delays."""
    cov = np.array([[1.0, 0.8, 0.2], [0.8, 2.0, -0.3], [0.2, -0.3, 0.5]])
    chol = np.linalg.cholesky(cov)
    det = MEWMA.from_arl0(cov, 0.15, 400.0, restart=False)
    delays = []
    for direction in (np.array([1.0, 0.0, 0.0]), np.array([0.3, -1.0, 2.0])):
        mu = chol @ (direction / np.linalg.norm(direction)) * 0.8  # delta = 0.8
        delays.append(_run_lengths(det, mu, 3000, np.random.default_rng(3), chol))
    se = np.hypot(delays[0].std(), delays[1].std()) / np.sqrt(3000)
    assert abs(delays[0].mean() - delays[1].mean()) <= 4.0 * se


def test_streaming_chunks_and_batch_agree_with_restarts_and_gaps() -> None:
    rng = np.random.default_rng(1)
    cov = np.array([[1.0, 0.3], [0.3, 0.5]])
    r = rng.standard_normal((2, 3000, 2)) * 0.9 + 0.25
    det = MEWMA(cov, 0.2, 8.0)
    batch = det.run(r)
    assert batch.alarm.sum() > 10  # restarts are exercised
    det.reset()
    parts = [det.run(r[:, k : k + 700], carry=True) for k in range(0, 3000, 700)]
    np.testing.assert_allclose(
        np.concatenate([p.statistic for p in parts], axis=1),
        batch.statistic,
        rtol=1e-12,
        atol=1e-12,
    )
    np.testing.assert_array_equal(np.concatenate([p.alarm for p in parts], axis=1), batch.alarm)
    one = MEWMA(cov, 0.2, 8.0)
    hits = [k for k in range(3000) if one.update(r[0, k]) is not None]
    assert hits == list(np.flatnonzero(batch.alarm[0]))
    # a gap: the statistic holds over NaN samples and no alarm fires there
    g = r.copy()
    g[0, 100:110] = np.nan
    res = det.run(g)
    assert np.all(res.skipped[0, 100:110])
    assert not res.alarm[0, 100:110].any()
    np.testing.assert_array_equal(res.statistic[0, 100:110], res.statistic[0, 99])


def test_bad_input_is_refused_with_the_argument_named() -> None:
    with pytest.raises(ConfigError, match=r"lam must be in \(0, 1\]"):
        MEWMA(np.eye(2), 0.0, 5.0)
    with pytest.raises(ConfigError, match="h must be"):
        MEWMA(np.eye(2), 0.1, -1.0)
    with pytest.raises(ConfigError, match="arl0 must exceed 1 sample"):
        mewma_threshold_for_arl0(0.5, 0.1, 2)
    det = MEWMA(np.eye(2), 0.1, 5.0)
    with pytest.raises(DataError, match=r"a sample must be an array of shape \(2,\)"):
        det.update(np.zeros((2, 2)))
    with pytest.raises(DataError, match="must not be infinite"):
        det.run(np.full((5, 2), np.inf))
