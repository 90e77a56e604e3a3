r"""The oracle: a CUSUM on the exact log-likelihood ratio of the true fault signature.

It sees the same measurements as every other detector and knows what they do not: the
noise-free fault-free trajectory :math:`y^{nom}`, so that its residual
:math:`e_k = y_k - y^{nom}_k` is white Gaussian sensor noise
(:math:`\Sigma = \mathrm{diag}\,\sigma_i^2`) without a fault, and the fault's true
signature, its noise-free effect :math:`\mu_k = y^{f}_k - y^{nom}_k` from the binding
sample on (zero before). The exact log-likelihood ratio of sample :math:`k` and the
CUSUM on it are

.. math::
    s_k = \mu_k^\top\Sigma^{-1} e_k - K_k, \quad K_k = \tfrac12 \mu_k^\top\Sigma^{-1}\mu_k,
    \qquad g_k = \max(0,\ g_{k-1} + s_k), \quad \text{alarm when } g_k \ge h .

Knowing the signature *and when it starts* makes it a lower bound on the delay of any
detector that sees the same data at the same false-alarm rate: such a detector, with
its alarms before the binding ignored, is one of the detectors the oracle's
log-likelihood ratio dominates. Without a fault :math:`s_k \sim N(-K_k, 2K_k)`,
independent over :math:`k`, so the threshold for the campaign's rate is calibrated on
Monte-Carlo draws of that null law spanning ``nominal_hours`` (the rule of
:mod:`~ssme_detect.bench.thresholds`: at most :math:`\lfloor\lambda T\rfloor` alarms,
counted as the detectors' are, once per firing or after every restart), with no engine
runs needed.

Knowing when the fault starts is worth most on the largest faults, where the oracle
alarms on the first sample that carries the fault: a detector that does not know the
onset must hold its rate over every sample, so on that one sample it can do no better
than the one-sample test of the known signature at the per-sample level
:math:`p = \lambda\,\Delta t / 3600` (:func:`first_sample_power`).

First-order asymptotic delay (Lorden), printed for reference only: with
:math:`K^*` the mean information per sample over the first ``span_s`` seconds after
binding and :math:`\mathrm{ARL}_0 = 3600/(\lambda\,\Delta t)` samples,

.. math::  \bar\tau \approx \frac{\ln \mathrm{ARL}_0}{K^*}\,\Delta t .
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ssme_detect.bench.thresholds import allowed_alarms, firing_threshold

__all__ = ["OracleResult", "cusum_path", "first_sample_power", "oracle_delays"]


@dataclass(frozen=True, eq=False)
class OracleResult:
    """Per fault run: first alarm at or after binding (-1: none), alarms before it,
    the threshold, and the asymptotic delay [s] (NaN where the fault never binds or
    leaves no trace)."""

    first_alarm: np.ndarray
    early: np.ndarray
    threshold: np.ndarray
    asymptotic_s: np.ndarray


def cusum_path(s: np.ndarray, h: float | None) -> tuple[np.ndarray, np.ndarray]:
    """CUSUM :math:`g_k = \\max(0, g_{k-1} + s_k)` over ``s`` ``(R, N)`` (NaN: skipped).

    With ``h`` it restarts at 0 after each alarm (:math:`g \\ge h`); returns the
    statistic and the alarms, both ``(R, N)``.
    """
    g = np.zeros(s.shape[0])
    stat = np.empty(s.shape)
    alarm = np.zeros(s.shape, dtype=bool)
    for k in range(s.shape[1]):
        sk = s[:, k]
        g = np.where(np.isnan(sk), g, np.maximum(0.0, g + np.nan_to_num(sk)))
        stat[:, k] = g
        if h is not None:
            fired = g >= h
            alarm[:, k] = fired
            g = np.where(fired, 0.0, g)
    return stat, alarm


def _calibrate(
    kl: np.ndarray,
    valid: np.ndarray,
    n_runs: int,
    allowed: int,
    rng: np.random.Generator,
    per_firing: bool,
) -> float:
    """Smallest threshold with at most ``allowed`` alarms over ``n_runs`` null runs
    (at most one per run with ``per_firing``)."""
    s = np.sqrt(2.0 * kl) * rng.standard_normal((n_runs, kl.size)) - kl
    s[:, ~valid] = np.nan
    maxima = cusum_path(s, None)[0].max(axis=1)
    if per_firing:
        return firing_threshold(maxima, allowed)[0]
    order = np.sort(maxima)[::-1]
    # as in thresholds.calibrate_threshold: only runs among the allowed + 1 largest
    # unrestarted maxima can alarm at an admissible threshold
    cut = float(order[min(allowed, n_runs - 1)])
    lo = max(float(np.nextafter(cut, np.inf)), 1e-9) if allowed < n_runs else 1e-9
    top = s[maxima >= cut]

    def count(h: float) -> int:
        return int(cusum_path(top, h)[1].sum())

    if count(lo) <= allowed:
        return lo
    hi = float(order[0]) * (1.0 + 1e-9) + 1e-9
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if count(mid) <= allowed:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-9 * max(1.0, hi):
            break
    return hi


def oracle_delays(
    residual: np.ndarray,
    signature: np.ndarray,
    bind: np.ndarray,
    noise_var: np.ndarray,
    *,
    dt: float,
    target_per_hour: float,
    nominal_hours: float,
    seeds: np.ndarray,
    span_s: float = 2.0,
    per_firing: bool = False,
) -> OracleResult:
    """Run the oracle on fault runs.

    Parameters
    ----------
    residual
        :math:`y - y^{nom}` ``(R, N, p)`` (NaN for left-out samples).
    signature
        The noise-free fault effects :math:`y^f - y^{nom}` ``(R, N, p)``.
    bind
        Binding sample per run (-1: never binds).
    noise_var
        Sensor noise variances ``(p,)``.
    dt, target_per_hour, nominal_hours
        Sample interval [s], the false-alarm rate per hour, and the hours of null runs
        each threshold is calibrated on.
    seeds
        A seed per run for its null draws.
    span_s
        Length [s] after binding over which :math:`K^*` is averaged (asymptotic delay).
    per_firing
        Calibrate with at most one alarm per null run (a false alarm ends the firing), as
        the campaign's detectors are where ``false_alarms == "firing"``.
    """
    n_runs, _n_samples, _ = residual.shape
    inv = 1.0 / np.asarray(noise_var, dtype=np.float64)
    valid = np.isfinite(residual).all(axis=2)
    arl0 = 3600.0 / (target_per_hour * dt)
    span = max(round(span_s / dt), 1)
    first = np.full(n_runs, -1, dtype=np.intp)
    early = np.zeros(n_runs, dtype=np.intp)
    thr = np.full(n_runs, np.nan)
    asym = np.full(n_runs, np.nan)
    for i in range(n_runs):
        b = int(bind[i])
        if b < 0:
            continue
        mu = np.array(signature[i], dtype=np.float64)
        mu[:b] = 0.0
        kl = 0.5 * np.einsum("kp,p,kp->k", mu, inv, mu)
        if not kl.sum() > 0.0:
            continue  # no trace on the outputs at all
        k_star = float(kl[b : b + span].mean())
        if k_star > 0.0:
            asym[i] = math.log(arl0) / k_star * dt
        n_valid = int(valid[i].sum())
        n_null = max(math.ceil(nominal_hours * 3600.0 / (n_valid * dt)), 1)
        allowed = allowed_alarms(target_per_hour, n_null * n_valid * dt / 3600.0)
        rng = np.random.default_rng([int(seeds[i]), 2])  # not the run's own noise stream
        h = _calibrate(kl, valid[i], n_null, allowed, rng, per_firing)
        thr[i] = h
        s = np.einsum("kp,p,kp->k", mu, inv, residual[i]) - kl
        _, alarm = cusum_path(s[None], h)
        idx = np.nonzero(alarm[0])[0]
        early[i] = int(np.sum(idx < b))
        after = idx[idx >= b]
        first[i] = int(after[0]) if after.size else -1
    return OracleResult(first, early, thr, asym)


def first_sample_power(
    signature: np.ndarray,
    bind: np.ndarray,
    noise_var: np.ndarray,
    *,
    dt: float,
    target_per_hour: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""The best chance an onset-blind detector has to alarm on a fault's first sample.

    The first sample at or after binding where the fault's noise-free effect
    :math:`\mu_k` shows (above a thousandth of the noise) carries
    :math:`d = \lVert\mu_k\rVert_{\Sigma^{-1}} \ge 10^{-3}` (white sensor noise
    :math:`\Sigma`), and the samples before it carry nothing of the fault. A
    detector that holds :math:`\lambda` false alarms per hour over every sample, without
    knowing when a fault starts, alarms on any one fault-free sample with probability up
    to :math:`p = \lambda\Delta t/3600`; on that sample no test does better than the
    Neyman-Pearson test of the known direction :math:`\mu_k` at level :math:`p`, whose
    power is

    .. math:: P_1 = \Phi\bigl(d - z_{1-p}\bigr).

    Where :math:`P_1 < 1/2` on most runs, such a detector's median delay is at least two
    samples, while the oracle, which knows the onset, may alarm on the first.

    Parameters
    ----------
    signature
        Noise-free fault effects :math:`y^f - y^{nom}` ``(R, N, p)``.
    bind
        Binding sample per run (-1: never binds).
    noise_var
        Sensor noise variances ``(p,)``.
    dt, target_per_hour
        Sample interval [s] and the false-alarm rate per hour.

    Returns
    -------
    tuple of numpy.ndarray
        :math:`d` and :math:`P_1` per run (NaN where the fault never binds or leaves no
        trace).
    """
    from scipy.stats import norm

    mu_all = np.asarray(signature, dtype=np.float64)
    inv = 1.0 / np.asarray(noise_var, dtype=np.float64)
    z = float(norm.isf(target_per_hour * dt / 3600.0))
    d = np.full(mu_all.shape[0], np.nan)
    for i, b in enumerate(np.asarray(bind)):
        if b < 0:
            continue
        dist = np.sqrt(np.einsum("kp,p,kp->k", mu_all[i, b:], inv, mu_all[i, b:]))
        hit = np.flatnonzero(dist >= 1e-3)
        if hit.size:
            d[i] = dist[hit[0]]
    return d, norm.cdf(d - z)
