"""Candidate effects on a channel, and the simulator's prediction with them added.

A candidate is an effect of :mod:`~ssme_detect.gap.effects` on one channel (an output for
sensor effects, an input otherwise, the engine for process effects); :func:`predict` gives
the simulator's outputs with candidates at their parameters: input effects act first (then
the simulator runs once), output effects after, in order. Used by the fitting
(:mod:`~ssme_detect.gap.fitting`) and by the answer's correction
(:meth:`~ssme_detect.gap.verdict.Attribution.corrected`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.intake import hold_gaps
from ssme_detect.gap.effects import EFFECTS, Effect, shapes

__all__ = [
    "Candidate",
    "Simulator",
    "apply_effect",
    "candidates",
    "effect_scale",
    "predict",
    "with_input_effects",
    "with_reference",
]

#: A re-runnable simulator: inputs ``(R, N, m)`` -> outputs ``(R, N, p)``.
Simulator = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Candidate:
    """An effect on one channel (an output for sensor effects, an input otherwise; for a
    feedback effect the input ``index``, fed by the output ``source``)."""

    effect: Effect
    channel: str
    index: int
    ref: float | tuple[float, float] = 0.0  # the runs' statistic the effect is defined by
    source: int = -1


def candidates(
    inputs: Sequence[str],
    outputs: Sequence[str],
    *,
    resimulate: bool,
    engine: bool = False,
    exclude: Sequence[str] = (),
    feedback: bool = False,
) -> tuple[list[Candidate], list[dict[str, str]]]:
    """Every candidate that can be tested, and those that cannot (with the reason);
    ``feedback``: the simulator runs feedback effects (it gives its state-space form).
    ``exclude`` names effects, or one shape of one as ``"NAME:SHAPE"``
    (``"saturation:both"``, ``"valve-characteristic:cubic"``)."""
    for name in exclude:
        base, _, shape = name.partition(":")
        if base not in EFFECTS or (shape and shape not in {v.shape for v in shapes(EFFECTS[base])}):
            known = [f"{e.name}:{v.shape}" for e in EFFECTS.values() for v in shapes(e) if v.shape]
            raise ConfigError(
                f"exclude must name effects among {sorted(EFFECTS)}, or one shape of one "
                f"among {known}; got {describe(name)}"
            )

    def kept(e: Effect) -> list[Effect]:
        return [v for v in shapes(e) if f"{v.name}:{v.shape}" not in exclude]

    todo: list[Candidate] = []
    untested: list[dict[str, str]] = []
    for e in EFFECTS.values():
        if e.name in exclude:
            continue
        if e.acts_on == "output":
            todo += [Candidate(v, ch, j) for j, ch in enumerate(outputs) for v in kept(e)]
        elif e.acts_on == "input":
            if resimulate:
                todo += [Candidate(v, ch, j) for j, ch in enumerate(inputs) for v in kept(e)]
            else:
                untested.append(
                    {"effect": e.name, "why": "acts on the inputs: needs a model to re-run"}
                )
        elif e.acts_on == "feedback":
            if feedback:
                todo += [Candidate(e, f"{o}->{i}", q, source=j)
                         for j, o in enumerate(outputs) for q, i in enumerate(inputs)]  # fmt: skip
            else:
                why = "feeds an output back to an input: needs a state-space simulator"
                untested.append({"effect": e.name, "why": why})
        elif engine:
            todo.append(Candidate(e, "engine", -1))
        else:
            untested.append(
                {"effect": e.name, "why": "acts on the process: needs the engine model"}
            )
    return todo, untested


def apply_effect(
    e: Effect, x: np.ndarray, theta: float, dt: float, ref: float | tuple[float, float] = 0.0
) -> np.ndarray:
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


def with_input_effects(
    steps: Sequence[tuple[Candidate, float]], u: np.ndarray, dt: float
) -> np.ndarray:
    """The inputs ``(R, N, m)`` with the input effects among ``steps`` applied, in order."""
    uu = u.copy()
    for k, t in steps:
        if k.effect.acts_on == "input":
            for i in range(uu.shape[0]):
                uu[i, :, k.index] = apply_effect(k.effect, uu[i, :, k.index], t, dt, k.ref)
    return uu


def predict(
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
    loops = [(k, t) for k, t in steps if k.effect.acts_on == "feedback"]
    if inputs or process or loops:
        if simulate is None:
            names = sorted({k.effect.name for k, _ in [*inputs, *process, *loops]})
            raise ConfigError(
                f"effects {names} act on the inputs or the engine: they need a simulator "
                "to re-run; got None"
            )
        run = simulate
        for k, t in process:
            run = run.with_effect(k.effect.name, t)  # type: ignore[attr-defined]
        uu = with_input_effects(inputs, u, dt)
        if loops:
            from ssme_detect.gap.feedback import FeedbackTerm

            terms = [FeedbackTerm(k.index, k.source, t, *k.ref)  # type: ignore[misc]
                     for k, t in loops]  # fmt: skip
            out = run.feedback(uu, terms)  # type: ignore[attr-defined]
        else:
            out = run(uu)
    else:
        out = y_sim.copy()
    for k, t in steps:
        if k.effect.acts_on == "output" and k.effect.apply is not None:
            for i in range(out.shape[0]):
                out[i, :, k.index] = apply_effect(k.effect, out[i, :, k.index], t, dt, k.ref)
    return out


def with_reference(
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
    if kind == "feedback":  # the output's mean, and the force's clip (gap.feedback)
        from ssme_detect.gap.feedback import CLIP_FACTOR

        y = y_sim[..., c.source]
        centre = float(np.nanmean(y))
        reach = float(np.nanmax(np.abs(y - centre))) or 1.0
        return replace(c, ref=(centre, CLIP_FACTOR * reach))
    x = y_sim[..., c.index] if c.effect.acts_on == "output" else u[..., c.index]
    stat: float | tuple[float, float]
    if kind == "max":
        stat = float(np.nanmax(x))
    elif kind == "min":
        stat = float(np.nanmin(x))
    elif kind == "range":
        stat = (float(np.nanmin(x)), float(np.nanmax(x)))
    else:
        stat = float(np.nanmean(x))
    return replace(c, ref=stat)


def effect_scale(c: Candidate, u: np.ndarray, y_sim: np.ndarray) -> float:
    r"""The channel's scale the effect's bounds are set by: an output's standard deviation,
    an input's range; for a feedback force :math:`\sigma_y^3/\sigma_u` (a cubic force of
    :math:`c = 1/\text{scale}` is one input standard deviation at a one-sigma excursion)."""
    if c.effect.acts_on == "engine":
        return 1.0  # bounds in physical units
    if c.effect.acts_on == "feedback":
        sy = float(np.nanstd(y_sim[..., c.source])) or 1.0
        su = float(np.nanstd(u[..., c.index])) or 1.0
        return sy**3 / su
    x = y_sim[..., c.index] if c.effect.acts_on == "output" else u[..., c.index]
    if c.effect.acts_on == "output":
        return float(np.nanstd(x)) or 1.0
    return float(np.nanmax(x) - np.nanmin(x)) or 1.0
