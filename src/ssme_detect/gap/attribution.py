r"""Which effect: fit every candidate on calibration runs, rank them, and decide.

For a candidate (an effect of :mod:`~ssme_detect.gap.effects` on one channel) the
parameter :math:`\hat\theta` minimises the residual sum of squares over the calibration
runs, each output channel weighted by the inverse variance of its unmodified residual
(a grid over the effect's bounds, then a bounded Brent refinement around the best
point). With :math:`n_j` valid samples and :math:`\mathrm{RSS}_j` on channel :math:`j`,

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
The verdict is the best significant candidate, ``"unexplained"`` when there is none, and
``"ambiguous"`` when another significant candidate's evidence is within ``tie`` of the
best (listed in ``tied``). The ranking lists the significant candidates first, each
group by decreasing evidence. Effects on inputs need a simulator that can be re-run; with
paired files only they are reported as untested.

A greedy search then covers pairs: with the verdict's effect at its fitted parameter,
every other candidate is fitted on top of it; the best pair is reported (``pair``) when
its evidence beats the single effect's by ``threshold`` more (the second parameter must
earn its :math:`\ln n`) and it shrinks the held-out gap by ``min_shrink`` more.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import ConfigError
from .effects import EFFECTS, Effect
from .intake import hold_gaps
from .where import channel_nrmse

__all__ = ["Attribution", "Candidate", "Fit", "attribute", "candidates"]

#: A re-runnable simulator: inputs ``(R, N, m)`` -> outputs ``(R, N, p)``.
Simulator = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Candidate:
    """An effect on one channel (an output for sensor effects, an input otherwise)."""

    effect: Effect
    channel: str
    index: int


@dataclass(frozen=True)
class Fit:
    """One fitted candidate."""

    effect: str
    channel: str
    params: dict[str, float]
    evidence: float
    heldout_nrmse_before: float
    heldout_nrmse_after: float
    shrink_ratio: float
    significant: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain form (the ``ranking`` entries of ``ssme-detect gap``)."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class Attribution:
    """The ranking, the verdict, and what could not be tested."""

    ranking: list[Fit]
    verdict: str
    verdict_channel: str | None
    tied: list[dict[str, str]]
    untested: list[dict[str, str]] = field(default_factory=list)
    pair: dict[str, Any] | None = None


def candidates(
    inputs: Sequence[str],
    outputs: Sequence[str],
    *,
    resimulate: bool,
    engine: bool = False,
    exclude: Sequence[str] = (),
) -> tuple[list[Candidate], list[dict[str, str]]]:
    """Every candidate that can be tested, and those that cannot (with the reason)."""
    for name in exclude:
        if name not in EFFECTS:
            raise ConfigError(f"exclude must name effects among {sorted(EFFECTS)}; got {name!r}")
    todo: list[Candidate] = []
    untested: list[dict[str, str]] = []
    for e in EFFECTS.values():
        if e.name in exclude:
            continue
        if e.acts_on == "output":
            todo += [Candidate(e, ch, j) for j, ch in enumerate(outputs)]
        elif e.acts_on == "input":
            if resimulate:
                todo += [Candidate(e, ch, j) for j, ch in enumerate(inputs)]
            else:
                untested.append(
                    {"effect": e.name, "why": "acts on the inputs: needs a model to re-run"}
                )
        elif engine:
            todo.append(Candidate(e, "engine", -1))
        else:
            untested.append(
                {"effect": e.name, "why": "acts on the process: needs the engine model"}
            )
    return todo, untested


def _apply(e: Effect, x: np.ndarray, theta: float, dt: float) -> np.ndarray:
    """The effect on a channel with gaps: the recursion runs through them on held values,
    and the gaps stay gaps (a dropout must not spread through a filter)."""
    if e.apply is None:
        raise ConfigError(f"effect {e.name!r} does not act on a signal (it needs the engine)")
    gap = ~np.isfinite(x)
    if not gap.any():
        return e.apply(x, theta, dt)
    if gap.all():
        return x.copy()
    out = e.apply(hold_gaps(x), theta, dt)
    out[gap] = np.nan
    return out


def _predict(
    c: Candidate,
    theta: float,
    u: np.ndarray,
    y_sim: np.ndarray,
    dt: float,
    simulate: Simulator | None,
    fixed: Sequence[tuple[Candidate, float]] = (),
) -> np.ndarray:
    """The simulator's prediction with ``c`` at ``theta`` on top of the ``fixed`` effects:
    input effects act first (then the simulator runs once), output effects after, in
    order."""
    steps = [*fixed, (c, theta)]
    inputs = [(k, t) for k, t in steps if k.effect.acts_on == "input"]
    process = [(k, t) for k, t in steps if k.effect.acts_on == "engine"]
    if inputs or process:
        if simulate is None:
            names = sorted({k.effect.name for k, _ in [*inputs, *process]})
            raise ConfigError(
                f"effects {names} act on the inputs or the engine: they need a simulator "
                "to re-run; got None"
            )
        run = simulate
        for k, t in process:
            run = run.with_effect(k.effect.name, t)  # type: ignore[attr-defined]
        uu = u.copy()
        for k, t in inputs:
            for i in range(uu.shape[0]):
                uu[i, :, k.index] = _apply(k.effect, uu[i, :, k.index], t, dt)
        out = run(uu)
    else:
        out = y_sim.copy()
    for k, t in steps:
        if k.effect.acts_on == "output" and k.effect.apply is not None:
            for i in range(out.shape[0]):
                out[i, :, k.index] = _apply(k.effect, out[i, :, k.index], t, dt)
    return out


def _ljung_box_p(e: np.ndarray, lags: int = 25) -> float:
    from statsmodels.stats.diagnostic import acorr_ljungbox

    series = np.concatenate([x[np.isfinite(x)] - np.nanmean(x) for x in e])
    return float(acorr_ljungbox(series, lags=[lags], return_df=True)["lb_pvalue"].iloc[0])


def _rss(real: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = real - pred
    ok = np.isfinite(e)
    return np.where(ok, e * e, 0.0).sum(axis=(0, 1)), ok.sum(axis=(0, 1))


def _bic(rss: np.ndarray, n: np.ndarray, k: int) -> float:
    use = n > 0
    return float(
        np.sum(n[use] * np.log(np.maximum(rss[use], 1e-300) / n[use])) + k * np.log(n.sum())
    )


def _scale(c: Candidate, u: np.ndarray, y_sim: np.ndarray) -> float:
    if c.effect.acts_on == "engine":
        return 1.0  # bounds in physical units
    x = y_sim[..., c.index] if c.effect.acts_on == "output" else u[..., c.index]
    if c.effect.acts_on == "output":
        return float(np.nanstd(x)) or 1.0
    return float(np.nanmax(x) - np.nanmin(x)) or 1.0


def _fit_theta(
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
    lo, hi = c.effect.bounds(_scale(c, u, y_sim), dt)

    def cost(theta: float) -> float:
        rss, _ = _rss(real, _predict(c, theta, u, y_sim, dt, simulate, fixed))
        return float(np.sum(rss * weights))

    grid = np.linspace(lo, hi, n_grid)
    costs = [cost(float(t)) for t in grid]
    k = int(np.argmin(costs))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, n_grid - 1)]
    if b <= a:
        return float(grid[k])
    res = minimize_scalar(cost, bounds=(float(a), float(b)), method="bounded",
                          options={"xatol": 1e-6 * max(abs(hi - lo), 1e-12)})  # fmt: skip
    return float(res.x) if res.fun <= costs[k] else float(grid[k])


def _pair(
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
) -> dict[str, Any] | None:
    """The greedy second effect on top of the best one, if it earns its parameter."""
    c1, t1, f1 = best
    real, u, y_sim = cal
    h_real, h_u, h_sim = held
    single = float(np.nanmean(channel_nrmse(h_real, _predict(c1, t1, h_u, h_sim, dt, simulate))))
    out: dict[str, Any] | None = None
    for c2 in cands:
        if c2.effect.name == "noise" or (c2.effect.name, c2.channel) == (
            c1.effect.name,
            c1.channel,
        ):
            continue
        t2 = _fit_theta(c2, real, u, y_sim, dt, weights, simulate, n_grid, [(c1, t1)])
        rss, n = _rss(real, _predict(c2, t2, u, y_sim, dt, simulate, [(c1, t1)]))
        ev = bic0 - _bic(rss, n, 2)
        if ev - f1.evidence < threshold:
            continue
        after = float(
            np.nanmean(
                channel_nrmse(h_real, _predict(c2, t2, h_u, h_sim, dt, simulate, [(c1, t1)]))
            )
        )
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
    return out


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
    rss0, n0 = _rss(real, y_sim)
    weights = np.where(n0 > 0, n0 / np.maximum(rss0, 1e-300), 0.0)
    bic0 = _bic(rss0, n0, 0)
    before_all = channel_nrmse(h_real, h_sim)
    fits: list[Fit] = []
    thetas: dict[tuple[str, str], tuple[Candidate, float]] = {}
    for c in cands:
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
            white = _ljung_box_p(real[..., c.index] - y_sim[..., c.index]) >= 0.01
            fits.append(Fit(c.effect.name, c.channel, {c.effect.parameter: sigma}, float(ev),
                            b, b, 1.0, bool(ev >= threshold and white)))  # fmt: skip
            continue
        theta = _fit_theta(c, real, u, y_sim, dt, weights, simulate, n_grid)
        rss1, n1 = _rss(real, _predict(c, theta, u, y_sim, dt, simulate))
        ev = bic0 - _bic(rss1, n1, 1)
        after_all = channel_nrmse(h_real, _predict(c, theta, h_u, h_sim, dt, simulate))
        if c.effect.acts_on == "output":
            before, after = float(before_all[c.index]), float(after_all[c.index])
        else:
            before, after = float(np.nanmean(before_all)), float(np.nanmean(after_all))
        shrink = before / after if after > 0 else np.inf
        passes = ev >= threshold and shrink >= min_shrink
        thetas[(c.effect.name, c.channel)] = (c, theta)
        fits.append(Fit(c.effect.name, c.channel, {c.effect.parameter: theta}, float(ev),
                        before, after, float(shrink), bool(passes)))  # fmt: skip
    fits.sort(key=lambda f: (not f.significant, -f.evidence))
    sig = [f for f in fits if f.significant]
    if not sig:
        return Attribution(fits, "unexplained", None, [], list(untested))
    best = sig[0]
    tied = [f for f in sig[1:] if best.evidence - f.evidence <= tie]
    if tied:
        names = [{"effect": f.effect, "channel": f.channel} for f in [best, *tied]]
        return Attribution(fits, "ambiguous", None, names, list(untested))
    c1, t1 = thetas.get((best.effect, best.channel), (None, 0.0))
    pair = None
    if pairs and c1 is not None:
        pair = _pair((c1, t1, best), cands, cal, held, dt, weights, bic0, simulate,
                     threshold, min_shrink, n_grid)  # fmt: skip
    return Attribution(fits, best.effect, best.channel, [], list(untested), pair)
