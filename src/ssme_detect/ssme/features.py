r"""Hypothesis-fit features of a window: what each fault mode would leave behind.

The diagnosis level does not read the raw 200-sample residual (a network on raw
windows learns the training profiles, not the faults: a stuck valve's residual depends
on how far the command passes the stuck angle). It reads how well each fault
hypothesis explains the valve deficits :math:`\hat d_v` and positions
:math:`\hat p_v = u_v + \hat d_v` (:mod:`ssme_detect.ssme.deficits`), and what the deficits
leave unexplained, over the samples after the onset (``lead`` onward, the last
``tail`` left out because they barely reach the residual).

Per valve :math:`v` (OPOV, then FPOV), with :math:`t` the time since the onset:

=====================  ===============================================================
``stuck_gap``          :math:`\hat s_v - \max_t u_v`: stuck angle (median of
                       :math:`\hat p_v` where :math:`\hat d_v \le -0.3` deg) less
                       the largest command (0 when nothing is bound)
``stuck_rms``          RMS of :math:`\hat p_v - \min(u_v, \hat s_v)` (stuck fit)
``frozen_rms``         RMS of :math:`\hat p_v - \operatorname{med}\hat p_v` (frozen fit)
``drift_rms``          RMS of :math:`\hat d_v - (a + b t)` (drift fit)
``drift_rate``         :math:`b` [deg/s]
``max``, ``min``       :math:`\max_t \hat d_v`, :math:`\min_t \hat d_v`
``mean_abs``           mean of :math:`|\hat d_v|`
``bound``              fraction of samples with :math:`\hat d_v \le -0.3` deg
``frozen_gap``         :math:`\operatorname{med}\hat p_v - u_v(0)`
=====================  ===============================================================

Per residual channel :math:`c` (Pc, MR, HPFTP and HPOTP speed), of the unexplained
residual in units of its noise :math:`\sigma_c`: ``rms``, ``mean`` and ``slope``
(least-squares slope per second).
"""

from __future__ import annotations

import numpy as np

from ssme_detect.core.errors import DataError, describe
from ssme_detect.engine.channels import SAMPLE_INTERVAL_S
from ssme_detect.ssme.deficits import DeficitEstimate

__all__ = ["BOUND_DEG", "FEATURE_NAMES", "window_features"]

#: Deficit [deg] below which a valve counts as bound (held below its command).
BOUND_DEG = 0.3

_VALVE = (
    "stuck_gap",
    "stuck_rms",
    "frozen_rms",
    "drift_rms",
    "drift_rate",
    "max",
    "min",
    "mean_abs",
    "bound",
    "frozen_gap",
)
_CHANNEL = ("rms", "mean", "slope")
#: Names of the columns of :func:`window_features`.
FEATURE_NAMES: tuple[str, ...] = (
    *(f"{v}.{f}" for v in ("opov", "fpov") for f in _VALVE),
    *(f"{c}.{f}" for c in ("pc", "mr", "hpftp", "hpotp") for f in _CHANNEL),
)


def window_features(
    est: DeficitEstimate,
    u: np.ndarray,
    noise_sd: np.ndarray,
    *,
    lead: int,
    tail: int = 10,
    dt: float = SAMPLE_INTERVAL_S,
) -> np.ndarray:
    """Features ``(n, len(FEATURE_NAMES))`` of ``n`` windows (module docstring).

    Parameters
    ----------
    est
        Deficits of the windows.
    u
        Valve commands of the windows ``(n, L, 2)``.
    noise_sd
        Noise sd of the residual channels ``(4,)``.
    lead
        Samples before the estimated onset at the start of each window.
    tail
        Samples left out at the end.
    dt
        Sample interval [s].
    """
    cmd = np.asarray(u, dtype=np.float64)
    n, length, m = est.deficit.shape
    if cmd.shape != (n, length, m):
        raise DataError(f"u must be {(n, length, m)} like the deficits; got {describe(u)}")
    post = slice(lead, length - tail)
    if length - tail - lead < 5:
        raise DataError(f"lead={lead} and tail={tail} leave fewer than 5 of {length} samples")
    d = est.deficit[:, post]
    p = est.position[:, post]
    c = cmd[:, post]
    k = d.shape[1]
    t = np.arange(k) * dt
    design = np.stack([np.ones(k), t], axis=1)
    cols: list[np.ndarray] = []
    for v in range(m):
        dv, pv, cv = d[:, :, v], p[:, :, v], c[:, :, v]
        bound = dv <= -BOUND_DEG
        ok = bound.sum(axis=1) >= 5
        s_hat = cv.max(axis=1)
        if ok.any():
            s_hat[ok] = np.nanmedian(np.where(bound[ok], pv[ok], np.nan), axis=1)
        p_med = np.median(pv, axis=1)
        coef = np.linalg.lstsq(design, dv.T, rcond=None)[0]
        cols += [
            s_hat - cv.max(axis=1),
            _rms(pv - np.minimum(cv, s_hat[:, None])),
            _rms(pv - p_med[:, None]),
            _rms(dv - (design @ coef).T),
            coef[1],
            dv.max(axis=1),
            dv.min(axis=1),
            np.abs(dv).mean(axis=1),
            bound.mean(axis=1),
            p_med - cv[:, 0],
        ]
    sd = np.asarray(noise_sd, dtype=np.float64)
    un = est.unexplained[:, post] / sd
    for ch in range(un.shape[2]):
        uc = un[:, :, ch]
        gaps = ~np.isfinite(uc)  # dropouts: left out of the mean, flat in the slope
        mean = np.nanmean(np.where(gaps.all(axis=1, keepdims=True), 0.0, uc), axis=1)
        flat = np.where(gaps, mean[:, None], uc)
        slope = np.linalg.lstsq(design, flat.T, rcond=None)[0][1]
        cols += [_rms(flat), mean, slope]
    return np.stack(cols, axis=1)


def _rms(a: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.sqrt(np.mean(a**2, axis=1))
    return out
