r"""Hidden effects for the blind check, made by other code than the candidates that explain them.

:func:`hidden_outputs` runs the engine open loop on the logged commands at
``FINE`` = 4 times the sample rate, with one unmodelled effect put *inside* the
integration or on the continuous signal before sampling, and returns the samples. The
diagnosis never sees this module: it sees the sampled data and the nominal engine, and
its candidates (:mod:`~ssme_detect.gap.effects`) are first-order, sampled-data
approximations of what is made here:

==========================  ========================================================
effect (what it should be    how it is made here
diagnosed as)
==========================  ========================================================
``sensor-lag``              two equal real poles :math:`\tau/2` (a transducer behind
                            tubing), on the 4x grid; the candidate is one pole
``delay``                   a transport delay on the 4x grid, interpolated there
``sensor-bias``             a zero offset before sampling
``sensor-drift``            a thermal warm-up :math:`r T (1 - e^{-t/T})`,
                            :math:`T = 40` s (initial rate :math:`r`); the candidate
                            is a straight line
``sensor-gain``             a span error before sampling
``noise``                   extra Student-t noise (5 degrees of freedom, heavy tails)
                            of standard deviation :math:`\sigma`; the candidate
                            assumes Gaussian noise
``saturation``              a soft full scale :math:`L`:
                            :math:`y - w \ln(1 + e^{(y - L)/w})`, knee :math:`w` half
                            the channel's noise; the candidate clips hard
``actuator-lag``            the valve's servo time constant increased inside the
                            integration (one pole with the servo's own, under its
                            slew-rate limit); the candidate lags the logged command
``actuator-rate-limit``     the servo's smooth (tanh) slew limit lowered inside the
                            integration; the candidate clips the sampled command
``actuator-backlash``       play in the servo loop inside the integration: the
                            position error less a dead zone
                            (:func:`~ssme_detect.engine.components.servo_rate`);
                            the candidate is a play operator on the samples
``actuator-deadband``       stick-slip at the 4x grid: the command the servo gets
                            holds until a pilot stage (a 5 ms lag of the command)
                            has moved :math:`w` from it, then slips to the command
``valve-characteristic``    the valve's flow-area exponent multiplied by
                            :math:`1 + \kappa` inside the flow network; the
                            candidate scales the command linearly about the
                            design position
``turbine-efficiency``      the HPFTP turbine efficiency fault of the engine
                            (``hpft-efficiency``) inside the dynamics, from 2 s before
                            the record (which starts settled); the candidate edits the
                            calibrated coefficient
``inlet-pressure``          the HPOTP inlet pressure offset by :math:`\Delta p` and
                            the HPFTP inlet by :math:`\Delta p / 2` (tank pressures
                            need not move together); the candidate offsets both by
                            the same amount
``saturation`` (bottom)     a soft floor :math:`L`: :math:`y + w \ln(1 + e^{(L - y)/w})`,
                            knee :math:`w` half the noise; the candidate clips hard
``saturation`` (both)       soft full scales :math:`s` inside both simulated extremes;
                            the candidate clips hard
``output-nonlinearity``     (cubic) a sensor map :math:`m + \sigma \sinh(k z)/k` (:math:`k > 0`)
                            or :math:`m + \sigma \operatorname{asinh}(|k| z)/|k|`
                            (:math:`k < 0`), :math:`z = (y - m)/\sigma`, about the
                            channel's mean :math:`m` and SD :math:`\sigma`; the
                            candidate is its cubic term
``output-nonlinearity``     (quadratic) a sensor map :math:`y + \sigma (e^{k z} - 1 - k z)/k`; the
                            candidate is its quadratic term
``valve-characteristic``    (cubic) the valve command through :math:`m + r \sinh(k (u - m)/r)/k`
                            (or asinh) about the valve's design position :math:`m`
                            (:math:`r` the commands' range) on the 4x grid, before
                            the servo; the candidate is its cubic term on the samples
``level-lag``               a lag on the 4x grid whose time constant follows the
                            *lagged* value, :math:`\tau = \tau_{top}(y' - y_{\min})
                            /(y_{\max} - y_{\min})`; the candidate's follows the
                            simulated one
==========================  ========================================================

The last six take the channel's levels from the nominal runs (``levels``: mean and SD,
or minimum and maximum, or the design position and the commands' range).

Each hidden effect also has the parameter its candidate would read if it explained the
effect exactly (:func:`equivalent`), against which the blind check scores the fitted
magnitude.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.gap.effects import EFFECTS

__all__ = [
    "DRIFT_T_S",
    "FINE",
    "PILOT_TAU_S",
    "HiddenEffect",
    "design_position",
    "equivalent",
    "hidden_outputs",
]

#: Fine steps per sample of the hidden simulation.
FINE = 4
#: Time constant [s] of the hidden sensor drift's warm-up.
DRIFT_T_S = 40.0
#: Pilot-stage lag [s] of the hidden stick-slip deadband.
PILOT_TAU_S = 0.005
#: The hidden HPFTP inlet offset as a share of the HPOTP's.
FUEL_INLET_SHARE = 0.5
#: How long [s] before the record an effect made by an engine fault starts.
PREROLL_S = 2.0
#: The Student-t degrees of freedom of the hidden extra noise.
NOISE_DOF = 5
#: A valve's travel [deg]: a hidden input map holds its command within the stops.
VALVE_TRAVEL_DEG = 90.0


@dataclass(frozen=True)
class HiddenEffect:
    """One hidden effect: the library name it should be diagnosed as, its channel (an
    output, an input, or ``"engine"``) and its own parameter :math:`\\theta` (see the
    module table: ``tau``, ``delay``, ``bias``, initial drift ``rate``, ``gain``,
    ``sigma``, full-scale level ``L``, added servo ``tau``, slew ``rate``, ``play``,
    deadband ``width``, exponent change ``kappa``, efficiency ``loss``, ``dp`` psia)."""

    effect: str
    channel: str
    theta: float
    levels: tuple[float, float] = (0.0, 0.0)
    shape: str = ""  # of a saturation ("top", "bottom", "both"), a valve characteristic
    # ("linear", "cubic") or an output nonlinearity ("cubic", "quadratic"); "" the first

    def __post_init__(self) -> None:
        if self.effect not in EFFECTS:
            raise ConfigError(
                f"effect must be one of {sorted(EFFECTS)}; got {describe(self.effect)}"
            )
        try:
            theta = float(self.theta)
        except (TypeError, ValueError):
            theta = math.nan
        if not math.isfinite(theta):
            raise ConfigError(f"theta must be a finite number; got {describe(self.theta)}")
        object.__setattr__(self, "theta", theta)


def _valve(channel: str) -> str:
    if channel not in ("opov_cmd_deg", "fpov_cmd_deg"):
        raise ConfigError(
            f"an actuator effect's channel must be opov_cmd_deg or fpov_cmd_deg; got "
            f"{describe(channel)}"
        )
    return channel[:4].upper()


def _engine_and_faults(h: HiddenEffect | None) -> tuple[object | None, tuple[str, ...]]:
    from ssme_detect.engine import layout as L
    from ssme_detect.engine.model import default_engine

    if h is None:
        return None, ()
    slots = {
        "actuator-lag": "TAU_X",
        "actuator-rate-limit": "SLEW",
        "actuator-backlash": "PLAY",
        "valve-characteristic": "K_X",
    }
    if h.effect in slots and not (h.effect == "valve-characteristic" and h.shape == "cubic"):
        slot = getattr(L, f"C_{_valve(h.channel)}_{slots[h.effect]}")
        value = 1.0 + h.theta if h.effect == "valve-characteristic" else h.theta
        return default_engine().off_design({slot: value}), ()
    if h.effect == "inlet-pressure":
        m = default_engine()
        c = m.coef
        return m.off_design(
            {
                L.C_P_OI: c[L.C_P_OI] + h.theta * L.PSI,
                L.C_P_FI: c[L.C_P_FI] + FUEL_INLET_SHARE * h.theta * L.PSI,
            }
        ), ()
    if h.effect == "turbine-efficiency":
        return None, (f"hpft-efficiency:{h.theta!r}",)
    return None, ()


def _stick_slip(cmd: np.ndarray, w: float, dt: float) -> np.ndarray:
    a = 1.0 - math.exp(-dt / PILOT_TAU_S)
    out = np.empty_like(cmd)
    pilot = held = float(cmd[0])
    for k in range(cmd.shape[0]):
        pilot += a * (float(cmd[k]) - pilot)
        if abs(pilot - held) > w:
            held = float(cmd[k])
        out[k] = held
    return out


def _two_pole(x: np.ndarray, tau: float, dt: float) -> np.ndarray:
    if tau <= 0:
        return x.copy()
    a = 1.0 - math.exp(-dt / (0.5 * tau))
    y1 = np.empty_like(x)
    y2 = np.empty_like(x)
    y1[0] = y2[0] = x[0]
    for k in range(1, x.shape[0]):
        y1[k] = y1[k - 1] + a * (x[k] - y1[k - 1])
        y2[k] = y2[k - 1] + a * (y1[k] - y2[k - 1])
    return y2


def _fine_run(
    u: np.ndarray, dt: float, h: HiddenEffect | None, idx: Sequence[int], extra: Sequence[str]
) -> np.ndarray:
    """Noise-free engine outputs ``(R, N * FINE, p)`` on the fine grid."""
    from ssme_detect.engine.profiles import CommandHistory
    from ssme_detect.engine.simulate import Scenario, simulate_batch

    r = u.shape[0]
    dtf = dt / FINE
    uf = np.repeat(u, FINE, axis=1)
    if h is not None and h.effect == "actuator-deadband":
        j = 0 if _valve(h.channel) == "OPOV" else 1
        for i in range(r):
            uf[i, :, j] = _stick_slip(uf[i, :, j], h.theta, dtf)
    if h is not None and h.effect == "valve-characteristic" and h.shape == "cubic":
        j = 0 if _valve(h.channel) == "OPOV" else 1
        centre, span = h.levels
        mapped = centre + span * _odd_map((uf[..., j] - centre) / span, h.theta)
        uf[..., j] = np.clip(mapped, 0.0, VALVE_TRAVEL_DEG)  # against the valve's stops
    from dataclasses import replace

    from ssme_detect.engine.faults import parse_faults
    from ssme_detect.gap.simulators import engine_faults

    parsed = engine_faults(extra)
    model, faults = _engine_and_faults(h)
    # an effect made by an engine fault acts from PREROLL_S before the record, so the
    # record starts in the degraded engine's steady state, as a real one's would
    pre = round(PREROLL_S / dtf) if faults else 0
    shifted = [replace(f, onset_s=f.onset_s + pre * dtf) for f in parsed]
    every = [*parse_faults(list(faults)), *shifted]
    uf = np.concatenate([np.repeat(uf[:, :1], pre, axis=1), uf], axis=1)
    t = np.arange(uf.shape[1]) * dtf
    scen = [
        Scenario(CommandHistory(t, uf[i, :, 0], uf[i, :, 1]), faults=tuple(every), seed=None)
        for i in range(r)
    ]
    batch = simulate_batch(scen, duration=uf.shape[1] * dtf, dt=dtf, noise="none",
                           model=model)  # type: ignore[arg-type]  # fmt: skip
    return np.asarray(batch.noise_free()[:, pre:, list(idx)])


def _odd_map(z: np.ndarray, k: float) -> np.ndarray:
    r""":math:`\sinh(k z)/k` for :math:`k > 0`, :math:`\operatorname{asinh}(|k| z)/|k|` below."""
    if k == 0:
        return z.copy()
    return np.sinh(k * z) / k if k > 0 else np.arcsinh(-k * z) / -k


def _level_lag(y: np.ndarray, tau_top: float, lo: float, hi: float, dtf: float) -> np.ndarray:
    out = np.empty_like(y)
    z = float(y[0])
    span = hi - lo if hi > lo else 1.0
    for k, v in enumerate(y.tolist()):
        tau = tau_top * min(max((z - lo) / span, 0.0), 1.0)
        z += (1.0 - math.exp(-dtf / tau)) * (v - z) if tau > 0 else v - z
        out[k] = z
    return out


def _sensor(y: np.ndarray, h: HiddenEffect, dtf: float, sigma: float) -> np.ndarray:
    """The hidden sensor effect on one channel's fine signal ``(N * FINE,)``."""
    t = np.arange(y.shape[0]) * dtf
    th = h.theta
    if h.effect == "sensor-lag":
        return _two_pole(y, th, dtf)
    if h.effect == "delay":
        return np.interp(t - th, t, y, left=y[0])
    if h.effect == "sensor-bias":
        return y + th
    if h.effect == "sensor-drift":
        return y + th * DRIFT_T_S * (1.0 - np.exp(-t / DRIFT_T_S))
    if h.effect == "sensor-gain":
        return (1.0 + th) * y
    a, b = h.levels
    if h.effect == "saturation":
        w = 0.5 * sigma
        if h.shape == "bottom":
            return y + w * np.logaddexp(0.0, (th - y) / w)
        if h.shape == "both":
            low = y + w * np.logaddexp(0.0, (a + th - y) / w)
            return low - w * np.logaddexp(0.0, (low - (b - th)) / w)
        return y - w * np.logaddexp(0.0, (y - th) / w)
    if h.effect == "output-nonlinearity" and h.shape != "quadratic":
        return a + b * _odd_map((y - a) / b, th)
    if h.effect == "output-nonlinearity":
        z = (y - a) / b
        return y + b * (np.expm1(th * z) - th * z) / th if th != 0 else y.copy()
    if h.effect == "level-lag":
        return _level_lag(y, th, a, b, dtf)
    raise ConfigError(f"{h.effect!r} is not a hidden sensor effect")


def hidden_outputs(
    u: np.ndarray,
    outputs: Sequence[str],
    dt: float,
    hidden: HiddenEffect | None,
    sigma: Sequence[float],
    rng: np.random.Generator | None = None,
    faults: Sequence[str] = (),
) -> np.ndarray:
    """The sampled engine outputs ``(R, N, p)`` for logged commands ``u`` ``(R, N, 2)``,
    with ``hidden`` inside (None: the nominal engine on the fine grid), noise-free
    except for the hidden ``noise`` effect (drawn from ``rng``); ``sigma`` is each
    output's sensor noise (the saturation knee); ``faults`` are engine faults to add
    (a stuck valve, for faulted "real" runs)."""
    from ssme_detect.engine.simulate import COLUMNS

    bad = [c for c in outputs if c not in COLUMNS]
    if bad:
        raise ConfigError(f"outputs {bad} are not engine columns")
    idx = [COLUMNS.index(c) for c in outputs]
    yf = _fine_run(u, dt, hidden, idx, faults)
    if hidden is not None and EFFECTS[hidden.effect].acts_on == "output":
        if hidden.channel not in outputs:
            raise ConfigError(f"the hidden effect's channel must be among {list(outputs)}")
        j = list(outputs).index(hidden.channel)
        if hidden.effect != "noise":
            for i in range(yf.shape[0]):
                yf[i, :, j] = _sensor(yf[i, :, j], hidden, dt / FINE, float(sigma[j]))
    y = yf[:, ::FINE].copy()
    if hidden is not None and hidden.effect == "noise":
        if rng is None:
            raise ConfigError("the hidden noise effect needs rng; got None")
        j = list(outputs).index(hidden.channel)
        scale = hidden.theta / math.sqrt(NOISE_DOF / (NOISE_DOF - 2.0))
        y[..., j] += scale * rng.standard_t(NOISE_DOF, size=y.shape[:2])
    return y


def equivalent(h: HiddenEffect, t_s: np.ndarray, ref: float) -> float:
    """The parameter of ``h``'s candidate that would match it to first order.

    ``ref`` is the candidate's reference (the runs' simulated maximum for a
    ``saturation`` at the top, minimum for one at the bottom, the pivot command for
    ``valve-characteristic``; ignored otherwise). The odd and even maps' are their
    leading Taylor terms; a two-sided saturation's margin and ``level-lag``'s
    :math:`\tau_{top}` are the candidates' own.
    The drift's is the least-squares slope through the origin of its warm-up over the
    run, ``saturation``'s the margin of the full scale below ``ref``, and the valve
    characteristic's the slope change of :math:`\\theta_d (\\theta/\\theta_d)^{1+\\kappa}`
    at ``ref``.
    """
    th = h.theta
    _a, b = h.levels
    cubic = (h.effect == "output-nonlinearity" and h.shape != "quadratic") or (
        h.effect == "valve-characteristic" and h.shape == "cubic"
    )
    if cubic:  # sinh(kz)/k = z + k^2 z^3/6 + ..., asinh: z - k^2 z^3/6
        return float(math.copysign(th * th / (6.0 * b * b), th))
    if h.effect == "output-nonlinearity":  # quadratic: (e^{kz} - 1 - kz)/k = k z^2/2 + ...
        return float(th / (2.0 * b))
    if h.effect == "saturation" and h.shape == "bottom":
        return float(th - ref)  # the floor's height above the simulated minimum
    if h.effect == "saturation" and h.shape == "both":
        return float(th)
    if h.effect == "sensor-drift":
        drift = DRIFT_T_S * (1.0 - np.exp(-t_s / DRIFT_T_S))
        return float(th * np.dot(t_s, drift) / np.dot(t_s, t_s))
    if h.effect == "saturation":
        return float(ref - th)
    if h.effect == "valve-characteristic":
        th_d = design_position(h.channel)
        return float((1.0 + th) * (ref / th_d) ** th - 1.0)
    return float(th)


def design_position(channel: str) -> float:
    """The valve's design position [deg], where the engine's flow characteristic was
    calibrated (the pivot of the valve-characteristic candidates)."""
    from ssme_detect.engine import layout as L
    from ssme_detect.engine.model import default_engine

    c = default_engine().coef
    return float(c[L.C_TH_OPOV_D] if _valve(channel) == "OPOV" else c[L.C_TH_FPOV_D])
