r"""Which effect: fit every candidate on calibration runs, rank them, and decide.

For a candidate (an effect of :mod:`~ssme_detect.gap.effects` on one channel) the
parameter :math:`\hat\theta` minimises the residual sum of squares over the calibration
runs, each output channel weighted by the inverse variance of its unmodified residual
(a grid over the effect's bounds, then a bounded Brent refinement around the best
point; a deadband, whose misfit is piecewise constant in its width, has every piece of
its bounds screened instead, :mod:`~ssme_detect.gap.screen`). With :math:`n_j` valid
samples and :math:`\mathrm{RSS}_j` on channel :math:`j`,

.. math::
    \mathrm{BIC} = \sum_j n_j \ln(\mathrm{RSS}_j / n_j) + k \ln n, \qquad
    \texttt{evidence} = \mathrm{BIC}_{\text{unmodified}} - \mathrm{BIC}_{\text{candidate}}

(:math:`k = 1` parameter; positive evidence favours the candidate). The ``noise``
candidate leaves the prediction unchanged: its evidence compares a variance fixed at the
known sensor noise :math:`\sigma_0^2` with a free one,
:math:`n\,(\rho - 1 - \ln\rho) - \ln n` with :math:`\rho` the residual's variance about
each run's mean over :math:`\sigma_0^2` (a bias is not noise),
counted only when :math:`\rho > 1`; it is significant only if the residual is also
white (Ljung-Box :math:`p \ge 0.01`), and its shrink ratio is 1 by construction.

On the held-out runs (split by run) the gap before and after is the NRMSE of
:mod:`~ssme_detect.gap.where` on the candidate's channel (sensor effects) or the mean over
the outputs (input and process effects), and ``shrink_ratio`` = before / after. A
candidate is *significant* when its evidence reaches ``threshold`` (10: "very strong" on
the scale of Kass & Raftery 1995) and its held-out shrink ratio exceeds ``min_shrink``.

A significant candidate *explains* the gap (``adequate``) when what it leaves of it is
small. With :math:`E = \sum_j (\overline{e_j^2}/\sigma_j^2 - 1)` the held-out gap's
excess over the sensor noise summed over the outputs (a channel whose noise is not given
has :math:`\sigma_j^2` estimated as half the mean square first difference of its
unmodified calibration residual: white noise doubles under differencing, a smooth gap
adds little), ``leftover`` =
:math:`E_\text{after}/E_\text{before}` and ``leftover_z`` = :math:`E_\text{after}` in
standard deviations of its noise-only value, :math:`\sqrt{\sum_j 2/n_j}`
(``leftover_cal`` and ``leftover_z_cal`` are the same on the calibration runs); the
candidate explains the gap when ``leftover`` is at most its allowed fraction or its
``leftover_z`` is at most the setting of that name (3). The allowed fraction is
``max_leftover`` (0.2), or the candidate's own
:attr:`~ssme_detect.gap.effects.Effect.tolerance` where it has a smaller one: 0.05 for
``sensor-lag``, and 0 for the exact forms (bias, gain, delay), which explain the gap
only if they leave every run within the noise (``leftover_z`` and ``leftover_z_cal`` <=
3: the calibration runs' levels may tell a form from its stand-ins where the held-out
runs' do not) and leave it white (``structure_z`` <= 3, the segment-mean test of
:mod:`~ssme_detect.gap.structure` on the candidate's channel, every run: a stand-in's
slow leftover moves long segments' means where it hardly moves the mean square; where a
channel has no noise level, z is NaN and an exact form is judged by ``max_leftover``).
This is the open-set test: a candidate that only stands in for an effect outside the
library leaves a gap the noise cannot account for, and the answer is then "unexplained"
rather than the stand-in. Held-out runs with no gap of their own
(:math:`E_\text{before}` within ``NO_GAP_Z`` = 3 standard deviations of zero) cannot
show a shrink; there a candidate is significant on its evidence if it leaves the
held-out runs within the noise, and explains the gap by ``leftover_cal`` (an exact form
by ``leftover_z_cal`` and ``structure_z`` <= 3). The ``noise`` candidate changes no
prediction; its own test (a white residual) stands for this one.

The verdict is the best candidate that explains the gap, ``"unexplained"`` when there is
none, and ``"ambiguous"`` when another one is not told from the best (listed in
``tied``): its evidence within ``tie``, or Vuong's (1989) test of non-nested fits
(:func:`vuong_z`, Newey-West variance: the residuals of a wrong fit are autocorrelated)
not rejecting equal fit at 5 %. The ranking lists the candidates that explain the gap
first, then the other significant ones, each group by decreasing evidence. Effects on
inputs need a simulator that can be re-run; with paired files only they are reported as
untested.

A greedy search then covers pairs: with the best significant candidate at its fitted
parameter, every other candidate is fitted on top of it; the best pair is reported
(``pair``) when its evidence beats the single effect's by ``threshold`` more (the second
parameter must earn its :math:`\ln n`) and it shrinks the held-out gap by ``min_shrink``
more. When no single candidate explains the gap but the pair does (its own leftover
small, as above, at the smaller of its two effects' allowed fractions, so that an exact
form refused alone does not come back in a pair), the verdict is the pair's first effect
and ``pair`` names both.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ssme_detect.core.errors import SSMEDetectError
from ssme_detect.gap.candidate import (
    Candidate,
    Simulator,
    candidates,
    predict,
    with_reference,
)
from ssme_detect.gap.evidence import (
    Excess,
    bic,
    channel_rss,
    difference_variance,
    leftover_structure,
    ljung_box_p,
    ratio,
    sample_scores,
    vuong_z,
)
from ssme_detect.gap.fitting import fit_pair, fit_theta, weighted_misfit
from ssme_detect.gap.nonlinear import clip_levels
from ssme_detect.gap.verdict import NO_GAP_Z, Attribution, Fit, decide, explains
from ssme_detect.gap.where import channel_nrmse

# the pieces of a diagnosis live in their own modules (candidate, evidence, fitting,
# verdict); their public names are re-exported here, where 0.2 had them
__all__ = [
    "NO_GAP_Z",
    "Attribution",
    "Candidate",
    "Fit",
    "Simulator",
    "attribute",
    "candidates",
    "decide",
    "ljung_box_p",
    "vuong_z",
]


def _best_shape(
    group: Sequence[Candidate],
    cal: tuple[np.ndarray, np.ndarray, np.ndarray],
    dt: float,
    weights: np.ndarray,
    simulate: Simulator | None,
    n_grid: int,
) -> tuple[Candidate, float, np.ndarray]:
    """The shape of ``group`` (one effect on one channel) of the least weighted misfit on
    the calibration runs, its parameter and its prediction."""
    real, u, y_sim = cal
    fits = []
    for c in group:  # never empty: the groups are built from the candidates
        theta = fit_theta(c, real, u, y_sim, dt, weights, simulate, n_grid)
        pred = predict(c, theta, u, y_sim, dt, simulate)
        fits.append((weighted_misfit(real, pred, weights), c, theta, pred))
    _, c, theta, pred = min(fits, key=lambda f: f[0])
    return c, theta, pred


def attribute(
    cal: tuple[np.ndarray, np.ndarray, np.ndarray],
    held: tuple[np.ndarray, np.ndarray, np.ndarray],
    cands: Sequence[Candidate],
    dt: float,
    *,
    noise_var: Mapping[int, float] | None = None,
    simulate: Simulator | None = None,
    threshold: float = 10.0,
    min_shrink: float = 1.05,
    tie: float = 2.0,
    max_leftover: float = 0.2,
    leftover_z: float = 3.0,
    n_grid: int = 21,
    untested: Sequence[dict[str, str]] = (),
    pairs: bool = True,
) -> Attribution:
    """Fit, rank and decide (see the module notes).

    ``cal`` and ``held`` are ``(real outputs, inputs, simulated outputs)`` of the
    calibration and the held-out runs, ``(R, N, p)``, ``(R, N, m)``, ``(R, N, p)``.
    ``noise_var`` gives the known sensor noise variance of output channels (for the
    ``noise`` candidate).
    """
    real, u, y_sim = cal
    h_real, h_u, h_sim = held
    # references from the simulator's side of every run (its inputs and predictions, no
    # real held-out data), so that held-out runs see the same full scale and pivot
    design = getattr(simulate, "design_inputs", None) or {}
    all_u, all_sim = np.concatenate([u, h_u]), np.concatenate([y_sim, h_sim])
    cands = [with_reference(c, all_u, all_sim, design) for c in cands]
    rss0, n0 = channel_rss(real, y_sim)
    weights = np.where(n0 > 0, n0 / np.maximum(rss0, 1e-300), 0.0)
    bic0 = bic(rss0, n0, 0)
    before_all = channel_nrmse(h_real, h_sim)
    # the sensor noise: as given, else estimated from the unmodified residual's
    # differences (white noise has var(diff) = 2 sigma^2; a smooth gap adds little)
    rough = difference_variance(real - y_sim)
    var = np.array([(noise_var or {}).get(j, rough[j]) for j in range(real.shape[2])], float)
    excess = Excess(np.where(var > 0, 1.0 / np.where(var > 0, var, 1.0), 0.0),
                     (var > 0).astype(float))  # fmt: skip
    ex0, ex0_sd = excess(h_real, h_sim)
    # held-out runs whose gap is within the noise cannot show a shrink: there a
    # candidate must only leave them consistent with the noise
    held_gap = not (ex0_sd > 0 and ex0 <= NO_GAP_Z * ex0_sd)
    ex0_cal, _ = excess(real, y_sim)
    fits: list[Fit] = []
    thetas: dict[tuple[str, str], tuple[Candidate, float]] = {}
    scores: dict[tuple[str, str], np.ndarray] = {}
    from ssme_detect.core.progress import track

    # an effect fitted in several shapes (a saturation at the top, the bottom or both
    # ends) is one candidate per channel: its best-fitting shape (gap.effects.SHAPES)
    groups: dict[tuple[str, str], list[Candidate]] = {}
    for c in cands:
        groups.setdefault((c.effect.name, c.channel), []).append(c)
    refused: list[dict[str, str]] = []
    for group in track(list(groups.values()), "which effect: fitting the candidates"):
        c = group[0]
        if c.effect.name == "noise":
            var0 = (noise_var or {}).get(c.index)
            if var0 is None or n0[c.index] == 0:
                continue
            # the variance about each run's mean: a bias or a drift is not noise
            e0 = real[..., c.index] - y_sim[..., c.index]
            centred = e0 - np.nanmean(e0, axis=1, keepdims=True)
            rho = float(np.nansum(centred**2) / (n0[c.index] * var0))
            nn = float(n0[c.index])
            ev = nn * (rho - 1.0 - np.log(rho)) - np.log(nn) if rho > 1.0 else -np.log(nn)
            sigma = float(np.sqrt(max(rho - 1.0, 0.0) * var0))
            b = float(before_all[c.index])
            # extra noise explains an excess variance only if the residual is white
            white = ljung_box_p(real[..., c.index] - y_sim[..., c.index]) >= 0.01
            fits.append(Fit(c.effect.name, c.channel, {c.effect.parameter: sigma}, float(ev),
                            b, b, 1.0, bool(ev >= threshold and white)))  # fmt: skip
            continue
        c, theta, pred = _best_shape(group, (real, u, y_sim), dt, weights, simulate, n_grid)
        rss1, n1 = channel_rss(real, pred)
        ev = bic0 - bic(rss1, n1, 1)
        try:
            h_pred = predict(c, theta, h_u, h_sim, dt, simulate)
        except SSMEDetectError as exc:  # the held-out inputs, so modified, are refused
            why = f"the simulator refused its held-out inputs: {exc}"
            refused.append({"effect": c.effect.name, "channel": c.channel, "why": why})
            continue
        after_all = channel_nrmse(h_real, h_pred)
        on = c.index if c.effect.acts_on == "output" else None
        ex1, left_z = excess.leftover(h_real, h_pred, on)
        ex1_cal, left_z_cal = excess.leftover(real, pred, on)
        struct = leftover_structure([c], (real, pred), (h_real, h_pred), var)
        if c.effect.acts_on == "output":
            before, after = float(before_all[c.index]), float(after_all[c.index])
        else:
            before, after = float(np.nanmean(before_all)), float(np.nanmean(after_all))
        shrink = before / after if after > 0 else np.inf
        left, left_cal = ratio(ex1, ex0), ratio(ex1_cal, ex0_cal)
        quiet = bool(np.isfinite(left_z) and left_z <= leftover_z)
        passes = ev >= threshold and (shrink >= min_shrink if held_gap else quiet)
        allowed = c.effect.allowed_leftover(max_leftover)
        adequate = explains(allowed, (left, left_z), (left_cal, left_z_cal), held_gap,
                             max_leftover, leftover_z, struct)  # fmt: skip
        scores[(c.effect.name, c.channel)] = sample_scores(real, pred, excess.weights)
        thetas[(c.effect.name, c.channel)] = (c, theta)
        fits.append(Fit(c.effect.name, c.channel, {c.effect.parameter: theta}, float(ev),
                        before, after, float(shrink), bool(passes), left, left_z,
                        left_cal, left_z_cal, bool(adequate), struct,
                        clip_levels(c.effect.name, theta, c.ref, c.effect.reference)))  # fmt: skip
    fits.sort(key=lambda f: (not (f.significant and f.adequate), not f.significant, -f.evidence))
    verdict, channel, tied = decide(fits, tie=tie, scores=scores)
    best = fits[0] if fits else None
    c1, t1 = (None, 0.0) if best is None else thetas.get((best.effect, best.channel), (None, 0.0))
    fix: tuple[tuple[Candidate, float], ...] = () if c1 is None else ((c1, t1),)
    if verdict == "ambiguous":
        return Attribution(fits, verdict, None, tied, [*untested, *refused], None, fix, scores, tie)
    found = None
    if pairs and c1 is not None and best is not None and best.significant:
        found = fit_pair((c1, t1, best), cands, cal, held, dt, weights, bic0, simulate,
                      threshold, min_shrink, n_grid, excess, ex0, ex0_cal, var)  # fmt: skip
    pair = None if found is None else found[0]
    if found is not None:
        fix = (*fix, found[1])  # the pair explains more: the correction has both
    if verdict == "unexplained":
        # no single effect explains the gap: a pair may, if its leftover is small (as for
        # single candidates, at the stricter of its two effects' allowed fractions)
        ok = found is not None and c1 is not None and explains(
            min(c.effect.allowed_leftover(max_leftover) for c in (c1, found[1][0])),
            (found[0]["leftover"], found[0]["leftover_z"]),
            (found[0]["leftover_cal"], found[0]["leftover_z_cal"]),
            held_gap, max_leftover, leftover_z, found[0]["structure_z"],
        )  # fmt: skip
        if not ok or best is None:
            return Attribution(
                fits, verdict, None, tied, [*untested, *refused], pair, (), scores, tie
            )
        return Attribution(fits, best.effect, best.channel, [], [*untested, *refused], pair, fix,
                           scores, tie)  # fmt: skip
    return Attribution(fits, verdict, channel, [], [*untested, *refused], pair, fix, scores, tie)
