r"""A CUSUM bank for stuck valves that follows the command: the binding test.

A stuck valve of the campaign may not open above the angle :math:`\theta` where it
bound: its position is :math:`\min(c_k, \theta)` for the command :math:`c_k`, so the
deficit :math:`d_k = \max(0,\ c_k - \theta)` grows while the command rises past
:math:`\theta`, holds while it holds, and vanishes once it falls below. A constant-shift
CUSUM member sees a stuck valve in a transient as a shift of the wrong size, or one
that comes and goes; here each member carries the hypothesis itself.

Member :math:`(v, \delta)` (valve :math:`v`, deficit :math:`\delta` at the binding)
dates the binding at its CUSUM's last zero, as a CUSUM dates a change: a member whose
statistic is zero after sample :math:`k` hypothesises the binding there,
:math:`\theta = c_{v,k} - \delta` (a valve's trace reaches the outputs a sample late, so
dating it at the next sample instead would never let the statistic leave zero). From
then on the deficit is read off the command, and its trace on the residual is the
model's response to it,

.. math::
    \mu_k = -\sum_{j=0}^{W-1} h_j\, d_{k-j}, \qquad h_j = G(j) - G(j-1),

with :math:`G` the model's step signature of the valve
(:func:`~ssme_detect.detect.signature.fault_signature`, :math:`G(-1) = 0`, settled by
:math:`W` samples) at the point of a grid over the operating range nearest to the
sample's request (:func:`schedule_grid`, :func:`grid_index`): a valve's gains change
along a profile, some of them in sign. On a residual whitened per sample,
:math:`z_k = L_k^{-1}(r_k - b_k)` (``dy2c``), the trace is :math:`w_k = L_k^{-1}\mu_k`
and the member's statistic

.. math::
    S_k = \max\left(0,\ S_{k-1} + w_k^\top z_k - \tfrac12 w_k^\top w_k\right),

the exact log-likelihood-ratio CUSUM of the hypothesis; the bank alarms when
:math:`\max_{v,\delta} S_k \ge h`. While the hypothesis says the valve follows its
command (:math:`d = 0`) the statistic holds. A member restarts its hypothesis at every
zero of its statistic, so the cost per sample is one convolution of :math:`W` taps per
member. The test reads the commands (``dy2b`` carries them, and the grid point, beside
:math:`z_k` and :math:`L_k^{-1}`), which every detector of the campaign may.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.detect.base import SequentialDetector

__all__ = ["BindingCUSUM", "binding_source", "grid_index", "impulse_response", "schedule_grid"]


def impulse_response(step: np.ndarray) -> np.ndarray:
    """:math:`h_j = G(j) - G(j-1)` ``(..., W, p, m)`` of step signatures ``(..., W, p, m)``."""
    g = np.asarray(step, dtype=np.float64)
    if g.ndim not in (3, 4) or g.shape[-3] < 1 or not np.all(np.isfinite(g)):
        raise ConfigError(
            f"step must be finite (W, p, m) or (points, W, p, m) signatures; got {describe(step)}"
        )
    return np.diff(g, axis=-3, prepend=np.zeros_like(g[..., :1, :, :]))


def schedule_grid(lo: np.ndarray, hi: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Points ``(G, c)`` of the grid from ``lo`` to ``hi`` by ``steps`` per schedule
    variable (the last variable fastest)."""
    axes = [np.arange(a, b + 0.5 * d, d) for a, b, d in zip(lo, hi, steps, strict=True)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.reshape(-1) for m in mesh], axis=-1)


def grid_index(sched: np.ndarray, lo: np.ndarray, hi: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The index in :func:`schedule_grid` of the point nearest to each sample of ``sched``
    ``(..., c)`` (clipped to the grid)."""
    s = np.asarray(sched, dtype=np.float64)
    counts = [len(np.arange(a, b + 0.5 * d, d)) for a, b, d in zip(lo, hi, steps, strict=True)]
    idx = [
        np.clip(np.rint((s[..., i] - lo[i]) / steps[i]), 0, counts[i] - 1).astype(np.intp)
        for i in range(s.shape[-1])
    ]
    return np.ravel_multi_index(tuple(idx), tuple(counts))


def binding_source(
    z: np.ndarray, cmd: np.ndarray, linv: np.ndarray, point: np.ndarray
) -> np.ndarray:
    """``dy2b``: the whitened residual ``(R, N, p)``, the commands ``(R, N, m)``, the
    per-sample whitening :math:`L_k^{-1}` ``(R, N, p, p)`` and the grid point of the
    request ``(R, N)``, side by side ``(R, N, p + m + p^2 + 1)`` (all but :math:`z`
    broadcast over the runs)."""
    if np.ndim(z) != 3:
        raise ConfigError(f"z must be a (R, N, p) residual; got {describe(z)}")
    r, n, p = z.shape
    for name, arr, tail in (("cmd", cmd, 1), ("linv", linv, 2), ("point", point, 0)):
        shape = np.shape(arr)
        lead = shape[: len(shape) - tail]
        if (
            len(lead) > 2
            or lead[-1:] not in ((n,), ())
            or (len(lead) == 2 and lead[0] not in (1, r))
        ):
            raise ConfigError(
                f"{name} must have the {n} samples of z (shared or one per run); got "
                f"{describe(arr)}"
            )
    c = np.broadcast_to(cmd, (r, n, np.shape(cmd)[-1]))
    lk = np.broadcast_to(linv, (r, n, p, p)).reshape(r, n, p * p)
    pt = np.broadcast_to(np.asarray(point, dtype=np.float64), (r, n))[..., None]
    return np.concatenate([z, c, lk, pt], axis=-1)


class BindingCUSUM(SequentialDetector):
    """The binding test of the module notes.

    Parameters
    ----------
    step
        The model's step signature ``(W, p, m)`` of each valve (a unit step up), or one
        per grid point ``(G, W, p, m)``, chosen per sample by the source's last column.
    deficits
        :math:`\\delta` of the members [deg]; every valve gets one member per deficit.
    threshold
        :math:`h`.
    restart
        Restart every member after an alarm (the statistic from zero).
    """

    name = "binding-cusum"

    def __init__(
        self,
        step: np.ndarray,
        deficits: Sequence[float],
        threshold: float,
        *,
        restart: bool = True,
    ) -> None:
        taps = impulse_response(step)
        self.h_taps = taps if taps.ndim == 4 else taps[None]
        _, w, p, m = self.h_taps.shape
        d = np.asarray(list(deficits), dtype=np.float64)
        if d.ndim != 1 or d.size == 0 or not np.all(np.isfinite(d) & (d > 0)):
            raise ConfigError(f"deficits must be positive numbers; got {describe(deficits)}")
        real = isinstance(threshold, int | float | np.floating)
        if isinstance(threshold, bool) or not real or not np.isfinite(threshold) or threshold <= 0:
            raise ConfigError(f"threshold must be a positive number; got {describe(threshold)}")
        self.p, self.m, self.window = p, m, w
        #: member j: valve valves_[j], deficit deficits_[j]
        self.valves_ = np.tile(np.arange(m), d.size)
        self.deficits_ = np.repeat(d, m)
        self.threshold = float(threshold)
        # taps of each member's valve (G, W, p, M), the sign of a deficit folded in
        self._taps = -self.h_taps[..., self.valves_]
        super().__init__(dim=p + m + p * p + 1, restart=restart)

    def _initial_state(self, n_streams: int) -> dict[str, np.ndarray]:
        n_members = self.valves_.size
        return {
            "stat": np.zeros(n_streams),
            "s": np.zeros((n_streams, n_members)),
            "theta": np.full((n_streams, n_members), np.nan),
            "hist": np.zeros((n_streams, n_members, self.window)),
        }

    def _step(
        self, state: dict[str, np.ndarray], r: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        p, m = self.p, self.m
        z = r[:, :p]
        cmd = r[:, p : p + m][:, self.valves_]
        linv = r[:, p + m : p + m + p * p].reshape(-1, p, p)
        point = np.clip(r[:, -1].astype(np.intp), 0, self._taps.shape[0] - 1)
        theta = state["theta"]
        deficit = np.where(np.isnan(theta), 0.0, np.maximum(0.0, cmd - theta))
        hist = np.concatenate([deficit[..., None], state["hist"][..., :-1]], axis=-1)
        mu = np.einsum("rmw,rwpm->rmp", hist, self._taps[point])
        w = np.einsum("rpq,rmq->rmp", linv, mu)
        llr = np.einsum("rmp,rp->rm", w, z) - 0.5 * np.einsum("rmp,rmp->rm", w, w)
        s = np.maximum(0.0, state["s"] + llr)
        stat = s.max(axis=1)
        alarm = stat >= self.threshold
        # a member at zero dates the binding here: the valve bound delta below this
        # sample's command, so the next sample carries the trace of this one's deficit
        zero = s <= 0.0
        theta = np.where(zero, cmd - self.deficits_, theta)
        fresh = np.zeros_like(hist)
        fresh[..., 0] = self.deficits_
        hist = np.where(zero[..., None], fresh, hist)
        return {"stat": stat, "s": s, "theta": theta, "hist": hist}, stat, alarm
