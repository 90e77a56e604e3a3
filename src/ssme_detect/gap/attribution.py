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

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.intake import hold_gaps
from ssme_detect.gap.effects import EFFECTS, Effect
from ssme_detect.gap.screen import CONFIRM, screen_pieces
from ssme_detect.gap.structure import structure_z
from ssme_detect.gap.where import channel_nrmse

#: A held-out gap within this many noise standard deviations of zero is no gap.
NO_GAP_Z = 3.0

__all__ = [
    "Attribution",
    "Candidate",
    "Fit",
    "attribute",
    "candidates",
    "decide",
    "ljung_box_p",
    "vuong_z",
]

#: A re-runnable simulator: inputs ``(R, N, m)`` -> outputs ``(R, N, p)``.
Simulator = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Candidate:
    """An effect on one channel (an output for sensor effects, an input otherwise)."""

    effect: Effect
    channel: str
    index: int
    ref: float = 0.0  # the calibration runs' statistic the effect is defined against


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
    leftover: float = float("nan")
    leftover_z: float = float("nan")
    leftover_cal: float = float("nan")
    leftover_z_cal: float = float("nan")
    adequate: bool = True
    structure_z: float = float("nan")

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
    correction: tuple[tuple[Candidate, float], ...] = field(default=(), repr=False)
    scores: dict[tuple[str, str], np.ndarray] = field(default_factory=dict, repr=False)
    tie: float = 2.0

    def without(self, effect: str) -> tuple[str, str | None, list[dict[str, str]]]:
        """The decision had ``effect`` not been in the library (leave-one-effect-out:
        the other candidates' fits do not depend on the library)."""
        rest = [f for f in self.ranking if f.effect != effect]
        return decide(rest, tie=self.tie, scores=self.scores)

    def corrected(
        self, u: np.ndarray, y_sim: np.ndarray, dt: float, simulate: Simulator | None = None
    ) -> np.ndarray:
        """The simulator's outputs with the answer's effects added (the verdict's and its
        pair's, or the best tied candidate's; unchanged when the answer is
        "unexplained")."""
        if not self.correction:
            return np.asarray(y_sim, dtype=np.float64).copy()
        *fixed, (c, theta) = self.correction
        return _predict(c, theta, u, y_sim, dt, simulate, fixed)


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
            raise ConfigError(
                f"exclude must name effects among {sorted(EFFECTS)}; got {describe(name)}"
            )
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


def _apply(e: Effect, x: np.ndarray, theta: float, dt: float, ref: float = 0.0) -> np.ndarray:
    """The effect on a channel with gaps: the recursion runs through them on held values,
    and the gaps stay gaps (a dropout must not spread through a filter)."""
    if e.apply is None:
        raise ConfigError(f"effect {e.name!r} does not act on a signal (it needs the engine)")
    gap = ~np.isfinite(x)
    if not gap.any():
        return e.apply(x, theta, dt, ref)
    if gap.all():
        return x.copy()
    out = e.apply(hold_gaps(x), theta, dt, ref)
    out[gap] = np.nan
    return out


def _inputs(steps: Sequence[tuple[Candidate, float]], u: np.ndarray, dt: float) -> np.ndarray:
    """The inputs ``(R, N, m)`` with the input effects among ``steps`` applied, in order."""
    uu = u.copy()
    for k, t in steps:
        if k.effect.acts_on == "input":
            for i in range(uu.shape[0]):
                uu[i, :, k.index] = _apply(k.effect, uu[i, :, k.index], t, dt, k.ref)
    return uu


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
        out = run(_inputs(inputs, u, dt))
    else:
        out = y_sim.copy()
    for k, t in steps:
        if k.effect.acts_on == "output" and k.effect.apply is not None:
            for i in range(out.shape[0]):
                out[i, :, k.index] = _apply(k.effect, out[i, :, k.index], t, dt, k.ref)
    return out


def _ratio(a: float, b: float) -> float:
    return float(a / b) if b > 0 else float("nan")


def _with_reference(
    c: Candidate, u: np.ndarray, y_sim: np.ndarray, design: Mapping[str, float]
) -> Candidate:
    """``c`` with its reference: the simulator's design value of an input where it has
    one (``"mean"`` effects), else the statistic over the runs' inputs or simulated
    outputs (see the effects)."""
    kind = c.effect.reference
    if kind is None:
        return c
    if kind == "mean" and c.channel in design:
        return replace(c, ref=float(design[c.channel]))
    x = y_sim[..., c.index] if c.effect.acts_on == "output" else u[..., c.index]
    ref = float(np.nanmax(x)) if kind == "max" else float(np.nanmean(x))
    return replace(c, ref=ref)


def ljung_box_p(e: np.ndarray, lags: int = 25) -> float:
    """Ljung-Box p-value at ``lags`` of the residuals ``e`` ``(R, N)``, each run's
    valid samples about its mean, the runs joined (statsmodels)."""
    from statsmodels.stats.diagnostic import acorr_ljungbox

    series = np.concatenate([x[np.isfinite(x)] - np.nanmean(x) for x in e])
    return float(acorr_ljungbox(series, lags=[lags], return_df=True)["lb_pvalue"].iloc[0])


def _rss(real: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = real - pred
    ok = np.isfinite(e)
    return np.where(ok, e * e, 0.0).sum(axis=(0, 1)), ok.sum(axis=(0, 1))


@dataclass(frozen=True)
class _Excess:
    """The gap's excess over the sensor noise, summed over the outputs: channel
    :math:`j`'s mean square residual in units of its noise variance, less 1 (a channel
    without one counts for nothing: weight and floor 0)."""

    weights: np.ndarray
    floor: np.ndarray

    def __call__(self, real: np.ndarray, pred: np.ndarray) -> tuple[float, float]:
        """The excess, and its standard deviation were the residual sensor noise alone."""
        rss, n = _rss(real, pred)
        use = n > 0
        mse = np.where(use, rss / np.maximum(n, 1), 0.0)
        excess = float(np.sum((self.weights * mse - self.floor)[use]))
        sd = float(np.sqrt(np.sum((2.0 * self.floor / np.maximum(n, 1))[use])))
        return excess, sd

    def leftover(
        self, real: np.ndarray, pred: np.ndarray, channel: int | None = None
    ) -> tuple[float, float]:
        """The excess, and it in standard deviations of its noise-only value (a channel
        without a noise level counts for nothing in either); the latter NaN when no
        channel has one, or ``channel`` (the output a sensor effect acts on) has none."""
        ex, sd = self(real, pred)
        if sd <= 0 or (channel is not None and self.floor[channel] == 0):
            return ex, float("nan")
        return ex, ex / sd


def _difference_variance(e: np.ndarray) -> np.ndarray:
    """Each channel's noise variance estimated as half the mean square first difference
    of ``e`` ``(R, N, p)`` (NaN-aware; 0 where there is none)."""
    d = np.diff(e, axis=1)
    ok = np.isfinite(d)
    n = ok.sum(axis=(0, 1))
    ss = np.where(ok, d, 0.0) ** 2
    return np.where(n > 0, ss.sum(axis=(0, 1)) / (2.0 * np.maximum(n, 1)), 0.0)


def _explains(
    allowed: float,
    left: tuple[float, float],
    left_cal: tuple[float, float],
    held_gap: bool,
    max_leftover: float,
    z_max: float,
    structure: float = float("nan"),
) -> bool:
    """Whether a fit leaving ``left`` = (fraction, z) of the held-out gap and ``left_cal``
    of the calibration runs' explains the gap, for an ``allowed`` fraction (see the module
    notes): 0, an exact form, must leave the runs within the noise, and its leftover
    white (``structure``, :func:`~ssme_detect.gap.structure.structure_z`, at most
    ``z_max`` where known); where the noise is unknown (z NaN) it is judged by
    ``max_leftover`` like the others."""

    def quiet(z: float) -> bool:
        return bool(np.isfinite(z) and z <= z_max)

    if allowed == 0.0:
        if np.isfinite(left[1]) and np.isfinite(left_cal[1]):
            white = not np.isfinite(structure) or structure <= z_max
            within = (quiet(left[1]) and quiet(left_cal[1])) if held_gap else quiet(left_cal[1])
            return within and white
        allowed = max_leftover
    return (left[0] <= allowed or quiet(left[1])) if held_gap else left_cal[0] <= allowed


def _structure(
    cs: Sequence[Candidate],
    cal: tuple[np.ndarray, np.ndarray],
    held: tuple[np.ndarray, np.ndarray],
    var: np.ndarray,
) -> float:
    """The strongest structure left on the output channels the sensor effects among
    ``cs`` act on, calibration and held-out runs together (``(real, prediction)`` each);
    NaN where none of ``cs`` is a sensor effect."""
    zs = [
        structure_z(np.concatenate([cal[0] - cal[1], held[0] - held[1]])[..., c.index],
                    float(var[c.index]))
        for c in cs
        if c.effect.acts_on == "output"
    ]  # fmt: skip
    finite = [z for z in zs if np.isfinite(z)]
    return max(finite) if finite else float("nan")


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
    n_grid = max(n_grid, c.effect.min_grid)

    def run(theta: float) -> np.ndarray:
        return _predict(c, theta, u, y_sim, dt, simulate, fixed)

    def misfit(pred: np.ndarray) -> float:
        rss, _ = _rss(real, pred)
        return float(np.sum(rss * weights))

    def cost(theta: float) -> float:
        return misfit(run(theta))

    grid = np.geomspace(lo, hi, n_grid) if c.effect.log_grid else np.linspace(lo, hi, n_grid)
    preds = [run(float(t)) for t in grid]
    costs = [misfit(p) for p in preds]
    k = int(np.argmin(costs))
    if c.effect.pieces is not None and c.effect.acts_on == "input" and simulate is not None:
        # the misfit is piecewise constant: screen every piece, run the best few
        x = np.stack([hold_gaps(v) for v in _inputs(fixed, u, dt)[..., c.index]])
        found = c.effect.pieces(x, lo, hi)
        if found is not None:  # else too many to enumerate: the grid and refinement
            thetas, outs = found
            base = run(c.effect.null)
            one = replace(c, index=0)  # the candidate on x alone
            steps = np.stack([_inputs([(one, float(t))], x[..., None], dt)[..., 0] for t in grid])
            best = screen_pieces(thetas, outs - x, real - base, weights, steps - x,
                                 np.stack(preds) - base, dt, CONFIRM)  # fmt: skip
            tried = [(costs[k], float(grid[k])), *((cost(float(t)), float(t)) for t in best)]
            return min(tried)[1]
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
    excess: _Excess,
    ex0: float,
    ex0_cal: float,
    var: np.ndarray,
) -> tuple[dict[str, Any], tuple[Candidate, float]] | None:
    """The greedy second effect on top of the best one, if it earns its parameter; with
    the held-out leftover of the pair (as for single candidates)."""
    c1, t1, f1 = best
    real, u, y_sim = cal
    h_real, h_u, h_sim = held
    single = float(np.nanmean(channel_nrmse(h_real, _predict(c1, t1, h_u, h_sim, dt, simulate))))
    out: dict[str, Any] | None = None
    second: tuple[Candidate, float] | None = None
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
        h_pred = _predict(c2, t2, h_u, h_sim, dt, simulate, [(c1, t1)])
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
        pred = _predict(c2, t2, u, y_sim, dt, simulate, [(c1, t1)])
        ex, out["leftover_z"] = excess.leftover(h_real, h_pred)
        ex_cal, out["leftover_z_cal"] = excess.leftover(real, pred)
        out["leftover"], out["leftover_cal"] = _ratio(ex, ex0), _ratio(ex_cal, ex0_cal)
        out["structure_z"] = _structure([c1, c2], (real, pred), (h_real, h_pred), var)
        second = (c2, t2)
    return None if out is None or second is None else (out, second)


def _sample_scores(real: np.ndarray, pred: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Each calibration sample's weighted squared residual summed over the outputs, the
    runs joined (NaN where a channel is missing)."""
    e2 = (real - pred) ** 2 * weights
    return np.asarray(e2.sum(axis=2).reshape(-1))


def vuong_z(a: np.ndarray, b: np.ndarray, lags: int = 25) -> float:
    r"""Vuong's (1989) statistic for two non-nested fits with one parameter each:
    :math:`z = \sqrt n\,\bar d / \hat\omega` with :math:`d_k` the difference of the
    samples' weighted squared residuals and :math:`\hat\omega^2` its Newey-West
    long-run variance (Bartlett weights, ``lags`` lags: the residuals are
    autocorrelated where a fit is wrong); positive when ``a`` fits worse."""
    d = a - b
    d = d[np.isfinite(d)]
    n = d.size
    if n < 2:
        return float("nan")
    dc = d - d.mean()
    lrv = float(dc @ dc) / n
    for k in range(1, min(lags, n - 1) + 1):
        lrv += 2.0 * (1.0 - k / (lags + 1.0)) * float(dc[k:] @ dc[:-k]) / n
    if lrv <= 0:
        return float(np.copysign(np.inf, d.mean())) if d.mean() != 0 else 0.0
    return float(np.sqrt(n) * d.mean() / np.sqrt(lrv))


def decide(
    fits: Sequence[Fit],
    *,
    tie: float = 2.0,
    scores: Mapping[tuple[str, str], np.ndarray] | None = None,
    z_tie: float = 1.96,
) -> tuple[str, str | None, list[dict[str, str]]]:
    """Verdict, its channel, and the tied candidates, from fitted candidates: the best
    one that is significant and explains the gap (``adequate``), ``"unexplained"`` when
    none is, ``"ambiguous"`` when another such one is not told from the best: its
    evidence within ``tie``, or (given the samples' ``scores``) Vuong's test not
    rejecting equal fit at 5 %
    (:func:`vuong_z` within ``z_tie``). See the module notes."""
    sig = sorted((f for f in fits if f.significant and f.adequate), key=lambda f: -f.evidence)
    if not sig:
        return "unexplained", None, []
    best = sig[0]

    def same(f: Fit) -> bool:
        if best.evidence - f.evidence <= tie:
            return True
        if scores is None:
            return False
        a, b = scores.get((f.effect, f.channel)), scores.get((best.effect, best.channel))
        return a is not None and b is not None and abs(vuong_z(a, b)) < z_tie

    tied = [f for f in sig[1:] if same(f)]
    if tied:
        return (
            "ambiguous",
            None,
            [{"effect": f.effect, "channel": f.channel} for f in [best, *tied]],
        )
    return best.effect, best.channel, []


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
    cands = [_with_reference(c, all_u, all_sim, design) for c in cands]
    rss0, n0 = _rss(real, y_sim)
    weights = np.where(n0 > 0, n0 / np.maximum(rss0, 1e-300), 0.0)
    bic0 = _bic(rss0, n0, 0)
    before_all = channel_nrmse(h_real, h_sim)
    # the sensor noise: as given, else estimated from the unmodified residual's
    # differences (white noise has var(diff) = 2 sigma^2; a smooth gap adds little)
    rough = _difference_variance(real - y_sim)
    var = np.array([(noise_var or {}).get(j, rough[j]) for j in range(real.shape[2])], float)
    excess = _Excess(np.where(var > 0, 1.0 / np.where(var > 0, var, 1.0), 0.0),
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

    for c in track(cands, "which effect: fitting the candidates", total=len(cands)):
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
        theta = _fit_theta(c, real, u, y_sim, dt, weights, simulate, n_grid)
        pred = _predict(c, theta, u, y_sim, dt, simulate)
        rss1, n1 = _rss(real, pred)
        ev = bic0 - _bic(rss1, n1, 1)
        h_pred = _predict(c, theta, h_u, h_sim, dt, simulate)
        after_all = channel_nrmse(h_real, h_pred)
        on = c.index if c.effect.acts_on == "output" else None
        ex1, left_z = excess.leftover(h_real, h_pred, on)
        ex1_cal, left_z_cal = excess.leftover(real, pred, on)
        struct = _structure([c], (real, pred), (h_real, h_pred), var)
        if c.effect.acts_on == "output":
            before, after = float(before_all[c.index]), float(after_all[c.index])
        else:
            before, after = float(np.nanmean(before_all)), float(np.nanmean(after_all))
        shrink = before / after if after > 0 else np.inf
        left, left_cal = _ratio(ex1, ex0), _ratio(ex1_cal, ex0_cal)
        quiet = bool(np.isfinite(left_z) and left_z <= leftover_z)
        passes = ev >= threshold and (shrink >= min_shrink if held_gap else quiet)
        allowed = c.effect.allowed_leftover(max_leftover)
        adequate = _explains(allowed, (left, left_z), (left_cal, left_z_cal), held_gap,
                             max_leftover, leftover_z, struct)  # fmt: skip
        scores[(c.effect.name, c.channel)] = _sample_scores(real, pred, excess.weights)
        thetas[(c.effect.name, c.channel)] = (c, theta)
        fits.append(Fit(c.effect.name, c.channel, {c.effect.parameter: theta}, float(ev),
                        before, after, float(shrink), bool(passes), left, left_z,
                        left_cal, left_z_cal, bool(adequate), struct))  # fmt: skip
    fits.sort(key=lambda f: (not (f.significant and f.adequate), not f.significant, -f.evidence))
    verdict, channel, tied = decide(fits, tie=tie, scores=scores)
    best = fits[0] if fits else None
    c1, t1 = (None, 0.0) if best is None else thetas.get((best.effect, best.channel), (None, 0.0))
    fix: tuple[tuple[Candidate, float], ...] = () if c1 is None else ((c1, t1),)
    if verdict == "ambiguous":
        return Attribution(fits, verdict, None, tied, list(untested), None, fix, scores, tie)
    found = None
    if pairs and c1 is not None and best is not None and best.significant:
        found = _pair((c1, t1, best), cands, cal, held, dt, weights, bic0, simulate,
                      threshold, min_shrink, n_grid, excess, ex0, ex0_cal, var)  # fmt: skip
    pair = None if found is None else found[0]
    if found is not None:
        fix = (*fix, found[1])  # the pair explains more: the correction has both
    if verdict == "unexplained":
        # no single effect explains the gap: a pair may, if its leftover is small (as for
        # single candidates, at the stricter of its two effects' allowed fractions)
        ok = found is not None and c1 is not None and _explains(
            min(c.effect.allowed_leftover(max_leftover) for c in (c1, found[1][0])),
            (found[0]["leftover"], found[0]["leftover_z"]),
            (found[0]["leftover_cal"], found[0]["leftover_z_cal"]),
            held_gap, max_leftover, leftover_z, found[0]["structure_z"],
        )  # fmt: skip
        if not ok or best is None:
            return Attribution(fits, verdict, None, tied, list(untested), pair, (), scores, tie)
        return Attribution(fits, best.effect, best.channel, [], list(untested), pair, fix,
                           scores, tie)  # fmt: skip
    return Attribution(fits, verdict, channel, [], list(untested), pair, fix, scores, tie)
