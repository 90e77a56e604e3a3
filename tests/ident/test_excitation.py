"""Excitation signals: levels, holds, lead-in, peak and decorrelation."""

from __future__ import annotations

import numpy as np
import pytest

from ssme_detect.core.errors import ConfigError
from ssme_detect.ident.excitation import multisine, prbs


def test_prbs_levels_holds_and_lead_in() -> None:
    u = prbs(2000, 2, [0.5, 2.0], min_hold=2, max_hold=4, lead_in=10, rng=0)
    assert np.all(u[:10] == 0.0)
    for c, a in enumerate((0.5, 2.0)):
        x = u[10:, c]
        assert set(np.unique(x)) == {-a, a}
        # run lengths between switches lie in [min_hold, max_hold] (the last may be cut)
        edges = np.flatnonzero(np.diff(x)) + 1
        runs = np.diff(np.concatenate([[0], edges]))
        assert runs.min() >= 2
        assert runs.max() <= 4
    # same seed, same signal; channels independent (|corr| within 4/sqrt(n))
    np.testing.assert_array_equal(u, prbs(2000, 2, [0.5, 2.0], min_hold=2, max_hold=4, rng=0))
    assert abs(np.corrcoef(u[10:, 0], u[10:, 1])[0, 1]) <= 4 / np.sqrt(1990)


def test_multisine_peak_lead_in_and_uncorrelated_channels() -> None:
    u = multisine(4000, 2, 1.5, 0.04, lead_in=5)
    assert np.all(u[:5] == 0.0)
    np.testing.assert_allclose(np.max(np.abs(u), axis=0), 1.5)
    assert abs(np.corrcoef(u[5:, 0], u[5:, 1])[0, 1]) < 0.1  # interleaved frequency lines


def test_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="holds"):
        prbs(100, 1, 1.0, min_hold=3, max_hold=2)
    with pytest.raises(ConfigError, match="amplitude"):
        prbs(100, 1, -1.0)
    with pytest.raises(ConfigError, match="n_samples"):
        prbs(0, 1, 1.0)
