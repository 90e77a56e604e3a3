r"""Where the gap lies, in one sentence: the grouping of the samples that concentrates it most.

Every grouping of the samples (the runs; steady and transient stretches; quantile bins
of each channel's level; quantile bins of each channel's amplitude) splits the error's
mean square :math:`\overline{e^2}` of a channel among its groups. With group :math:`g`
holding the share :math:`f_g` of the samples and the NRMSE :math:`n_g` (all on one
scale), it takes the share

.. math::  s_g = \frac{f_g\, n_g^2}{\sum_h f_h\, n_h^2}

of the error; an even spread gives :math:`s_g = f_g`. The *excess share* of the
grouping is that of its worst group, :math:`(s_g - f_g)/(1 - f_g) \in [0, 1]`: 0 when
the error is spread evenly, 1 when all of it lies in that group. The grouping of the
largest excess share, on the channel of the largest NRMSE, is where the gap lies; below
``min_excess`` (0.15) it is spread evenly.

Runs differ for a reason: a run that is worse because it reaches larger amplitudes (or
other levels) says less than the amplitude itself. Each level or amplitude grouping
predicts the runs' mean squares from its bins, :math:`\hat n_r^2 = \sum_b f_{rb}\,n_b^2`
(:math:`f_{rb}` the share of run :math:`r`'s samples in bin :math:`b`); when the best one
accounts for the larger part of their variation (``EXPLAINED_R2``, 0.5),
:math:`R^2 = 1 - \sum_r (n_r^2 - \hat n_r^2)^2 / \sum_r (n_r^2 - \overline{n^2})^2`,
the run grouping is marked ``explained_by`` it and gives way.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["EXPLAINED_R2", "MIN_EXCESS", "excess_share", "localise", "runs_explained"]

#: Below this excess share the gap is called evenly spread.
MIN_EXCESS = 0.15
#: A level or amplitude grouping that predicts this share of the runs' variation (the larger
#: part) explains it.
EXPLAINED_R2 = 0.5

_QUARTER = {1: "second", 2: "third"}


def excess_share(fractions: Sequence[float], nrmse: Sequence[float]) -> tuple[int, float, float]:
    """The worst group, its share of the error and the excess share (module notes);
    ``(-1, nan, 0)`` when no group has an error."""
    f = np.asarray(fractions, dtype=np.float64)
    n = np.asarray(nrmse, dtype=np.float64)
    ok = np.isfinite(f) & np.isfinite(n) & (f > 0)
    w = np.where(ok, f * np.where(ok, n, 0.0) ** 2, 0.0)
    total = float(w.sum())
    if total <= 0 or ok.sum() < 2:
        return -1, float("nan"), 0.0
    fr = np.where(ok, f, 0.0) / float(np.where(ok, f, 0.0).sum())
    share = w / total
    excess = np.where(fr < 1, (share - fr) / np.where(fr < 1, 1 - fr, 1.0), 0.0)
    g = int(np.argmax(excess))
    return g, float(share[g]), float(max(excess[g], 0.0))


def runs_explained(run_ms: Sequence[float], bins: Sequence[Mapping[str, Any]], j: int) -> float:
    """:math:`R^2` of the runs' mean squares ``run_ms`` predicted from the bins' NRMSE of
    channel ``j`` and the runs' shares of samples in them (module notes); NaN when the
    runs do not vary."""
    a = np.asarray(run_ms, dtype=np.float64)
    f = np.array([b["run_fractions"] for b in bins], dtype=np.float64)  # (bins, runs)
    n2 = np.array([b["nrmse"][j] for b in bins], dtype=np.float64) ** 2
    if f.shape[1] != a.size or not np.all(np.isfinite(n2)) or not np.all(np.isfinite(a)):
        return float("nan")
    pred = n2 @ f
    ss = float(((a - a.mean()) ** 2).sum())
    if ss <= 0:
        return float("nan")
    return 1.0 - float(((a - pred) ** 2).sum()) / ss


def _bin_name(kind: str, g: int, n_bins: int) -> str:
    """``small`` / ``large`` (``low`` / ``high`` for a level) for the outer bins, else
    ``second quarter`` (or ``bin 2 of 5``)."""
    if g == 0:
        return "small" if kind == "amplitude" else "low"
    if g == n_bins - 1:
        return "large" if kind == "amplitude" else "high"
    return f"{_QUARTER[g]} quarter" if n_bins == 4 else f"bin {g + 1} of {n_bins}"


def localise(
    where: Mapping[str, Any], outputs: Sequence[str], run_names: Sequence[str]
) -> dict[str, Any]:
    """The grouping that concentrates the gap of the worst channel (module notes).

    Parameters
    ----------
    where
        The ``where`` block: ``channels``, ``worst_channel``, ``runs``, ``segments``,
        ``levels`` and ``amplitudes`` (:func:`~ssme_detect.gap.diagnosis.diagnose_gap`).
    outputs, run_names
        The output channels (the NRMSE lists' order) and the runs.

    Returns
    -------
    dict
        ``channel``, ``dimension`` (``"amplitude"``, ``"level"``, ``"run"``,
        ``"transient"``, ``"steady"`` or ``"even"``), ``variable``, ``group``,
        ``share``, ``excess_share``, ``text``, and ``ranking`` (every grouping's excess
        share, largest first).
    """
    ch = where["worst_channel"]
    j = list(outputs).index(ch)
    rows: list[dict[str, Any]] = []

    def add(dimension: str, variable: str | None, groups: list[str], f: list[float],
            n: list[float]) -> None:  # fmt: skip
        g, share, excess = excess_share(f, n)
        if g < 0:
            return
        rows.append({"dimension": dimension, "variable": variable, "group": groups[g],
                     "share": share, "excess_share": excess, "nrmse": n[g],
                     "nrmse_range": [float(np.nanmin(n)), float(np.nanmax(n))],
                     "groups": list(groups), "nrmse_by_group": [float(v) for v in n]})  # fmt: skip

    runs = where.get("runs") or {}
    if runs:
        names = [r for r in run_names if r in runs]
        add("run", None, names, [runs[r]["fraction"] for r in names],
            [runs[r]["nrmse"][j] for r in names])  # fmt: skip
    seg = where.get("segments") or {}
    if seg and min(seg["steady"]["fraction"], seg["transient"]["fraction"]) > 0.05:
        kinds = ["steady", "transient"]
        add("segment", None, kinds, [seg[k]["fraction"] for k in kinds],
            [seg[k]["nrmse"][j] for k in kinds])  # fmt: skip
    binned = [(kind, var, block["bins"] if isinstance(block, Mapping) else block)
              for kind, key in (("amplitude", "amplitudes"), ("level", "levels"))
              for var, block in (where.get(key) or {}).items()]  # fmt: skip
    for kind, var, bins in binned:
        nb = len(bins)
        add(kind, var, [_bin_name(kind, g, nb) for g in range(nb)],
            [b["fraction"] for b in bins], [b["nrmse"][j] for b in bins])  # fmt: skip
    run_row = next((r for r in rows if r["dimension"] == "run"), None)
    if run_row is not None:
        ms = [runs[r]["nrmse"][j] ** 2 for r in run_names if r in runs]
        best: tuple[float, str] | None = None
        for kind, var, bins in binned:
            if not bins or "run_fractions" not in bins[0]:
                continue
            r2 = runs_explained(ms, bins, j)
            if np.isfinite(r2) and (best is None or r2 > best[0]):
                best = (r2, f"{kind} of `{var}`")
        if best is not None:
            run_row["explained_r2"] = best[0]
            if best[0] >= EXPLAINED_R2:
                run_row["explained_by"] = best[1]
    # a run grouping explained by a level or amplitude gives way to it
    rows.sort(key=lambda r: (bool(r.get("explained_by")), -r["excess_share"]))
    out: dict[str, Any] = {"channel": ch, "ranking": rows}
    top = rows[0] if rows else None
    if top is None or top["excess_share"] < MIN_EXCESS:
        out.update(dimension="even", variable=None, group=None, share=None,
                   excess_share=top["excess_share"] if top else 0.0,
                   text=f"the gap of `{ch}` is spread evenly over the runs, stretches, "
                   "levels and amplitudes")  # fmt: skip
        return out
    lo, hi = top["nrmse_range"]
    pct = f"{100 * top['share']:.0f} % of its mean square"
    if top["dimension"] in ("amplitude", "level"):
        var = f"{top['dimension']} of `{top['variable']}`"
        outer = top["group"] in ("small", "large", "low", "high")
        where_text = f"at {top['group']} {var}" if outer else f"in the {top['group']} of the {var}"
        detail = f"{pct} in that quarter of the samples; NRMSE {lo:.3g} to {hi:.3g} across them"
    elif top["dimension"] == "run":
        where_text = f"in run `{top['group']}`"
        detail = f"{pct}; NRMSE {lo:.3g} to {hi:.3g} across the runs"
    else:
        by = dict(zip(top["groups"], top["nrmse_by_group"], strict=True))
        where_text = f"in the {top['group']} stretches"
        detail = f"{pct}; NRMSE {by['steady']:.3g} steady, {by['transient']:.3g} transient"
    dim = top["dimension"] if top["dimension"] != "segment" else top["group"]
    out.update(dimension=dim, variable=top["variable"], group=top["group"],
               share=top["share"], excess_share=top["excess_share"],
               text=f"the gap of `{ch}` lies {where_text} ({detail})")  # fmt: skip
    return out
