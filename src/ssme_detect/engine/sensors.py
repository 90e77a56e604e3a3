r"""Sensor layer: what the instruments report, given the engine's true outputs.

Kept apart from the engine so that later work can add and remove sensor effects
without touching the process. For each channel, in this order:

1. optional first-order lag with time constant :math:`\tau`, discretised exactly at the
   sample interval :math:`\Delta t`:
   :math:`y_k = y_{k-1} + (1 - e^{-\Delta t/\tau})(x_k - y_{k-1})`, :math:`y_0 = x_0`;
2. optional constant bias, plus the ``sensor-bias`` and ``sensor-drift`` faults;
3. white Gaussian noise of standard deviation :math:`\sigma`.

The default noise levels are 1-sigma Pc 6 psia, MR 0.018, HPFT speed 35 rpm and HPOT
speed 22 rpm (about 0.2%, 0.3%, 0.1% and 0.1% at rated power).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.validate import check_finite, check_positive
from ssme_detect.engine.faults import Fault

__all__ = ["DEFAULT_NOISE", "SensorModel"]

DEFAULT_NOISE: Mapping[str, float] = MappingProxyType(
    {"pc_psia": 6.0, "mr": 0.018, "s_hpft_rpm": 35.0, "s_hpot_rpm": 22.0}
)


def _frozen(name: str, d: Mapping[str, Any] | None, check: Any) -> Mapping[str, float]:
    out = {}
    for k, v in (d or {}).items():
        if not isinstance(k, str):
            raise ConfigError(f"{name} keys must be channel names; got {describe(k)}")
        out[k] = check(f"{name}[{k!r}]", v)
    return MappingProxyType(out)


def _nonneg(name: str, v: Any) -> float:
    x = check_finite(name, v)
    if x < 0:
        raise ConfigError(f"{name} must be >= 0; got {describe(x)}")
    return x


@dataclass(frozen=True)
class SensorModel:
    """Noise, lag and bias of each sensor channel.

    Parameters
    ----------
    noise
        ``{channel: sigma}`` in channel units; channels not named are noise-free.
    lag_s
        ``{channel: tau}`` first-order lag time constants [s].
    bias
        ``{channel: value}`` constant biases in channel units.
    """

    noise: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_NOISE))
    lag_s: Mapping[str, float] = field(default_factory=dict)
    bias: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise", _frozen("noise", self.noise, _nonneg))
        object.__setattr__(self, "lag_s", _frozen("lag_s", self.lag_s, check_positive))
        object.__setattr__(self, "bias", _frozen("bias", self.bias, check_finite))

    @classmethod
    def none(cls) -> SensorModel:
        """Perfect sensors: no noise, lag or bias."""
        return cls(noise={})

    @classmethod
    def default(cls) -> SensorModel:
        """The default noise levels, no lag or bias."""
        return cls()

    def channels(self) -> set[str]:
        """Every channel this model touches."""
        return set(self.noise) | set(self.lag_s) | set(self.bias)

    def to_dict(self) -> dict[str, dict[str, float]]:
        """Plain-dictionary form (for metadata and JSON)."""
        return {"noise": dict(self.noise), "lag_s": dict(self.lag_s), "bias": dict(self.bias)}

    def offset(self, t_s: np.ndarray, channel: str, faults: Sequence[Fault] = ()) -> np.ndarray:
        """What the bias and the sensor faults add to ``channel`` at times ``t_s``.

        The constant bias, plus each ``sensor-bias`` fault's value and each
        ``sensor-drift`` fault's :math:`\\dot b\\,(t - t_0)` from its onset :math:`t_0`.
        """
        t = np.asarray(t_s, dtype=np.float64)
        out = np.full(t.shape, float(self.bias.get(channel, 0.0)))
        for f in faults:
            if not f.is_sensor or f.channel != channel:
                continue
            on = t >= f.onset_s - 1e-12
            if f.mode == "sensor-bias":
                out[on] += f.args[0]
            else:  # sensor-drift
                out[on] += f.args[0] * (t[on] - f.onset_s)
        return out

    def lag_coefficient(self, channel: str, dt: float) -> float:
        """The lag's :math:`1 - e^{-\\Delta t/\\tau}` at step ``dt`` (1: no lag)."""
        tau = self.lag_s.get(channel)
        return 1.0 if tau is None else 1.0 - math.exp(-dt / tau)

    def apply(
        self,
        t_s: np.ndarray,
        values: np.ndarray,
        columns: Sequence[str],
        faults: Sequence[Fault] = (),
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Measured values from true values ``(n_samples, n_columns)``; returns a new array.

        Raises
        ------
        ConfigError
            If the model or a sensor fault names a channel that is not in ``columns``.
        """
        cols = {c: i for i, c in enumerate(columns)}
        named = self.channels() | {f.channel for f in faults if f.is_sensor and f.channel}
        missing = sorted(c for c in named if c not in cols)
        if missing:
            raise ConfigError(
                f"sensor channels {missing} are not outputs of this run; "
                f"outputs are {list(columns)}"
            )
        out = np.array(values, dtype=np.float64, copy=True)
        dt = float(t_s[1] - t_s[0]) if len(t_s) > 1 else 1.0
        for ch, tau in self.lag_s.items():
            j = cols[ch]
            a = 1.0 - math.exp(-dt / tau)
            x = out[:, j].copy()
            y = np.empty_like(x)
            y[0] = x[0]
            for k in range(1, len(x)):
                y[k] = y[k - 1] + a * (x[k] - y[k - 1])
            out[:, j] = y
        for ch in {*self.bias, *(f.channel for f in faults if f.is_sensor and f.channel)}:
            out[:, cols[ch]] += self.offset(t_s, ch, faults)
        if self.noise:
            gen = rng if rng is not None else np.random.default_rng()
            for ch, sigma in self.noise.items():
                if sigma > 0:
                    out[:, cols[ch]] += gen.normal(0.0, sigma, size=out.shape[0])
        return out
