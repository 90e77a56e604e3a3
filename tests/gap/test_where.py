"""Where the gap lies, on pairs whose difference is known."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.engine import simulate
from ssme_detect.gap.align import shift
from ssme_detect.gap.model_error import fit_model_error
from ssme_detect.gap.where import (
    band_coherence,
    channel_nrmse,
    correlations,
    region_nrmse,
    segment_nrmse,
)

INPUTS = ["opov_cmd_deg", "fpov_cmd_deg"]
OUTPUTS = ["pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm"]
SIGMA = np.array([6.0, 0.018, 35.0, 22.0])


@pytest.fixture(scope="module")
def pair():  # type: ignore[no-untyped-def]
    """Noise-free simulated runs, and 'real' ones: Pc lags by 3 samples, plus white noise."""
    rng = np.random.default_rng(5)
    sims, reals, us = [], [], []
    for seed in range(3):
        run = simulate("paper", noise="none", seed=seed)
        y = run.select(OUTPUTS)
        real = y + SIGMA * rng.standard_normal(y.shape)
        late = shift(y[:, :1], 3.0)[:, 0]
        real[:, 0] = np.where(np.isfinite(late), late, y[0, 0]) + SIGMA[0] * rng.standard_normal(
            len(y)
        )
        sims.append(y)
        reals.append(real)
        us.append(run.select(INPUTS))
    return np.stack(reals), np.stack(sims), np.stack(us)


def test_the_lagged_channel_has_the_largest_gap(pair) -> None:  # type: ignore[no-untyped-def]
    real, sim, _ = pair
    nrmse = channel_nrmse(real, sim)
    assert int(np.argmax(nrmse)) == 0
    # elsewhere only the noise: NRMSE = sigma / std(y), about sigma / (its own spread)
    noise_only = SIGMA[1:] / real[..., 1:].reshape(-1, 3).std(axis=0)
    np.testing.assert_allclose(nrmse[1:], noise_only, rtol=0.05)


def test_a_lag_shows_in_the_transients_not_the_holds(pair) -> None:  # type: ignore[no-untyped-def]
    real, sim, u = pair
    seg = segment_nrmse(real, sim, u, 0.04)
    assert seg["steady"]["fraction"] > 0.1
    assert seg["transient"]["fraction"] > 0.1
    assert seg["transient"]["nrmse"][0] > 1.5 * seg["steady"]["nrmse"][0]
    reg = region_nrmse(real, sim, real[..., 0], n_bins=3)
    assert len(reg["bins"]) == 3


def test_whiteness_and_cross_correlation(pair) -> None:  # type: ignore[no-untyped-def]
    real, sim, u = pair
    c = correlations(real - sim, u, max_lag=25)
    # a lagged channel is not white and correlates with the inputs
    assert c["ljung_box_pvalue"][0] < 1e-6
    assert c["input_correlated"][0]
    # white noise: Ljung-Box p is uniform, below 1e-3 with probability 1e-3 per channel
    assert min(c["ljung_box_pvalue"][1:]) > 1e-3
    assert len(c["lags"]) == 51
    assert c["band_99"] == pytest.approx(2.5758 / np.sqrt(3 * 200), rel=1e-3)


def test_model_error_model_recovers_a_gain_error(pair) -> None:  # type: ignore[no-untyped-def]
    _, sim, u = pair
    rng = np.random.default_rng(9)
    du = u - u.mean(axis=1, keepdims=True)
    e = np.zeros_like(sim)
    e[:, 2:, 0] = 4.0 * du[:, :-2, 0]  # Pc 4 psia per deg of OPOV, two samples late
    e += SIGMA * rng.standard_normal(e.shape)
    mem = fit_model_error(e, u, 0.04, n_taps=8)
    # the DC gain of the error lies in the 95 % band (the two commands move together on
    # the paper profile, so the band is wide)
    assert mem.lo[0, 0, 0] <= 4.0 <= mem.hi[0, 0, 0]
    assert mem.lo[0, 0, 0] > mem.null_hi[0, 0, 0]
    assert mem.significant()[0, 0, :4].all()  # 0-0.6 Hz, where the commands have power
    assert mem.explained[0] > 0.5
    # MR has no error: significant at about 5 % of frequencies at most (the level)
    assert mem.significant()[1].mean() < 0.2
    coh = band_coherence(e, u, 0.04, [(0.0, 1.0), (1.0, 12.5)])
    assert coh[0, 0, 0] > 0.5
    assert coh[0, 1, 0] < coh[0, 0, 0]
