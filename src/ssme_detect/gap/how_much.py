r"""How much: the held-out runs before and after adding the diagnosed effect.

For the answer of :func:`~ssme_detect.gap.attribution.attribute` (the verdict's effect
at its fitted parameter, with its pair's second effect where the pair search found one,
or the best tied candidate's; nothing when "unexplained"), on
the held-out runs (split by run):

- NRMSE per channel before and after (:func:`~ssme_detect.gap.where.channel_nrmse`);
- whiteness per channel: the Ljung-Box p-value at 25 lags of the residual, before and
  after (statsmodels);
- the downstream false-alarm rate: the Neyman-Pearson :math:`\chi^2` test of
  :class:`~ssme_detect.detect.NPThreshold` on the residual
  :math:`r_k = y_k - \hat y_k`, designed as a user of the simulator would design it
  (fault-free residual covariance :math:`\Sigma = \operatorname{diag}\sigma_j^2`, the
  sensor noise, and a false-alarm probability :math:`\alpha` per sample, threshold
  :math:`\chi^2_{p,1-\alpha}`), run on the real held-out runs, which are fault-free: every
  alarm is false. With the simulator right, the rate is :math:`\alpha`; the gap
  inflates it, and the correction should bring it back. A ``noise`` answer corrects
  the design instead (its :math:`\sigma` added to the channel's variance).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ssme_detect.gap.candidate import Simulator
from ssme_detect.gap.evidence import ljung_box_p
from ssme_detect.gap.verdict import Attribution
from ssme_detect.gap.where import channel_nrmse

__all__ = ["alarm_share", "false_alarm_rate", "how_much"]


def alarm_share(e: np.ndarray, var: np.ndarray, alpha: float) -> tuple[float, int]:
    """Alarms per valid sample of the :math:`\\chi^2` test on residuals ``e`` ``(R, N, p)``
    designed for covariance ``diag(var)`` at ``alpha``, and the number of valid samples
    (those with every channel finite)."""
    from ssme_detect.detect import NPThreshold

    flat = e.reshape(-1, e.shape[-1])
    ok = np.isfinite(flat).all(axis=1)
    if not ok.any():
        return float("nan"), 0
    det = NPThreshold(np.diag(var), alpha, mode="chi2")
    res = det.run(flat[ok][None])
    return float(res.n_alarms[0] / ok.sum()), int(ok.sum())


def false_alarm_rate(e: np.ndarray, var: np.ndarray, alpha: float) -> tuple[float, int]:
    """Deprecated name of :func:`alarm_share` (0.2; it goes in 0.4): one name, one meaning,
    and :func:`ssme_detect.detect.calibrate.false_alarm_rate` is a detector's rate."""
    import warnings

    warnings.warn(
        "ssme_detect.gap.how_much.false_alarm_rate is now alarm_share",
        DeprecationWarning,
        stacklevel=2,
    )
    return alarm_share(e, var, alpha)


def how_much(
    att: Attribution,
    held: tuple[np.ndarray, np.ndarray, np.ndarray],
    outputs: Sequence[str],
    dt: float,
    *,
    noise_var: Mapping[str, float] | None = None,
    simulate: Simulator | None = None,
    alpha: float = 1e-3,
) -> dict[str, Any]:
    """Before and after on the held-out runs ``(real, inputs, simulated)`` (see the module
    notes); the detector block needs the noise variance of every output."""
    real, u, y_sim = held
    after = att.corrected(u, y_sim, dt, simulate)
    chans = list(outputs)

    def per_channel(v: np.ndarray) -> dict[str, float]:
        return dict(zip(chans, (float(x) for x in v), strict=True))

    def white(pred: np.ndarray) -> dict[str, float]:
        return {c: ljung_box_p(real[..., j] - pred[..., j]) for j, c in enumerate(chans)}

    answer: list[dict[str, Any]] | None = [
        {"effect": c.effect.name, "channel": c.channel, "params": {c.effect.parameter: float(t)}}
        for c, t in att.correction
    ] or None
    if att.verdict == "noise":  # it changes the detector's design, not the prediction
        fit = next(
            f for f in att.ranking if (f.effect, f.channel) == ("noise", att.verdict_channel)
        )
        answer = [{"effect": "noise", "channel": fit.channel, "params": dict(fit.params),
                   "applied_to": "the detector's design (its noise variance)"}]  # fmt: skip
    out: dict[str, Any] = {
        "answer": answer,
        "nrmse_before": per_channel(channel_nrmse(real, y_sim)),
        "nrmse_after": per_channel(channel_nrmse(real, after)),
        "ljung_box_p_before": white(y_sim),
        "ljung_box_p_after": white(after),
    }
    if noise_var is not None and all(c in noise_var for c in chans):
        var0 = np.array([float(noise_var[c]) for c in chans])
        var1 = var0.copy()
        if att.verdict == "noise" and answer is not None and att.verdict_channel in chans:
            var1[chans.index(att.verdict_channel)] += answer[0]["params"]["sigma"] ** 2
        before, n = alarm_share(real - y_sim, var0, alpha)
        fixed, _ = alarm_share(real - after, var1, alpha)
        per_hour = 3600.0 / dt
        out["detector"] = {
            "test": "Neyman-Pearson chi-square, per sample",
            "alpha_per_sample": alpha,
            "design_per_hour": alpha * per_hour,
            "before_per_hour": before * per_hour,
            "after_per_hour": fixed * per_hour,
            "n_samples": n,
        }
    return out
