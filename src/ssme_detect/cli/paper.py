"""The paper's pipeline from the command line: ``demo`` and ``reproduce``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import SEED_MAX, JsonOpt, QuietOpt, console, emit, say_of, session
from ssme_detect.cli.diagnosis import DEMO_FAULTS, diagnose_table, run_diagnose

DEMO_ESTIMATE_S = 30
"""What ``demo`` says it takes with an empty cache on a 2-core machine: 29.5 s measured with
``time ssme-detect demo`` on a fresh clone, the engine's kernels not yet compiled (0.3.0)."""

_TRAINING = (
    "opov-stuck:45",
    "opov-stuck:47",
    "opov-stuck:50",
    "fpov-stuck:53",
    "fpov-stuck:57",
    "fpov-stuck:59.5",
)


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for figures.")] = Path("demo-output"),
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """The six training faults, the paper's two tests, and the diagnosis level on new faults."""
    import numpy as np

    from ssme_detect.core.progress import stage
    from ssme_detect.engine import Scenario, parse_faults, simulate_batch
    from ssme_detect.plots import plot_runs

    folders = {"--out": out, "--out (its reproduce/ folder)": out / "reproduce"}
    with session(quiet, files={"--json": json_path}, folders=folders) as rep:
        stage(
            f"demo: about {DEMO_ESTIMATE_S} s on a 2-core machine the first time (the "
            "engine's kernels are compiled once, about half of it), a few seconds after that"
        )
        stage("simulating the paper profile, nominal and with the six training faults")
        batch = simulate_batch(
            [Scenario("paper", (), seed=0)]
            + [Scenario("paper", parse_faults(s), seed=i + 1) for i, s in enumerate(_TRAINING)]
        )
        runs = list(batch)
        fig = plot_runs(
            runs,
            ["nominal", *_TRAINING],
            out / "paper_profile_faults.png",
            title="paper profile: nominal and the six training faults (open-loop replay)",
        )
        nominal = runs[0]
        rows = []
        for spec, run in zip(_TRAINING, runs[1:], strict=True):
            d_pc = run.true("pc_psia") - nominal.true("pc_psia")
            d_mr = run.true("mr") - nominal.true("mr")
            rows.append(
                {
                    "fault": spec,
                    "bind_s": run.meta["faults"][0]["bind_s"],
                    "max_abs_dpc_psia": float(np.max(np.abs(d_pc))),
                    "max_abs_dmr": float(np.max(np.abs(d_mr))),
                }
            )
        paper = _run_reproduce(out / "reproduce", 0, None, say_of(rep))
        diag = run_diagnose(DEMO_FAULTS, "corner-sweep-a", 0, say_of(rep))
        emit(
            json_path,
            {"runs": rows, "figures": [str(fig)], "reproduce": paper, "diagnose": diag},
            {"command": "demo", "out": str(out)},
        )
    from rich.table import Table

    table = Table(title="paper profile, six training faults (vs nominal, noise-free)")
    for col in ("fault", "binds at [s]", "max |dPc| [psia]", "max |dMR|"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["fault"],
            "never" if r["bind_s"] is None else f"{r['bind_s']:.2f}",
            f"{r['max_abs_dpc_psia']:.1f}",
            f"{r['max_abs_dmr']:.3f}",
        )
    con = console()
    con.print(table)
    con.print(f"figure: {fig}")
    reproduce_table(paper, con)
    diagnose_table(diag, con)


def _run_reproduce(out: Path, seed: int, json_path: Path | None, say: Any) -> dict[str, Any]:
    from ssme_detect.ssme.reproduce import PaperSettings, reproduce

    result = reproduce(out, PaperSettings(seed=seed), progress=say)
    emit(json_path, result, {"command": "reproduce", "out": str(out), "seed": seed}, seed)
    return result


def reproduce_table(result: dict[str, Any], con: Any) -> None:
    """Print the paper's two tests."""
    from rich import box
    from rich.table import Table

    table = Table(
        title="the paper's two tests: activations [OPOV FPOV], severity [deg]",
        box=box.SIMPLE,
        padding=(0, 1),
        pad_edge=False,
    )
    for col in ("fault", "predicted", "Pc net", "MR net", "sev. Pc/MR", "paper-trained"):
        table.add_column(col, overflow="fold", min_width=15 if col == "fault" else len(col))
    for t in result["tests"]:
        sev, sev_p = t["severity_deg"], t["severity_deg_paper_training"]
        table.add_row(
            t["fault"],
            t["predicted"],
            " ".join(f"{a:.2f}" for a in t["classifier"]["pc"]),
            " ".join(f"{a:.2f}" for a in t["classifier"]["mr"]),
            f"{sev['pc']:.2f}/{sev['mr']:.2f}",
            f"{sev_p['pc']:.2f}/{sev_p['mr']:.2f}",
        )
    con.print(table)
    con.print("figures: " + ", ".join(result["figures"]))


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(help="Folder for the Figs. 4, 6 and 7 PNGs.")] = Path(
        "reproduce-output"
    ),
    seed: Annotated[
        int, typer.Option(help="Seed of the networks and the sensor noise.", min=0, max=SEED_MAX)
    ] = 0,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """The paper's whole pipeline: engine, linked model, residuals, training, two tests."""
    with session(quiet, files={"--json": json_path}, folders={"--out": out}) as rep:
        result = _run_reproduce(out, seed, json_path, say_of(rep))
    reproduce_table(result, console())
