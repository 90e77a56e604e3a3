"""The benchmark's report: a Markdown table and the ROC and delay-against-severity plots.

Every file is written atomically into the report folder: ``benchmark.md``,
``roc.png`` and ``delay_vs_severity.png``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.bench.detectors import REFERENCES
from ssme_detect.bench.metrics import garwood_rate
from ssme_detect.bench.results import BenchmarkResult
from ssme_detect.core.errors import ConfigError
from ssme_detect.core.fileio import atomic_write, ensure_folder

__all__ = ["best_detector", "decomposition_table", "markdown_table", "rate_check", "write_report"]


def _f(v: Any, fmt: str = "{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def rate_check(doc: Mapping[str, Any]) -> str:
    r"""Which detectors' false-alarm counts are consistent with the target, in one sentence.

    A count's Garwood 95 % interval misses the true rate at most 5 % of the time (it is
    conservative), so among :math:`M` detectors up to about :math:`0.05\,M` miss the target
    by chance even where every threshold is exact; the sentence also gives the count
    outside the simultaneous (Bonferroni) intervals at level :math:`1 - 0.05/M`, which
    hold for all :math:`M` at once with probability at least 95 %.
    """
    target = float(doc["settings"]["target_per_hour"])
    hours = float(doc["engine_hours"])
    dets = doc["detectors"]
    m = len(dets)
    if m == 0 or not hours > 0:
        return "No detector's false alarms were counted."
    off = [
        n
        for n, d in dets.items()
        if not d["far_ci_per_hour"][0] <= target <= d["far_ci_per_hour"][1]
    ]
    joint = 1.0 - 0.05 / m
    off_joint = []
    for n, d in dets.items():
        r = garwood_rate(int(d["false_alarms"]), hours, level=joint)
        if not r.lo <= target <= r.hi:
            off_joint.append(n)
    names = ", ".join(f"`{n}`" for n in off) if off else "none"
    text = (
        f"False alarms against the target: {len(off)} of {m} detectors' 95 % intervals "
        f"exclude {target:g}/h ({names}; up to {0.05 * m:.1f} would by chance with exact "
        f"thresholds); {len(off_joint)} {'lies' if len(off_joint) == 1 else 'lie'} outside "
        "the simultaneous intervals "
        f"({100 * joint:.1f} % each, Bonferroni over the {m})."
    )
    # a statistic with an atom at its threshold (a deterministic one, or one that stays
    # at zero on nearly every fault-free run) cannot be set to the target at all: counted
    # once per firing, its calibration count falls short of the allowed one (restarted,
    # a continuous statistic's count may also step past it, so the test does not apply)
    firing = doc["settings"].get("false_alarms", "restart") == "firing"
    atoms = [n for n in off if firing and _short_of_target(dets[n])]
    if atoms:
        text += (
            f" Out of reach of the target: {', '.join(f'`{n}`' for n in atoms)} (fewer "
            "calibration alarms than allowed at the smallest threshold: a statistic that "
            "is deterministic, or stays at zero on fault-free runs, has no threshold with "
            "the target rate)."
        )
    return text


def _short_of_target(d: Mapping[str, Any]) -> bool:
    """True where the calibration count fell short of the allowed one at some level."""
    cal = d.get("calibration_alarms") or {}
    return any(int(c) < int(k) for c, k in cal.values())


def markdown_table(doc: Mapping[str, Any]) -> str:
    """The detector table (from the JSON document of the benchmark) as Markdown."""
    s = doc["settings"]
    # a document written before 0.4 counted every alarm of the restarted detector
    firing = s.get("false_alarms", "restart") == "firing"
    how = (
        "one per firing (a false alarm ends it; in brackets, every alarm of the detector "
        "restarted after each, at the same threshold)"
        if firing
        else "every alarm, the detector restarted after each"
    )
    lines = [
        f"Campaign `{s['name']}` (seed {s['seed']}): {doc['n_scenarios']} fault runs "
        f"({doc['n_binding']} bind), false alarms counted over {doc['engine_hours']:.1f} "
        f"engine-hours (thresholds set on another {doc['calibration_hours']:.1f}) at a target "
        f"of {s['target_per_hour']:g} per hour, {how}.",
        "",
        "| detector | false alarms / h (95 % CI) | false alarms | median delay [s] "
        "| p95 delay [s] | missed | AUC | oracle delay [s] | delay / oracle |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, d in doc["detectors"].items():
        lo, hi = d["far_ci_per_hour"]
        count = str(d.get("false_alarms", "-"))
        if firing and d.get("restarted_alarms") is not None:
            count += f" ({d['restarted_alarms']})"
        lines.append(
            f"| `{name}` | {d['far_per_hour']:.2f} ({lo:.2f}-{hi:.2f}) | {count} "
            f"| {_f(d['median_delay_s'])} | {_f(d['p95_delay_s'])} "
            f"| {d['missed_rate']:.3f} | {_f(d['auc'], '{:.3f}')} "
            f"| {_f(d['bound_delay_s'])} | {_f(d['delay_to_bound'])} |"
        )
    lines += ["", rate_check(doc)]
    o = doc["oracle"]
    lines += [
        "",
        f"Oracle (exact log-likelihood-ratio CUSUM of the true signature): median delay "
        f"{_f(o['median_delay_s'])} s, p95 {_f(o['p95_delay_s'])} s, missed "
        f"{_f(o['missed_rate'], '{:.3f}')}. First-order asymptotic delay ln(ARL0)/K "
        "(for reference only, not a measurement): median "
        f"{_f(o['asymptotic_median_delay_s'], '{:.3f}')} s.",
        "",
        "Median delay [s] per stuck-valve deficit, over the runs each detects (missed share "
        "in brackets; the oracle detects more of the faintest faults, so compare with it by "
        "`delay_to_bound`, paired on the runs both detect, in the JSON's `by_severity`):",
        "",
    ]
    sev_keys = sorted(
        {k for d in doc["detectors"].values() for k in d["by_severity"]},
        key=lambda k: float(k.split(":")[1].removesuffix("deg")),
    )
    lines.append("| detector | " + " | ".join(k.split(":")[1] for k in sev_keys) + " |")
    lines.append("|---|" + "---|" * len(sev_keys))
    rows = [(f"`{n}`", d["by_severity"]) for n, d in doc["detectors"].items()]
    rows.append(("oracle", o["by_severity"]))
    for name, groups in rows:
        cells = []
        for k in sev_keys:
            g = groups.get(k)
            cells.append(
                "-" if g is None else f"{_f(g['median_delay_s'])} ({g['missed_rate']:.0%})"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append(decomposition_table(doc))
    lines.append(decomposition_table(doc, by="profile"))
    iso, sev = doc["isolation"], doc["severity"]
    lines += [
        "",
        f"Isolation ({iso['n_test']} stuck valves, paper profile): two-level classifier "
        f"accuracy {iso['accuracy']:.3f}, severity MAE {_f(sev['mae_deg'], '{:.3f}')} deg; "
        f"baseline {iso['baseline']} accuracy {iso['baseline_accuracy']:.3f}, "
        f"{sev['baseline']} MAE {_f(sev['baseline_mae_deg'], '{:.3f}')} deg.",
        "",
    ]
    return "\n".join(lines) + "\n"


def _stuck_missed(groups: Mapping[str, Any]) -> float:
    n = sum(g["n"] for g in groups.values())
    return sum(g["n"] * g["missed_rate"] for g in groups.values()) / n if n else math.inf


def best_detector(doc: Mapping[str, Any]) -> str | None:
    """The detector that misses the smallest share of stuck-valve runs, among those that
    keep the false-alarm target inside their Garwood interval or below it (one whose
    interval lies above the target buys its detections with false alarms) and are not
    references."""
    target = doc["settings"]["target_per_hour"]
    names = [
        n
        for n, d in doc["detectors"].items()
        if n not in REFERENCES and d["far_ci_per_hour"][0] <= target
    ]
    scored = [(_stuck_missed(doc["detectors"][n].get("by_condition", {})), n) for n in names]
    scored = [x for x in scored if math.isfinite(x[0])]
    return min(scored)[1] if scored else None


def decomposition_table(doc: Mapping[str, Any], by: str = "condition") -> str:
    """Where the distance to the oracle goes, per group of stuck-valve runs (Markdown).

    ``by="condition"`` groups by loop and deficit, ``by="profile"`` by loop and profile
    (the steady holds against the transients). Each cell is the missed share of the
    stuck-valve runs that bind, and the median delay over the oracle's on the runs both
    detect (``x1.5``). A ``<test>/oracle`` column is that test on the exact residual
    :math:`y - y^{nom}`: against the oracle it measures the test's design (the oracle
    also knows the signature along the run and its onset), and ``<test>/dy2`` against
    it measures the linked model's error (the same test on the model's residual).
    """
    if by not in ("condition", "profile"):
        raise ConfigError(f"by must be 'condition' or 'profile'; got {by!r}")
    key = f"by_{by}"
    dets = doc["detectors"]
    if "chi2/oracle" not in dets or key not in doc["oracle"]:
        return ""
    best = best_detector(doc)
    cols = ["cusum/oracle", "cusum/dy2", "chi2/oracle", "chi2/dy2", "chi2/kalman"]
    if best is not None and best not in cols:
        cols.append(best)
    cols = [c for c in cols if c in dets]
    oc = doc["oracle"][key]

    def order(k: str) -> tuple[int, float, str]:
        loop, rest = k.split(":", 1)
        head = 0 if loop == "replay" else 1
        if by == "condition":
            return (head, float(rest.removesuffix("deg")), "")
        return (head, 0.0, rest)

    what = "deficit" if by == "condition" else "profile"
    lines = [
        "",
        f"Where the distance to the oracle goes, per loop and {what}: the missed share of "
        "the stuck-valve runs that bind and, after `x`, the median delay over the oracle's "
        "on the runs both detect. A `<test>/oracle` column (a reference: it reads the exact "
        "fault-free trajectory) against the oracle is the cost of the test's design; "
        "`<test>/dy2` against `<test>/oracle` is the cost of the linked model's error. "
        f"Best detector: `{best}`.",
        "",
        f"| loop : {what} | runs | oracle | " + " | ".join(f"`{c}`" for c in cols) + " |",
        "|---|---|---|" + "---|" * len(cols),
    ]
    for k in sorted(oc, key=order):
        cells = []
        for c in cols:
            g = dets[c].get(key, {}).get(k)
            ratio = None if g is None else g.get("delay_to_bound")
            cells.append("-" if g is None else f"{g['missed_rate']:.0%} x{_f(ratio, '{:.2f}')}")
        lines.append(
            f"| {k} | {oc[k]['n']} | {oc[k]['missed_rate']:.0%} | " + " | ".join(cells) + " |"
        )
    lines.append("")
    return "\n".join(lines)


def _plot_roc(result: BenchmarkResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2), sharey=True, constrained_layout=True)
    groups = (("dy1", "dy1"), ("dy2", "dy2"), ("dy2c", "dy2c"), ("kalman", "kalman + baselines"))
    for ax, (src, title) in zip(axes, groups, strict=True):
        for name, curve in result.roc_curves.items():
            base = name in ("redline", "cmd-vs-pos")
            if name.endswith("/" + src) or (src == "kalman" and base):
                auc = result.detectors[name].auc
                ax.plot(curve["fpr"], curve["tpr"], lw=1.2, label=f"{name} ({_f(auc, '{:.3f}')})")
        ax.plot([0, 1], [0, 1], color="0.7", lw=0.8, ls=":")
        ax.set_title(f"ROC over runs, {title}", fontsize=9, loc="left")
        ax.set_xlabel("false-positive rate (fault-free runs)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("true-positive rate (fault runs)")
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    plt.close(fig)
    return out


def _plot_delays(result: BenchmarkResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stuck = [c for c in result.cases if c["label"].endswith("-stuck") and c["bind_s"] is not None]
    sev = sorted({c["severity"] for c in stuck})
    shown = ["np/dy2", "chi2/dy2", "cusum/dy2", "glr/dy2", "glr/kalman", "redline", "cmd-vs-pos"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    for name in [*shown, "oracle"]:
        if name not in result.delays:
            continue
        med, miss = [], []
        for s in sev:
            d = [result.delays[name][c["index"]] for c in stuck if c["severity"] == s]
            hit = [x for x in d if x is not None]
            med.append(np.median(hit) if hit else np.nan)
            miss.append(1.0 - len(hit) / len(d))
        style = {"color": "k", "lw": 2.0, "ls": "--"} if name == "oracle" else {"lw": 1.2}
        ax.plot(sev, med, marker="o", ms=3, label=name, **style)
        bx.plot(sev, miss, marker="o", ms=3, label=name, **style)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylabel("median delay from binding, detected runs [s]")
    ax.set_title("delay against severity (stuck OPOV and FPOV, every condition)", fontsize=9)
    bx.set_xscale("log")
    bx.set_ylabel("missed share")
    bx.set_title("missed within the horizon", fontsize=9)
    for a in (ax, bx):
        a.set_xlabel("stuck-valve deficit [deg]")
        a.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    plt.close(fig)
    return out


def write_report(result: BenchmarkResult, folder: str | Path) -> list[Path]:
    """Write ``benchmark.md``, ``roc.png`` and ``delay_vs_severity.png`` into ``folder``."""
    out = Path(folder)
    ensure_folder(out)
    text = markdown_table(result.to_dict())
    md = atomic_write(out / "benchmark.md", lambda fh: fh.write(text))
    return [
        md,
        _plot_roc(result, out / "roc.png"),
        _plot_delays(result, out / "delay_vs_severity.png"),
    ]
