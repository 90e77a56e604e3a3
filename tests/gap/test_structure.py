"""The segment-mean test: white noise passes at its level, a slow leftover does not."""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import norm

from ssme_detect.gap.structure import structure_z


def _energy_z(e: np.ndarray) -> float:
    """The leftover z of the energy test (unit noise variance)."""
    return float((np.mean(e**2) - 1.0) / math.sqrt(2.0 / e.size))


def test_white_noise_passes_at_the_nominal_rate() -> None:
    # Bonferroni over the five scales of a 200-sample run (200, 100, 50, 25, 12): the
    # rate of z > 2 is at most its nominal 2.3 % and at least a fifth of it
    rng = np.random.default_rng(0)
    n = 2000
    z = np.array([structure_z(rng.standard_normal((6, 200)), 1.0) for _ in range(n)])
    alpha = float(norm.sf(2.0))
    rate = float(np.mean(z > 2.0))
    se = math.sqrt(alpha * (1 - alpha) / n)
    assert rate <= alpha + 3 * se
    assert rate >= alpha / 5 - 3 * math.sqrt(alpha / 5 * (1 - alpha / 5) / n)
    assert np.all(z >= 0.0)  # floored at 0: nothing stands out


def test_a_slow_leftover_stands_out_where_the_mean_square_does_not() -> None:
    e = np.random.default_rng(1).standard_normal((6, 200))
    slow = e + 0.3 * np.sin(np.linspace(0.0, 2.0 * np.pi, 200))  # 0.3 sd, a run per period
    assert _energy_z(slow) < 3.0  # the energy test cannot refuse it
    assert structure_z(slow, 1.0) > 4.0
    assert structure_z(e, 1.0) < 3.0


def test_a_huge_leftover_gives_a_finite_z_and_bad_input_nan() -> None:
    e = np.random.default_rng(2).standard_normal((3, 100))
    big = structure_z(e + 1e3, 1.0)
    assert math.isfinite(big)
    assert big > 100.0
    assert math.isnan(structure_z(e, 0.0))
    assert math.isnan(structure_z(np.full((2, 50), np.nan), 1.0))
    gappy = e.copy()
    gappy[:, 10:30] = np.nan  # gaps leave the other samples' segments
    z_gappy = structure_z(gappy, 1.0)
    assert math.isfinite(z_gappy)
    assert z_gappy < 3.0  # white noise with gaps is still white
    # the gap's samples are left out: the same offset on fewer samples is less evidence
    assert structure_z(e + 0.5, 1.0) > structure_z(gappy + 0.5, 1.0)
    assert math.isfinite(structure_z(gappy + 0.5, 1.0))
    assert structure_z(gappy + 0.5, 1.0) > 3.0
