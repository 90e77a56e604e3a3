r"""Excitation signals for identification experiments: PRBS and multisine.

A pseudo-random binary sequence switches between :math:`\pm a` around the operating
point, holding each level for a random whole number of samples drawn uniformly between
``min_hold`` and ``max_hold`` (a random-hold PRBS). Its power spreads from DC up to about
:math:`1/(2\,\mathrm{min\_hold}\,\Delta t)`; holds of 1-4 samples at 25 Hz cover the
engine's rotor and actuator time constants (30-120 ms). A multisine sums sinusoids at
logarithmically spaced frequencies with Schroeder phases, which keep the crest factor
low.

Every signal starts with ``lead_in`` samples at zero, so a plant that starts from the
steady state of its first input starts at the operating point.
"""

from __future__ import annotations

import numpy as np

from ssme_detect.core.errors import ConfigError
from ssme_detect.core.validate import check_positive

__all__ = ["multisine", "prbs"]


def _rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def prbs(
    n_samples: int,
    n_channels: int,
    amplitude: float | np.ndarray,
    *,
    min_hold: int = 1,
    max_hold: int = 4,
    lead_in: int = 10,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """Random-hold PRBS, shape ``(n_samples, n_channels)``, independent per channel.

    Parameters
    ----------
    n_samples, n_channels
        Length and number of signals.
    amplitude
        Level :math:`a` (scalar or one per channel); the signal takes :math:`\\pm a`.
    min_hold, max_hold
        Range of the number of samples each level is held.
    lead_in
        Samples at zero before the sequence starts.
    rng
        Seed or generator.
    """
    if n_samples < 1 or n_channels < 1:
        raise ConfigError(
            f"n_samples and n_channels must be >= 1; got {n_samples} and {n_channels}"
        )
    if not (1 <= min_hold <= max_hold):
        raise ConfigError(
            f"holds must satisfy 1 <= min_hold <= max_hold; got {min_hold} and {max_hold}"
        )
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (n_channels,))
    for a in amp:
        check_positive("amplitude", a)
    gen = _rng(rng)
    out = np.zeros((n_samples, n_channels))
    for c in range(n_channels):
        k = lead_in
        level = gen.choice((-1.0, 1.0))
        while k < n_samples:
            hold = int(gen.integers(min_hold, max_hold + 1))
            out[k : k + hold, c] = level * amp[c]
            level = -level
            k += hold
    return out


def multisine(
    n_samples: int,
    n_channels: int,
    amplitude: float | np.ndarray,
    dt: float,
    *,
    f_min: float = 0.05,
    f_max: float | None = None,
    n_lines: int = 24,
    lead_in: int = 10,
) -> np.ndarray:
    """Schroeder-phased multisine, shape ``(n_samples, n_channels)``, peak ``amplitude``.

    Channels use interleaved frequency lines so that they are uncorrelated.
    """
    check_positive("dt", dt)
    f_hi = 0.4 / dt if f_max is None else check_positive("f_max", f_max)
    freqs = np.geomspace(check_positive("f_min", f_min), f_hi, n_lines * n_channels)
    t = np.arange(n_samples) * dt
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (n_channels,))
    out = np.zeros((n_samples, n_channels))
    for c in range(n_channels):
        f = freqs[c::n_channels]
        k = np.arange(1, f.size + 1)
        phase = -np.pi * k * (k - 1) / f.size
        s = np.sin(2 * np.pi * f[None, :] * t[:, None] + phase[None, :]).sum(axis=1)
        out[:, c] = amp[c] * s / np.max(np.abs(s))
    out[:lead_in] = 0.0
    return out
