"""The gap report: Markdown, the gap map over time x channel, the model-error Bode plot.

Files written atomically into the report folder: ``gap.md``, ``gap_map.png`` (the
residual of each channel over time, in units of that channel's residual standard
deviation, mean over runs of its magnitude) and ``model_error_bode.png`` (the
model-error model's magnitude per output and input, with its confidence band and the
noise-only level).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ssme_detect.core.fileio import atomic_write, ensure_folder
from ssme_detect.gap.diagnosis import GapResult

__all__ = ["downstream_markdown", "gap_markdown", "trials_markdown", "write_gap_report"]


def _f(v: Any, fmt: str = "{:.3f}") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


def gap_markdown(doc: dict[str, Any]) -> str:
    """The report text from the JSON document of ``ssme-detect gap``."""
    w = doc["where"]
    head = f"Verdict: **{doc['verdict']}**"
    if doc["verdict_channel"]:
        head += f" on `{doc['verdict_channel']}`"
    if doc["tied"]:
        head += " (tied: " + ", ".join(f"{t['effect']}/{t['channel']}" for t in doc["tied"]) + ")"
    loc = w.get("localisation") or {}
    lines = [
        head,
        "",
        "## Where",
        "",
        *([f"Where: {loc['text']}.", ""] if loc.get("text") else []),
        "| channel | NRMSE | steady | transient |",
        "|---|---|---|---|",
    ]
    seg = w["segments"]
    for j, (ch, v) in enumerate(w["channels"].items()):
        st, tr = seg["steady"]["nrmse"][j], seg["transient"]["nrmse"][j]
        lines.append(f"| `{ch}` | {_f(v)} | {_f(st)} | {_f(tr)} |")
    lines += _where_details(w)
    pvals = w["whiteness"]["ljung_box_pvalue"]
    lines += [
        "",
        "Residual whiteness (Ljung-Box p, 25 lags): "
        + ", ".join(f"`{ch}` {p:.2g}" for ch, p in zip(w["channels"], pvals, strict=True)),
    ]
    if doc.get("noise"):
        lines += [
            "",
            "Sensor noise SD: "
            + "; ".join(
                f"`{ch}` {_f(v['sd'], '{:.4g}')} ({v['source']})" for ch, v in doc["noise"].items()
            ),
        ]
    lines += [
        "",
        "## Which",
        "",
        "| effect | channel | parameter | evidence (BIC) | held-out NRMSE before | after "
        "| shrink | gap left | z held-out | z calibration | z structure | significant "
        "| explains |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for f in doc["ranking"][:12]:
        ((pname, pval),) = f["params"].items()
        param = f"{pname} = {pval:.4g}"
        if f.get("clip_levels"):
            lo, hi = f["clip_levels"]
            sides = [f"{v:.4g}" for v in (lo, hi) if v is not None and np.isfinite(v)]
            param += f" (clips at {' and '.join(sides)})"
        lines.append(
            f"| {f['effect']} | `{f['channel']}` | {param} | {f['evidence']:.1f} "
            f"| {_f(f['heldout_nrmse_before'])} | {_f(f['heldout_nrmse_after'])} "
            f"| {_f(f['shrink_ratio'], '{:.2f}')} | {_f(f.get('leftover'), '{:.2f}')} "
            f"| {_f(f.get('leftover_z'), '{:.1f}')} | {_f(f.get('leftover_z_cal'), '{:.1f}')} "
            f"| {_f(f.get('structure_z'), '{:.1f}')} "
            f"| {'yes' if f['significant'] else 'no'} "
            f"| {'yes' if f['significant'] and f.get('adequate', True) else 'no'} |"
        )
    lines += [
        "",
        "Gap left: the share of the held-out gap's excess over the sensor noise the "
        "candidate leaves; z: what it leaves in noise standard deviations on the held-out "
        "and the calibration runs, and the strongest structure in its segment means (see "
        "docs/gap.md). An exact form (sensor-bias, sensor-gain, delay) explains the gap only "
        "with all three at most 3.",
    ]
    lines += _partial_and_description(doc)
    pair = doc.get("pair")
    if pair:
        names = " + ".join(f"{e['effect']} on `{e['channel']}`" for e in pair["effects"])
        lines += [
            "",
            f"Best pair: {names} (evidence {pair['evidence']:.1f}, "
            f"+{pair['gain_over_single']:.1f} over the single effect; held-out NRMSE "
            f"{pair['heldout_nrmse_single']:.3f} -> {pair['heldout_nrmse_pair']:.3f}).",
        ]
    if doc["untested"]:
        why = "; ".join(f"{u['effect']} ({u['why']})" for u in doc["untested"])
        lines += ["", f"Not tested: {why}."]
    hm = doc.get("how_much") or {}
    if hm:
        ans = ", ".join(f"{a['effect']} on `{a['channel']}`" for a in hm["answer"] or [])
        lines += ["", "## How much (held-out runs)", "",
                  f"Correction: {ans or 'none (unexplained)'}.", "",
                  "| channel | NRMSE before | after | Ljung-Box p before | after |",
                  "|---|---|---|---|---|"]  # fmt: skip
        p2 = "{:.2g}"
        for ch in hm["nrmse_before"]:
            lines.append(
                f"| `{ch}` | {_f(hm['nrmse_before'][ch])} | {_f(hm['nrmse_after'][ch])} "
                f"| {_f(hm['ljung_box_p_before'][ch], p2)} "
                f"| {_f(hm['ljung_box_p_after'][ch], p2)} |"
            )
        det = hm.get("detector")
        if det:
            f0 = "{:.0f}"
            lines += ["", f"False alarms ({det['test']}, designed on the simulator for "
                      f"{_f(det['design_per_hour'], f0)}/h): "
                      f"{_f(det['before_per_hour'], f0)}/h before, "
                      f"{_f(det['after_per_hour'], f0)}/h after, over {det['n_samples']} "
                      "held-out samples."]  # fmt: skip
    return "\n".join(lines) + "\n"


def _partial_and_description(doc: dict[str, Any]) -> list[str]:
    """The significant corrections that do not explain it all, and what is left."""
    out: list[str] = []
    part = doc.get("partial") or []
    if part and doc["verdict"] == "unexplained":  # beside a verdict they are the also-rans
        out += ["", "Partial corrections (significant, but they leave too much to explain the "
                "gap): " + "; ".join(
                    f"{p['effect']} on `{p['channel']}` (shrink {_f(p['shrink_ratio'], '{:.2f}')}"
                    f", gap left {_f(p['leftover'], '{:.2f}')})" for p in part) + "."]  # fmt: skip
    d = doc.get("description")
    if d and d.get("class"):
        out += ["", f"What is left, described ({d['label']}): **{d['class']}**, depending on "
                f"{d['dependence']}; a correction of that class fitted on the calibration runs "
                f"takes the held-out NRMSE from {_f(d['heldout_nrmse_before'])} to "
                f"{_f(d['heldout_nrmse_after'])} (shrink "
                f"{_f(d['shrink_ratio'], '{:.2f}')})."]  # fmt: skip
    return out


def _where_details(w: dict[str, Any]) -> list[str]:
    """Per run, the groupings ranked by how they concentrate the gap, and the bands."""
    out: list[str] = []
    chans = list(w["channels"])
    runs = w.get("runs") or {}
    if runs:
        out += ["", "| run | " + " | ".join(f"`{c}`" for c in chans) + " |",
                "|---|" + "---|" * len(chans)]  # fmt: skip
        for name, r in runs.items():
            out.append(f"| {name} | " + " | ".join(_f(v) for v in r["nrmse"]) + " |")
    loc = w.get("localisation") or {}
    ranking = loc.get("ranking") or []
    if ranking:
        out += ["", f"How the samples' groupings concentrate the gap of `{loc['channel']}` "
                "(excess share: 0 even, 1 all in the worst group):", "",
                "| grouping | worst group | its share of the error | excess share "
                "| NRMSE across the groups |", "|---|---|---|---|---|"]  # fmt: skip
        for r in ranking[:6]:
            dim = "steady/transient" if r["dimension"] == "segment" else r["dimension"]
            what = dim + (f" of `{r['variable']}`" if r["variable"] else "")
            lo, hi = r["nrmse_range"]
            out.append(f"| {what} | {r['group']} | {_f(r['share'], '{:.2f}')} "
                       f"| {_f(r['excess_share'], '{:.2f}')} | {_f(lo)} to {_f(hi)} |")  # fmt: skip
    coh = w.get("coherence") or {}
    if coh.get("by_output_input"):
        bands = coh["bands_hz"]
        out += ["", "Coherence of the error with the inputs (- where the input has no power):",
                "", "| output/input | " + " | ".join(f"{a:.3g}-{b:.3g} Hz" for a, b in bands)
                + " |", "|---|" + "---|" * len(bands)]  # fmt: skip
        for key, vals in coh["by_output_input"].items():
            out.append(f"| `{key}` | " + " | ".join(_f(v, "{:.2f}") for v in vals) + " |")
    return out


def _gap_map(result: GapResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e = result.residual
    sd = np.nanstd(e, axis=(0, 1))
    a = np.abs(e) / np.where(sd > 0, sd, 1.0)
    n = np.isfinite(a).sum(axis=0)
    z = np.where(n > 0, np.nansum(a, axis=0) / np.maximum(n, 1), np.nan)  # (N, p)
    fig, ax = plt.subplots(figsize=(9, 0.6 * len(result.outputs) + 1.6), constrained_layout=True)
    extent = (float(result.t_s[0]), float(result.t_s[-1]), -0.5, len(result.outputs) - 0.5)
    im = ax.imshow(z.T, aspect="auto", origin="lower", cmap="magma", extent=extent)
    ax.set_yticks(range(len(result.outputs)), result.outputs)
    ax.set_xlabel("t [s]")
    ax.set_title("gap map: |real - sim| / residual std, mean over runs", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.03)
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    plt.close(fig)
    return out


def _bode(result: GapResult, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = result.model_error
    p, q = len(result.outputs), len(result.inputs)
    fig, axes = plt.subplots(p, q, figsize=(4.2 * q, 2.2 * p), sharex=True, squeeze=False,
                             constrained_layout=True)  # fmt: skip
    f = m.freq_hz
    for j in range(p):
        for k in range(q):
            ax = axes[j][k]
            ax.fill_between(f, m.lo[j, k], m.hi[j, k], alpha=0.3, label="95 % band")
            ax.plot(f, m.magnitude[j, k], lw=1.2, label="|G_err|")
            ax.plot(f, m.null_hi[j, k], color="0.5", lw=0.8, ls="--", label="noise only (95 %)")
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_title(f"{result.outputs[j]} / {result.inputs[k]}", fontsize=8, loc="left")
    for ax in axes[-1]:
        ax.set_xlabel("f [Hz]")
    axes[0][0].legend(fontsize=6)
    fig.suptitle("model-error model: residual response to each input", fontsize=9)
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=100), binary=True)
    plt.close(fig)
    return out


def write_gap_report(result: GapResult, folder: str | Path) -> list[Path]:
    """Write ``gap.md``, ``gap_map.png`` and ``model_error_bode.png`` into ``folder``."""
    out = Path(folder)
    ensure_folder(out)
    text = gap_markdown(result.to_dict())
    md = atomic_write(out / "gap.md", lambda fh: fh.write(text))
    return [md, _gap_map(result, out / "gap_map.png"), _bode(result, out / "model_error_bode.png")]


def trials_markdown(doc: dict[str, Any]) -> str:
    """The summary of ``ssme-detect gap-trials``: scores, by SNR band, confusion."""

    def pct(v: Any) -> str:
        return "-" if v is None else f"{100 * v:.0f} %"

    amb = doc["ambiguous"]
    lines = [
        f"Blind check: {doc['n_trials']} trials, seed {doc['seed']}; "
        f"{doc['n_detectable']} at SNR >= {doc['detectable_snr']:g}.",
        "",
        f"- top-1 accuracy (SNR >= {doc['detectable_snr']:g}): {pct(doc['top1_accuracy'])} "
        f"(all trials: {pct(doc['top1_accuracy_all'])})",
        f"- leave-one-effect-out answered 'unexplained': {pct(doc['withheld_unexplained_rate'])}"
        f" (all trials: {pct(doc['withheld_unexplained_rate_all'])})",
        f"- leave-one-effect-out stand-ins that leave every run within the noise (no leftover "
        f"test refuses them): {doc['withheld_inseparable']} of {doc['n_detectable']}, so at most "
        f"{pct(doc['withheld_unexplained_ceiling'])} can be 'unexplained'",
        f"- 'ambiguous' answers: {amb['n']}, the truth among the tied in {amb['truth_tied']}",
        f"- median held-out shrink ratio: {_f(doc['median_shrink_ratio'], '{:.2f}')}",
        f"- median magnitude error of correct answers: {pct(doc['magnitude_rel_error_median'])}",
        "",
        "| SNR band | trials | top-1 | withheld: unexplained |",
        "|---|---|---|---|",
    ]
    for band, v in doc["by_snr"].items():
        lines.append(f"| {band} | {v['n']} | {pct(v['top1'])} | {pct(v['withheld_unexplained'])} |")
    answers = sorted({a for row in doc["confusion"].values() for a in row})
    lines += ["", "Confusion (rows: hidden effect; columns: answer):", ""]
    lines.append("| hidden | " + " | ".join(answers) + " |")
    lines.append("|---" * (len(answers) + 1) + "|")
    for truth, row in doc["confusion"].items():
        cells = [str(row.get(a, "")) for a in answers]
        lines.append(f"| {truth} | " + " | ".join(cells) + " |")
    if doc.get("withheld_confusion"):
        snr = f"{doc['detectable_snr']:g}"
        lines += ["", f"Leave-one-effect-out answers (SNR >= {snr}; rows: the withheld "
                  "effect):", "", "| withheld | answers |", "|---|---|"]  # fmt: skip
        for truth, row in doc["withheld_confusion"].items():
            said = ", ".join(f"{a} {n}" for a, n in sorted(row.items(), key=lambda kv: -kv[1]))
            lines.append(f"| {truth} | {said} |")
    return "\n".join(lines) + "\n"


def downstream_markdown(studies: list[dict[str, Any]]) -> str:
    """The summary of ``ssme-detect gap-downstream``."""

    def pct(v: Any) -> str:
        return "-" if v is None else f"{100 * v:.0f} %"

    lines: list[str] = []
    if studies:
        lines += ["Downstream (paper setting; before -> after the correction):", "",
                  "| hidden effect | answer | false alarms / sample | classifier accuracy "
                  "| severity MAE [deg] |", "|---|---|---|---|---|"]  # fmt: skip
        fmt2 = "{:.2f}"
        for d in studies:
            h = d["hidden"]
            ans = (
                ", ".join(
                    f"{a['effect']}/{a['channel']} "
                    + " ".join(f"{k} = {v:.4g}" for k, v in a["params"].items())
                    for a in d["answer"] or []
                )
                or d["verdict"]
            )
            if d["verdict"] == "ambiguous":
                ans = f"ambiguous; corrected with the best: {ans}"
            b, a = d["before"], d["after"]
            lines.append(
                f"| {h['effect']}/{h['channel']} {h['theta']:g} | {ans} "
                f"| {b['false_alarm_per_sample']:.4f} -> {a['false_alarm_per_sample']:.4f} "
                f"| {pct(b['classifier_accuracy'])} -> {pct(a['classifier_accuracy'])} "
                f"| {_f(b['severity_mae_deg'], fmt2)} -> {_f(a['severity_mae_deg'], fmt2)} |"
            )
    return "\n".join(lines) + "\n"
