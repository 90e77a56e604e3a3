r"""Valve-position deficits: the model inverted on the residual of eq. (12).

The residual of the state-space model, :math:`\delta y_2 = y - \hat y` (eq. 12), is
driven by the valve *commands*. If the valves are at :math:`u + d` instead of the
commanded :math:`u` (a stuck, frozen or drifting valve), then to first order

.. math::
    \delta y_2(k) = \sum_{j<k} \Phi_{kj}\, d(j) + e(k),

where :math:`\Phi_{kj}` (``p x m``) is the response at sample :math:`k` of the
prediction :math:`\hat y` to a unit input at :math:`j`, and :math:`e` is sensor noise
plus model error. For the alpha-canonical recursion of the state-space model

.. math::
    x(k+1) = A_0 x(k) + L_k [\hat y(k) - y_{0,k}] + B_k [u(k) - u_{0,k}], \qquad
    \hat y(k+1) = y_{0,k} + C_k x(k+1),

the perturbation :math:`\delta x` obeys :math:`\delta x(k+1) = (A_0 + L_k C_{k-1})
\delta x(k) + B_k\, \delta u(k)` and :math:`\delta\hat y(k) = C_{k-1} \delta x(k)`,
with the matrices scheduled on the request along the window, so :math:`\Phi` is the
exact response of the linked model (not an LTI approximation). Stacking the window,
:math:`\delta y_2 = \Phi d + e`, and the deficit estimate is the regularised weighted
least-squares solution

.. math::
    \hat d = \arg\min_d \; (\delta y_2 - \Phi d)^\top W (\delta y_2 - \Phi d)
        + \lambda \lVert D_2 d \rVert^2
      = (\Phi^\top W \Phi + \lambda D_2^\top D_2)^{-1} \Phi^\top W \delta y_2,

with :math:`W` the inverse noise variances (per channel) and :math:`D_2` the second
difference along time of each valve (``smoothing`` :math:`\lambda`): the residual has
twice as many channels as there are valves, but its first samples after a change say
little about the change, and the penalty fixes those directions. The valve positions
follow as :math:`\hat p = u + \hat d`, and the part of the residual the deficits do not
explain, :math:`\delta y_2 - \Phi \hat d`, is large for faults that are not valve
faults (a sensor bias, a turbine efficiency loss, a leak).

**Where to schedule.** A stuck valve can hold the engine far from the requested
operating point (an FPOV stuck 10 deg below its command takes hundreds of psia off Pc),
and the quasilinear model's gains change along the way. The response to a deficit is
the integral of the local gain from the requested point to the actual one, which the
gain at the *midpoint* approximates to second order (the secant, or trapezoidal, rule).
With ``operating_point="midpoint"`` (the default) :math:`\Phi` is scheduled on

.. math::
    r_\text{mid}(k) = r(k) + \tfrac12 J(k)^{-1}\, \overline{\delta y}_{P_c, MR}(k),
    \qquad J = \partial y_0 / \partial r,

where :math:`\overline{\delta y}` is the Pc and MR residual smoothed over
``smooth`` samples and :math:`J` the ``2 x 2`` sensitivity of the model's trim outputs
(Pc, MR) to the schedule (power, MR), by central differences; ``"request"`` schedules
on :math:`r` itself.

For a valve stuck at :math:`s` the position is :math:`\min(u, s)`; the samples where
the deficit is clearly negative (bound) have :math:`\hat p \approx s`, which gives the
model-based severity :func:`stuck_severity`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.ident.linked import ExtrapolationWarning, LinkedModel

__all__ = [
    "DeficitEstimate",
    "deficit_response",
    "estimate_deficits",
    "midpoint_schedule",
    "stuck_severity",
]


def deficit_response(linked: LinkedModel, r: np.ndarray) -> np.ndarray:
    r"""Responses :math:`\Phi` ``(n, L p, L m)`` of windows scheduled on ``r (n, L, 2)``.

    Row ``k p + i`` is output ``i`` at sample ``k``; column ``j m + l`` is input ``l`` at
    sample ``j``. :math:`\Phi` is block lower-triangular with a zero diagonal (an input
    reaches the prediction one sample later).
    """
    if not isinstance(linked, LinkedModel):
        raise ConfigError(f"linked must be a LinkedModel; got {describe(linked)}")
    sched = _array("r", r, ndim=3)
    n_win, n_s = sched.shape[:2]
    mats = linked.scheduled(sched)
    nx, p, m = linked.n_states, linked.n_outputs, linked.n_inputs
    gain = np.broadcast_to(mats.gain, (n_win, n_s, nx, p))
    b = np.broadcast_to(mats.b, (n_win, n_s, nx, m))
    c = np.broadcast_to(mats.c, (n_win, n_s, p, nx))
    x = np.zeros((n_win, nx, n_s * m))
    out = np.zeros((n_win, n_s, p, n_s * m))
    for k in range(n_s):
        if k > 0:
            out[:, k] = c[:, k - 1] @ x  # delta y_hat(k) = C_{k-1} delta x(k)
        nxt = mats.a0 @ x
        if k > 0:
            nxt += gain[:, k] @ out[:, k]
        nxt[:, :, k * m : (k + 1) * m] += b[:, k]
        x = nxt
    return out.reshape(n_win, n_s * p, n_s * m)


@dataclass(frozen=True, eq=False)
class DeficitEstimate:
    """Estimated valve-position deficits of ``n`` windows of ``L`` samples.

    Attributes
    ----------
    deficit
        :math:`\\hat d` ``(n, L, m)`` [deg]: position minus command.
    position
        :math:`\\hat p = u + \\hat d` ``(n, L, m)`` [deg].
    unexplained
        :math:`\\delta y_2 - \\Phi \\hat d` ``(n, L, p)``, in channel units.
    """

    deficit: np.ndarray
    position: np.ndarray
    unexplained: np.ndarray


def estimate_deficits(
    linked: LinkedModel,
    dy: np.ndarray,
    u: np.ndarray,
    r: np.ndarray,
    noise_var: np.ndarray,
    *,
    smoothing: float = 1.0,
    operating_point: str = "midpoint",
    smooth: int = 9,
) -> DeficitEstimate:
    r"""Deficits :math:`\hat d` of windows (see the module docstring).

    Parameters
    ----------
    linked
        The linked model whose state-space residual ``dy`` is.
    dy, u, r
        Residual ``(n, L, p)``, valve commands ``(n, L, m)`` and schedule ``(n, L, 2)``
        of the windows (e.g. from :class:`~ssme_detect.classify.windows.AlarmWindows`).
        NaN in ``dy`` marks a dropout: it gets zero weight (its ``unexplained`` is NaN).
    noise_var
        Per-channel noise variance ``(p,)`` (the weights :math:`W`).
    smoothing
        :math:`\lambda > 0`, on the second difference of the deficit [1/deg^2].
    operating_point
        ``"midpoint"`` (schedule :math:`\Phi` halfway between the requested and the
        actual operating point) or ``"request"`` (on ``r``).
    smooth
        Samples of the moving average of the Pc and MR residual for the midpoint.
    """
    res = _array("dy", dy, ndim=3, allow_nan=True)
    cmd = _array("u", u, ndim=3)
    sched = _array("r", r, ndim=3)
    n_win, n_s, p = res.shape
    m = linked.n_inputs
    if p != linked.n_outputs or cmd.shape != (n_win, n_s, m) or sched.shape[:2] != (n_win, n_s):
        raise DataError(
            f"dy, u and r must be (n, L, {linked.n_outputs}), (n, L, {m}) and (n, L, 2) of "
            f"one (n, L); got {describe(dy)}, {describe(u)} and {describe(r)}"
        )
    var = np.asarray(noise_var, dtype=np.float64)
    if var.shape != (p,) or not np.all(var > 0) or not np.all(np.isfinite(var)):
        raise ConfigError(
            f"noise_var must be {p} positive finite variances; got {describe(noise_var)}"
        )
    lam = float(smoothing)
    if not (np.isfinite(lam) and lam > 0):
        raise ConfigError(f"smoothing must be finite and > 0; got {describe(smoothing)}")
    if n_s < 3:
        raise DataError(f"windows must hold at least 3 samples; got {n_s}")
    if not present_any(res):
        raise DataError("dy holds a window without any finite sample")
    if operating_point == "midpoint":
        if not isinstance(smooth, int) or smooth < 1:
            raise ConfigError(f"smooth must be an integer >= 1; got {describe(smooth)}")
        sched = midpoint_schedule(linked, sched, res, smooth=smooth)
    elif operating_point != "request":
        raise ConfigError(
            f"operating_point must be 'midpoint' or 'request'; got {describe(operating_point)}"
        )
    d2 = np.zeros((n_s - 2, n_s))
    idx = np.arange(n_s - 2)
    d2[idx, idx], d2[idx, idx + 1], d2[idx, idx + 2] = 1.0, -2.0, 1.0
    penalty = lam * np.kron(d2.T @ d2, np.eye(m))
    present = np.isfinite(res)  # dropouts (NaN) get zero weight and stay NaN below
    res0 = np.where(present, res, 0.0)
    w_all = present.reshape(n_win, -1) * np.tile(1.0 / var, n_s)
    deficit = np.empty((n_win, n_s, m))
    unexplained = np.empty_like(res)
    for i0 in range(0, n_win, 64):  # in chunks: Phi is (L p) x (L m) per window
        phi = deficit_response(linked, sched[i0 : i0 + 64])
        for j, a in enumerate(phi):
            y = res0[i0 + j].reshape(-1)
            wa = a * w_all[i0 + j][:, None]
            x = np.linalg.solve(a.T @ wa + penalty, wa.T @ y)
            deficit[i0 + j] = x.reshape(n_s, m)
            unexplained[i0 + j] = (y - a @ x).reshape(n_s, p)
    unexplained[~present] = np.nan
    return DeficitEstimate(deficit, cmd + deficit, unexplained)


def midpoint_schedule(
    linked: LinkedModel, r: np.ndarray, dy: np.ndarray, *, smooth: int = 9
) -> np.ndarray:
    r"""The schedule halfway to the operating point the residual says the engine is at.

    :math:`r + \tfrac12 J^{-1} \overline{\delta y}_{P_c, MR}` (module docstring), with
    the Pc and MR residual (outputs 0 and 1, the quantities the schedule requests)
    smoothed by a centred moving average of ``smooth`` samples.
    """
    from scipy.ndimage import uniform_filter1d

    head = dy[:, :, :2]
    if not np.isfinite(head).all():  # dropouts: hold the last sample (then the next)
        head = _fill_gaps(head)
    off = uniform_filter1d(head, size=smooth, axis=1, mode="nearest")
    steps = np.array([0.5, 0.02])  # % RPL and MR: well inside the linked model's grid
    jac = np.empty((*r.shape[:2], 2, 2))
    for j, h in enumerate(steps):
        e = np.zeros(2)
        e[j] = h
        with warnings.catch_warnings():
            # the probes step half a percent past a schedule on the hull's edge on purpose
            warnings.simplefilter("ignore", ExtrapolationWarning)
            hi = linked.scheduled(r + e).y0
            lo = linked.scheduled(r - e).y0
        jac[..., :, j] = (
            np.broadcast_to(hi, (*r.shape[:2], hi.shape[-1]))[..., :2]
            - np.broadcast_to(lo, (*r.shape[:2], lo.shape[-1]))[..., :2]
        ) / (2 * h)
    shift = np.linalg.solve(jac, off[..., None])[..., 0]
    out: np.ndarray = r + 0.5 * shift
    return out


def stuck_severity(
    est: DeficitEstimate,
    valve: int,
    *,
    min_deficit: float = 0.3,
    min_samples: int = 5,
) -> np.ndarray:
    r"""Model-based stuck angle of ``valve`` (input index) per window.

    The median of :math:`\hat p_v` over the bound samples, :math:`\hat d_v \le
    -\text{min\_deficit}` (a stuck valve sits at its severity there); NaN where fewer
    than ``min_samples`` samples are bound (the valve never bound within the window).
    """
    if not isinstance(valve, int) or not 0 <= valve < est.deficit.shape[2]:
        raise ConfigError(
            f"valve must be an input index 0..{est.deficit.shape[2] - 1}; got {describe(valve)}"
        )
    bound = est.deficit[:, :, valve] <= -float(min_deficit)
    pos = np.where(bound, est.position[:, :, valve], np.nan)
    out = np.full(pos.shape[0], np.nan)
    enough = bound.sum(axis=1) >= int(min_samples)
    if enough.any():
        out[enough] = np.nanmedian(pos[enough], axis=1)
    return out


def present_any(dy: np.ndarray) -> bool:
    """Whether every window of ``dy (n, L, p)`` holds at least one finite sample."""
    return bool(np.isfinite(dy).any(axis=(1, 2)).all())


def _fill_gaps(a: np.ndarray) -> np.ndarray:
    """``a (n, L, c)`` with NaNs replaced by the last finite value along L (else the next)."""
    out = a.copy()
    for i in range(out.shape[0]):
        for c in range(out.shape[2]):
            col = out[i, :, c]
            ok = np.isfinite(col)
            if not ok.any():
                out[i, :, c] = 0.0
                continue
            idx = np.maximum.accumulate(np.where(ok, np.arange(col.size), 0))
            filled = col[idx]
            filled[: int(np.argmax(ok))] = col[int(np.argmax(ok))]
            out[i, :, c] = filled
    return out


def _array(name: str, value: object, *, ndim: int, allow_nan: bool = False) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{name} must be a numeric array; got {describe(value)}") from None
    if a.ndim != ndim:
        raise DataError(f"{name} must have {ndim} dimensions; got {describe(value)}")
    bad = np.isinf(a).any() if allow_nan else not np.all(np.isfinite(a))
    if bad:
        what = (
            "must not hold inf (NaN marks a dropout)"
            if allow_nan
            else "must be finite (no NaN or inf)"
        )
        raise DataError(f"{name} {what}")
    return a
