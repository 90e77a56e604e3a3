"""Matplotlib figures (non-interactive backend; every function saves a PNG atomically)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from ssme_detect.core.data import Run
from ssme_detect.core.fileio import atomic_write

__all__ = ["plot_model_comparison", "plot_runs"]

_PANELS = (
    ("pc_psia", "Pc [psia]"),
    ("mr", "MR [-]"),
    ("s_hpft_rpm", "HPFT speed [rpm]"),
    ("s_hpot_rpm", "HPOT speed [rpm]"),
    ("opov_pos_deg", "OPOV position [deg]"),
    ("fpov_pos_deg", "FPOV position [deg]"),
)


def plot_runs(
    runs: Sequence[Run],
    labels: Sequence[str],
    path: str | Path,
    title: str = "",
    truth: bool = True,
) -> Path:
    """Plot the paper's four outputs and both valve positions for several runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True, constrained_layout=True)
    for ax, (name, ylabel) in zip(axes.ravel(), _PANELS, strict=True):
        for run, label in zip(runs, labels, strict=True):
            y = run.true(name) if truth else run[name]
            ax.plot(
                run.t_s,
                y,
                lw=1.0 if label != "nominal" else 1.8,
                color="k" if label == "nominal" else None,
                label=label,
            )
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7, ncol=2)
    if title:
        fig.suptitle(title)
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    plt.close(fig)
    return out


def plot_model_comparison(
    t_s: object,
    y: object,
    y_model: object,
    y_filter: object,
    outputs: Sequence[str],
    path: str | Path,
    title: str = "",
    y_global: object | None = None,
) -> Path:
    """Figs. 2-3 of the paper: nonlinear simulation, linked model and filter, per output."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.asarray(t_s)
    arrs = [np.asarray(a) for a in (y, y_model, y_filter)]
    fig, axes = plt.subplots(
        len(outputs), 1, figsize=(8, 2.4 * len(outputs)), sharex=True, constrained_layout=True
    )
    axes = np.atleast_1d(axes)
    for i, (ax, name) in enumerate(zip(axes, outputs, strict=True)):
        ax.plot(t, arrs[0][:, i], "k", lw=1.6, label="nonlinear simulation")
        ax.plot(t, arrs[1][:, i], "C0--", lw=1.2, label="linked model (eqs. 9-10)")
        ax.plot(t, arrs[2][:, i], "C1:", lw=1.2, label="filter (eqs. 7-8)")
        if y_global is not None:
            ax.plot(t, np.asarray(y_global)[:, i], "C2-.", lw=0.9, label="global linear (N4SID)")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    plt.close(fig)
    return out


def plot_paper_residuals(
    t_s: object,
    pc: object,
    mr: object,
    faults: Sequence[tuple[str, float]],
    path: str | Path,
) -> Path:
    """Fig. 4 of the paper: (a) Pc residuals of the OPOV faults, (b) MR residuals of the
    FPOV faults, eq. (12), one curve per stuck angle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.asarray(t_s)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True, constrained_layout=True)
    for ax, valve, arr, label in (
        (axes[0], "opov", np.asarray(pc), "a) Pc residual [psia], OPOV stuck"),
        (axes[1], "fpov", np.asarray(mr), "b) MR residual, FPOV stuck"),
    ):
        for i, (v, sev) in enumerate(faults):
            if v == valve:
                ax.plot(t, arr[i], lw=1.3, label=f"{sev:g} deg")
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("output residuals for stuck valve failures (eq. 12, paper profile)")
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    plt.close(fig)
    return out


def plot_network_responses(
    fault: str,
    classifier: Mapping[str, Sequence[float]],
    severity_activations: Mapping[str, Sequence[float]],
    severity_deg: Mapping[str, float],
    severities: Sequence[float],
    path: str | Path,
) -> Path:
    """Figs. 6-7 of the paper: the classifier-level activations [OPOV, FPOV] of the Pc and
    MR networks, and the severity-level activations of the predicted valve's networks,
    with the activation-weighted severity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cls, sev_act, sev_deg = classifier, severity_activations, severity_deg
    fig, axes = plt.subplots(2, 2, figsize=(8, 5.4), constrained_layout=True)
    for j, ch in enumerate(("pc", "mr")):
        ax = axes[0, j]
        ax.bar(["OPOV stuck", "FPOV stuck"], cls[ch], color=["C0", "C1"])
        ax.set_ylim(0, 1.05)
        ax.set_title(f"classifier level, {ch.upper()} network", fontsize=9)
        ax = axes[1, j]
        ax.bar([f"{s:g}" for s in severities], sev_act[ch], color="C2")
        ax.set_ylim(0, 1.05)
        ax.set_xlabel("training severity [deg]")
        ax.set_title(
            f"severity level, {ch.upper()} network: {float(sev_deg[ch]):.2f} deg", fontsize=9
        )
    for ax in axes.ravel():
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"responses of the neural networks to {fault}")
    out = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110), binary=True)
    plt.close(fig)
    return out
