"""Fitting a candidate's parameter, alone or on top of the best one (a pair).

:func:`fit_theta` minimises the weighted residual sum of squares over the calibration runs
(a grid over the effect's bounds, a bounded Brent refinement around the best point; a
piecewise-constant misfit screened piece by piece, :mod:`~ssme_detect.gap.screen`);
:func:`fit_pair` is the greedy second effect of :mod:`~ssme_detect.gap.attribution`'s notes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ssme_detect.core.errors import SSMEDetectError
from ssme_detect.core.intake import hold_gaps
from ssme_detect.gap.candidate import (
    Candidate,
    Simulator,
    effect_scale,
    predict,
    with_input_effects,
)
from ssme_detect.gap.evidence import Excess, bic, channel_rss, leftover_structure, ratio
from ssme_detect.gap.screen import CONFIRM, screen_pieces
from ssme_detect.gap.verdict import Fit
from ssme_detect.gap.where import channel_nrmse

__all__ = ["fit_pair", "fit_theta", "weighted_misfit"]


def weighted_misfit(real: np.ndarray, pred: np.ndarray, weights: np.ndarray) -> float:
    """The fit's criterion: each channel's residual sum of squares times its weight (the
    inverse of the unmodified residual's mean square), summed; +inf for a candidate far
    off its data."""
    rss, _ = channel_rss(real, pred)
    with np.errstate(over="ignore"):
        return float(np.sum(rss * weights))


def fit_theta(
    c: Candidate,
    real: np.ndarray,
    u: np.ndarray,
    y_sim: np.ndarray,
    dt: float,
    weights: np.ndarray,
    simulate: Simulator | None,
    n_grid: int,
    fixed: Sequence[tuple[Candidate, float]] = (),
) -> float:
    lo, hi = c.effect.bounds(effect_scale(c, u, y_sim), dt)
    n_grid = max(n_grid, c.effect.min_grid)

    def run(theta: float) -> np.ndarray | None:
        try:
            return predict(c, theta, u, y_sim, dt, simulate, fixed)
        except SSMEDetectError:  # the simulator refuses these inputs (a valve past its
            return None  # stops): no fit there, the worst

    def misfit(pred: np.ndarray | None) -> float:
        return math.inf if pred is None else weighted_misfit(real, pred, weights)

    def cost(theta: float) -> float:
        return misfit(run(theta))

    grid = np.geomspace(lo, hi, n_grid) if c.effect.log_grid else np.linspace(lo, hi, n_grid)
    preds = [run(float(t)) for t in grid]
    costs = [misfit(p) for p in preds]
    k = int(np.argmin(costs))
    if not math.isfinite(costs[k]):
        return float(c.effect.null)  # the simulator refused every grid point
    ran = [p for p in preds if p is not None]
    if (
        c.effect.pieces is not None
        and c.effect.acts_on == "input"
        and simulate is not None
        and len(ran) == len(preds)
    ):
        # the misfit is piecewise constant: screen every piece, run the best few
        x = np.stack([hold_gaps(v) for v in with_input_effects(fixed, u, dt)[..., c.index]])
        found = c.effect.pieces(x, lo, hi)
        if found is not None:  # else too many to enumerate: the grid and refinement
            thetas, outs = found
            base = predict(c, c.effect.null, u, y_sim, dt, simulate, fixed)
            one = replace(c, index=0)  # the candidate on x alone
            steps = np.stack(
                [with_input_effects([(one, float(t))], x[..., None], dt)[..., 0] for t in grid]
            )
            best = screen_pieces(thetas, outs - x, real - base, weights, steps - x,
                                 np.stack(ran) - base, dt, CONFIRM)  # fmt: skip
            tried = [(costs[k], float(grid[k])), *((cost(float(t)), float(t)) for t in best)]
            return min(tried)[1]
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, n_grid - 1)]
    if b <= a:
        return float(grid[k])
    res = minimize_scalar(cost, bounds=(float(a), float(b)), method="bounded",
                          options={"xatol": 1e-6 * max(abs(hi - lo), 1e-12)})  # fmt: skip
    return float(res.x) if res.fun <= costs[k] else float(grid[k])


def fit_pair(
    best: tuple[Candidate, float, Fit],
    cands: Sequence[Candidate],
    cal: tuple[np.ndarray, np.ndarray, np.ndarray],
    held: tuple[np.ndarray, np.ndarray, np.ndarray],
    dt: float,
    weights: np.ndarray,
    bic0: float,
    simulate: Simulator | None,
    threshold: float,
    min_shrink: float,
    n_grid: int,
    excess: Excess,
    ex0: float,
    ex0_cal: float,
    var: np.ndarray,
) -> tuple[dict[str, Any], tuple[Candidate, float]] | None:
    """The greedy second effect on top of the best one, if it earns its parameter; with
    the held-out leftover of the pair (as for single candidates)."""
    c1, t1, f1 = best
    real, u, y_sim = cal
    h_real, h_u, h_sim = held
    single = float(np.nanmean(channel_nrmse(h_real, predict(c1, t1, h_u, h_sim, dt, simulate))))
    out: dict[str, Any] | None = None
    second: tuple[Candidate, float] | None = None
    from ssme_detect.core.progress import track

    for c2 in track(cands, "which effect: a second effect on top of the best", total=len(cands)):
        if c2.effect.name == "noise" or (c2.effect.name, c2.channel) == (
            c1.effect.name,
            c1.channel,
        ):
            continue
        t2 = fit_theta(c2, real, u, y_sim, dt, weights, simulate, n_grid, [(c1, t1)])
        try:
            rss, n = channel_rss(real, predict(c2, t2, u, y_sim, dt, simulate, [(c1, t1)]))
            ev = bic0 - bic(rss, n, 2)
            if ev - f1.evidence < threshold:
                continue
            h_pred = predict(c2, t2, h_u, h_sim, dt, simulate, [(c1, t1)])
        except SSMEDetectError:  # the simulator refuses the pair's inputs: no pair there
            continue
        after = float(np.nanmean(channel_nrmse(h_real, h_pred)))
        if not (np.isfinite(after) and after > 0) or single / after < min_shrink:
            continue
        if out is not None and ev <= out["evidence"]:
            continue
        out = {
            "effects": [
                {
                    "effect": c1.effect.name,
                    "channel": c1.channel,
                    "params": {c1.effect.parameter: t1},
                },
                {
                    "effect": c2.effect.name,
                    "channel": c2.channel,
                    "params": {c2.effect.parameter: t2},
                },
            ],
            "evidence": float(ev),
            "gain_over_single": float(ev - f1.evidence),
            "heldout_nrmse_single": single,
            "heldout_nrmse_pair": after,
        }
        pred = predict(c2, t2, u, y_sim, dt, simulate, [(c1, t1)])
        ex, out["leftover_z"] = excess.leftover(h_real, h_pred)
        ex_cal, out["leftover_z_cal"] = excess.leftover(real, pred)
        out["leftover"], out["leftover_cal"] = ratio(ex, ex0), ratio(ex_cal, ex0_cal)
        out["structure_z"] = leftover_structure([c1, c2], (real, pred), (h_real, h_pred), var)
        second = (c2, t2)
    return None if out is None or second is None else (out, second)
