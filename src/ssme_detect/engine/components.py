r"""Component laws of the engine model: orifices, pumps, turbines, valves, actuators.

Pure scalar functions, compiled with numba, called from the state equations in
:mod:`ssme_detect.engine.dynamics`. Each returns the quantity and, where the
quasi-static liquid network needs it for Newton's method, its derivative.

Notes
-----
Orifice (incompressible, turbulent), regularised near zero pressure drop so the
flow is smooth and reverses sign with :math:`\Delta p`:

.. math::  \dot m = C_dA \sqrt{2\rho}\,\frac{\Delta p}{(\Delta p^2 + \delta^2)^{1/4}}

which equals :math:`C_dA\sqrt{2\rho\,\Delta p}` to a relative :math:`\delta^2/(4\Delta p^2)`.

Centrifugal pump, affinity-law head map with speed ratio :math:`n = \omega/\omega_d`
and flow ratio :math:`q = \dot m/\dot m_d`:

.. math::  \Delta p = \Delta p_d\,[a_0 n^2 - (a_0 - 1) q^2]

so :math:`a_0` is the shutoff head over the design head at design speed. The
efficiency depends on the flow coefficient ratio :math:`\phi = q/n`:

.. math::  \eta_p = \eta_d \max(1 - c_\eta (\phi - 1)^2,\ 0.1), \qquad
           P_p = \frac{\dot m\,\Delta p}{\rho_\mathrm{eff}\,\eta_p}

where :math:`\rho_\mathrm{eff} = \Delta p / \Delta h_s` carries the compressibility of
the liquid (isentropic enthalpy rise from CoolProp, see ``thermo``).

Turbine, Stodola's ellipse law for the flow and isentropic expansion with an
efficiency that depends on the blade-speed ratio :math:`\nu = U/c_0`:

.. math::
    \dot m_t = K_t\,\frac{p_i}{\sqrt{R T_i}}\sqrt{1 - (p_o/p_i)^2},\qquad
    \Delta h_s = c_p T_i\,[1 - (p_o/p_i)^{(\gamma-1)/\gamma}],

.. math::
    c_0 = \sqrt{2\Delta h_s},\quad v = \frac{\omega}{\omega_d}\frac{c_{0,d}}{c_0},\quad
    \eta_t = \eta_{t,d}\,(2v - v^2),\quad P_t = \eta_t\,\dot m_t\,\Delta h_s .

The parabola in :math:`v` is the classical impulse-stage efficiency curve: peak at the
design blade-speed ratio, zero at standstill and at runaway (:math:`v = 2`).

Valve flow area, a power-law characteristic in the angle :math:`\theta` [deg]:

.. math::  C_dA(\theta) = C_dA_d\,(\theta/\theta_d)^k .

Hydraulic actuator, first-order lag with a rate limit, saturated smoothly so that the
state equations stay differentiable (which keeps the fixed-step integrator second order
through the saturation):

.. math::  \dot\theta = r \tanh\!\big((\theta_c - \theta)/(\tau_a r)\big)

which is the lag :math:`(\theta_c-\theta)/\tau_a` to a relative :math:`v^2/(3r^2)` for
rates :math:`v` well below the limit :math:`r`, and :math:`\pm r` far beyond it.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = [
    "actuator_rate",
    "orifice",
    "pump_flow",
    "pump_power",
    "servo_rate",
    "sqrt_reg",
    "turbine",
    "valve_area",
]

_EPS_Q = 1e-4  # regularisation of the pump-flow square root, in (flow ratio)^2


@njit(cache=True)
def sqrt_reg(s: float, eps: float) -> tuple[float, float]:
    r"""Signed, smooth square root :math:`s/(s^2+\epsilon^2)^{1/4}` and its derivative."""
    d = s * s + eps * eps
    q = d**0.25
    val = s / q
    der = (0.5 * s * s + eps * eps) / (d * q)
    return val, der


@njit(cache=True)
def orifice(cda: float, rho: float, dp: float, dreg: float) -> tuple[float, float]:
    """Mass flow [kg/s] through an orifice of area ``cda`` and its derivative in ``dp``."""
    if cda <= 0.0:
        return 0.0, 0.0
    k = cda * math.sqrt(2.0 * rho)
    v, d = sqrt_reg(dp, dreg)
    return k * v, k * d


@njit(cache=True)
def pump_flow(
    w: float, dp: float, w_d: float, m_d: float, dp_d: float, a0: float
) -> tuple[float, float]:
    """Mass flow a pump delivers against a pressure rise ``dp``, and d(flow)/d(dp).

    The head map is inverted for the flow: ``q^2 = (a0 n^2 - dp/dp_d) / (a0 - 1)``.
    """
    n = w / w_d
    s = (a0 * n * n - dp / dp_d) / (a0 - 1.0)
    q, dq = sqrt_reg(s, _EPS_Q)
    return m_d * q, -m_d * dq / (dp_d * (a0 - 1.0))


@njit(cache=True)
def pump_power(
    m: float,
    dp: float,
    w: float,
    rho_eff: float,
    eta_d: float,
    m_d: float,
    w_d: float,
    curv: float,
) -> float:
    """Shaft power [W] a pump absorbs at flow ``m`` and pressure rise ``dp``."""
    phi = (m / m_d) / (w / w_d)
    eta = eta_d * max(1.0 - curv * (phi - 1.0) ** 2, 0.1)
    return m * dp / (rho_eff * eta)


@njit(cache=True)
def turbine(
    p_in: float,
    p_out: float,
    t_in: float,
    r_gas: float,
    gamma: float,
    cp: float,
    w: float,
    k_t: float,
    eta_d: float,
    w_d: float,
    c0_d: float,
    loss: float,
) -> tuple[float, float, float]:
    """Flow [kg/s], shaft power [W] and exit temperature [K] of a turbine.

    ``loss`` is a fractional efficiency loss (a fault): the efficiency is multiplied by
    ``1 - loss``.
    """
    r = p_out / p_in
    s, _ = sqrt_reg(1.0 - r * r, 1e-4)
    m = k_t * p_in * s / math.sqrt(r_gas * t_in)
    expo = (gamma - 1.0) / gamma
    frac = 1.0 - r**expo
    if frac < 1e-9:
        frac = 1e-9
    dh_s = cp * t_in * frac
    c0 = math.sqrt(2.0 * dh_s)
    v = (w / w_d) * (c0_d / c0)
    eta = eta_d * (2.0 * v - v * v) * (1.0 - loss)
    power = eta * m * dh_s
    t_out = t_in * (1.0 - eta * frac)
    return m, power, t_out


@njit(cache=True)
def valve_area(theta: float, cda_d: float, theta_d: float, k: float) -> float:
    """Effective flow area [m^2] of a valve at angle ``theta`` [deg]."""
    if theta <= 0.0:
        return 0.0
    return cda_d * (theta / theta_d) ** k


@njit(cache=True)
def actuator_rate(cmd: float, pos: float, tau: float, rate: float) -> float:
    """Position rate of a rate-limited first-order actuator (smooth saturation)."""
    v = (cmd - pos) / tau
    return rate * math.tanh(v / rate)


@njit(cache=True)
def servo_rate(cmd: float, pos: float, tau: float, rate: float, play: float) -> float:
    r"""Position rate of a servo with play: :func:`actuator_rate` on the position error
    less a dead zone of width ``play``,
    :math:`e' = \operatorname{sign}(e)\max(|e| - w/2, 0)`, so the valve stops
    :math:`w/2` short of its command in the direction of motion and holds over a
    reversal until the command has moved :math:`w` (backlash in the linkage); ``play``
    0 is :func:`actuator_rate` exactly."""
    e = cmd - pos
    half = 0.5 * play
    if e > half:
        e -= half
    elif e < -half:
        e += half
    else:
        e = 0.0
    return actuator_rate(pos + e, pos, tau, rate)
