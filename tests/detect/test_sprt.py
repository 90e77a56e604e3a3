"""Wald's SPRT: error rates within Wald's bounds, average sample numbers against Wald and
the overshoot-corrected approximation (../shared/reference/detection-theory.md: with
alpha = beta = 0.01 and 20,000 runs, 0.5 sigma: Monte Carlo 38.8, Wald 36.0, corrected 38.3;
1 sigma: 10.45, 9.01, 10.15)."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.detect import SPRT, GaussianShift, wald_asn

ALPHA = BETA = 0.01
N_RUNS = 20_000


def _decide(b: float, mean: float, seed: int, length: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    test = SPRT(GaussianShift.scalar(b), ALPHA, BETA)
    out = test.decide(rng.normal(mean, 1.0, size=(N_RUNS, length, 1)))
    assert np.all(out.decision >= 0)  # every test ended inside the record
    return out


def test_reference_approximations() -> None:
    assert wald_asn(ALPHA, BETA, 0.5) == pytest.approx(36.0, abs=0.05)
    assert wald_asn(ALPHA, BETA, 0.5, corrected=True) == pytest.approx(38.3, abs=0.05)
    assert wald_asn(ALPHA, BETA, 1.0) == pytest.approx(9.01, abs=0.01)
    assert wald_asn(ALPHA, BETA, 1.0, corrected=True) == pytest.approx(10.15, abs=0.01)


@pytest.mark.parametrize("b", [0.5, 1.0])
def test_error_rates_within_walds_bounds(b: float) -> None:
    h0 = _decide(b, 0.0, 10, 400 if b == 0.5 else 120)
    h1 = _decide(b, b, 11, 400 if b == 0.5 else 120)
    a_hat = np.mean(h0.decision == 1)
    b_hat = np.mean(h1.decision == 0)
    # binomial se at the bound: sqrt(0.0101 * 0.99 / 20000) = 7.1e-4; allow 3 se above it
    se = np.sqrt(0.0101 * 0.99 / N_RUNS)
    assert a_hat <= ALPHA / (1 - BETA) + 3 * se
    assert b_hat <= BETA / (1 - ALPHA) + 3 * se


@pytest.mark.parametrize(("b", "seed"), [(0.5, 1), (1.0, 2)])
def test_average_sample_number(b: float, seed: int) -> None:
    out = _decide(b, b, seed, 400 if b == 0.5 else 120)
    asn = out.n_samples.mean()
    se = out.n_samples.std() / np.sqrt(N_RUNS)
    wald = wald_asn(ALPHA, BETA, b)
    corrected = wald_asn(ALPHA, BETA, b, corrected=True)
    assert abs(asn / wald - 1) <= 0.20
    assert abs(asn / corrected - 1) <= 0.05
    assert 0.05 * corrected >= 3 * se  # the 5% tolerance is at least three standard errors


@pytest.mark.parametrize("b", [2.0, 3.0])
def test_larger_shifts_are_reported_not_held_to_wald(b: float) -> None:
    # discreteness dominates: the realised ASN exceeds both approximations (reference: 2
    # sigma 3.15 vs 2.25 / 2.82; 3 sigma 1.69 vs 1.00 / 1.38)
    asn = _decide(b, b, 3, 60).n_samples.mean()
    assert asn > wald_asn(ALPHA, BETA, b, corrected=True)


def test_monitoring_restarts_on_h0_and_alarms_under_the_fault() -> None:
    rng = np.random.default_rng(5)
    det = SPRT(GaussianShift.scalar(1.0), ALPHA, BETA)
    r = rng.normal(size=(50, 2000, 1))
    healthy = det.run(r)
    # each H0 decision restarts the sum: the sample after a crossing of the lower boundary
    # carries its own log-likelihood ratio only
    stat = healthy.statistic
    crossed = stat[:, :-1] <= det.lower
    assert crossed.sum() > 1000
    llr = GaussianShift.scalar(1.0).llr(r)[:, 1:]
    np.testing.assert_allclose(stat[:, 1:][crossed], llr[crossed], rtol=1e-12, atol=1e-12)
    faulty = det.run(rng.normal(1.0, 1.0, size=(50, 200, 1)))
    assert np.all(faulty.first_alarm >= 0)


def test_bad_alpha_beta() -> None:
    for a, b in ((0.0, 0.1), (1.0, 0.1), (0.1, -0.2), (0.1, 1.5)):
        with pytest.raises(ConfigError, match=r"alpha|beta"):
            SPRT(GaussianShift.scalar(1.0), a, b)
