"""The diagnosis level from the command line: ``diagnose`` and ``diagnosis``."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import (
    SEED_MAX,
    JsonOpt,
    QuietOpt,
    choice,
    console,
    emit,
    say_of,
    session,
)
from ssme_detect.core.errors import FaultSpecError

DEMO_FAULTS = (
    "opov-stuck:47.3@2.2",
    "fpov-stuck:56.1@1.7",
    "sensor-bias:pc_psia:40@3",
    "hpot-efficiency:0.05@2.5",
    "ox-leak:0.02@2",
)
_PROFILES = ("corner-sweep-a", "corner-sweep-b")


def _checked_faults(faults: tuple[str, ...], duration: float) -> list[Any]:
    from ssme_detect.engine import parse_faults

    specs = []
    for f in faults:
        try:
            parsed = parse_faults(f)
        except FaultSpecError as exc:
            raise FaultSpecError(f"--fault {f!r}: {exc}") from None
        for one in parsed:
            if not 0.0 <= one.onset_s < duration:
                raise FaultSpecError(
                    f"--fault {f!r}: onset {one.onset_s:g} s is outside the run "
                    f"(0 to {duration:g} s)"
                )
        specs.append(parsed)
    return specs


def run_diagnose(faults: tuple[str, ...], profile: str, seed: int, say: Any) -> dict[str, Any]:
    """Simulate ``faults`` (one run each, and a fault-free one) and diagnose them."""
    import warnings

    from ssme_detect.core.progress import stage
    from ssme_detect.engine import Scenario, simulate_batch
    from ssme_detect.ident.linked import ExtrapolationWarning
    from ssme_detect.ssme.diagnoser_training import DiagnoserSettings, default_diagnoser
    from ssme_detect.ssme.engine_residuals import engine_residuals
    from ssme_detect.ssme.scenarios import corner_sweeps

    duration = DiagnoserSettings().duration
    sweeps = {p.name: p for p in corner_sweeps(duration)}
    prof = sweeps[choice("--profile", profile, tuple(sweeps))]
    specs = _checked_faults(faults, duration)  # bad specs fail before any training
    diag = default_diagnoser(progress=say)
    scen = [Scenario(prof, (), seed=seed)] + [
        Scenario(prof, f, seed=seed + 1 + i) for i, f in enumerate(specs)
    ]
    stage(f"diagnosing {len(scen)} runs of the {profile} profile")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        runs = simulate_batch(scen, duration=duration)
        answers = diag.diagnose(engine_residuals(runs, diag.linked_, profile=prof))
    dt = float(runs.t_s[1] - runs.t_s[0])
    rows = []
    for name, d in zip(("none", *faults), answers, strict=True):
        rows.append(
            {
                "fault": name,
                "diagnosis": d.label,
                "alternatives": list(d.alternatives),
                "severity": d.severity,
                "interval": None if d.interval is None else list(d.interval),
                "unit": d.unit,
                "extrapolation": d.extrapolation,
                "nearest": d.nearest,
                "alarm_s": None if d.alarm < 0 else d.alarm * dt,
                "onset_s": None if d.onset < 0 else d.onset * dt,
            }
        )
    return {"profile": profile, "runs": rows}


def diagnose_table(result: dict[str, Any], con: Any) -> None:
    """Print the diagnoses of :func:`run_diagnose`."""
    from rich import box
    from rich.table import Table

    table = Table(
        title=f"diagnosis level, profile {result['profile']}", box=box.SIMPLE, pad_edge=False
    )
    for col in ("fault", "diagnosis", "severity [90% interval]", "alarm [s]"):
        table.add_column(col, overflow="fold")
    for r in result["runs"]:
        sev = "-"
        if r["severity"] is not None and r["interval"] is not None:
            lo, hi = r["interval"]
            sev = f"{r['severity']:.3g} [{lo:.3g}, {hi:.3g}] {r['unit']}"
        alt = f" (or {', '.join(r['alternatives'])})" if r["alternatives"] else ""
        if r["diagnosis"] == "unknown" and r["nearest"]:
            alt = f" (nearest {r['nearest']}, extrapolated)"
        alarm = "-" if r["alarm_s"] is None else f"{r['alarm_s']:.2f}"
        table.add_row(r["fault"], r["diagnosis"] + alt, sev, alarm)
    con.print(table)


@app.command()
def diagnose(
    fault: Annotated[
        list[str] | None,
        typer.Option("--fault", help="<mode>:<args>@<onset s>, one run each; repeatable."),
    ] = None,
    profile: Annotated[
        str, typer.Option(help="corner-sweep-a | corner-sweep-b (18 s each)")
    ] = "corner-sweep-a",
    seed: Annotated[
        int, typer.Option(help="Sensor-noise seed of the first run.", min=0, max=SEED_MAX)
    ] = 0,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Simulate faults (and one fault-free run) and diagnose them with the diagnosis level."""
    choice("--profile", profile, _PROFILES)
    with session(quiet, files={"--json": json_path}) as rep:
        result = run_diagnose(tuple(fault) if fault else DEMO_FAULTS, profile, seed, say_of(rep))
        emit(json_path, result, {"command": "diagnose", "profile": profile, "seed": seed}, seed)
    diagnose_table(result, console())


@app.command()
def diagnosis(
    seed: Annotated[
        int, typer.Option(help="Seed of every draw and network.", min=0, max=SEED_MAX)
    ] = 0,
    n_train: Annotated[int, typer.Option(help="Training runs per fault mode.", min=1)] = 120,
    n_calibration: Annotated[int, typer.Option(help="Calibration runs per mode.", min=1)] = 50,
    n_test: Annotated[int, typer.Option(help="Test runs per mode (random profiles).", min=1)] = 40,
    n_grid: Annotated[int, typer.Option(help="Grid runs per valve and profile.", min=1)] = 20,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Train the diagnosis level on every fault mode and measure it on fresh faults."""
    from ssme_detect.ssme.diagnoser_report import diagnosis_report
    from ssme_detect.ssme.diagnoser_training import DiagnoserSettings
    from ssme_detect.ssme.engine_residuals import default_linked_model

    with session(quiet, files={"--json": json_path}) as rep:
        say = say_of(rep)
        settings = DiagnoserSettings(seed=seed, n_train=n_train, n_calibration=n_calibration)
        result = diagnosis_report(
            default_linked_model(progress=say),
            settings,
            n_test=n_test,
            n_grid=n_grid,
            progress=say,
        )
        config = {
            "command": "diagnosis",
            "seed": seed,
            "n_train": n_train,
            "n_calibration": n_calibration,
            "n_test": n_test,
            "n_grid": n_grid,
        }
        emit(json_path, result, config, seed)
    _diagnosis_table(result, console())


def _diagnosis_table(result: dict[str, Any], con: Any) -> None:
    from rich import box
    from rich.table import Table

    table = Table(title="diagnosis level on fresh faults", box=box.SIMPLE, pad_edge=False)
    for col in (
        "test",
        "windows",
        "part acc.",
        "mode acc.",
        "mode or alt.",
        "severity MAE",
        "90% coverage",
    ):
        table.add_column(col)
    for g in result["grid"]:
        table.add_row(
            f"stuck grid, {g['profile']}",
            str(g["windows"]),
            f"{g['part_accuracy']:.3f}",
            f"{g['mode_accuracy']:.3f}",
            f"{g['set_accuracy']:.3f}",
            f"{g['severity_mae_deg']:.3f} deg",
            f"{g['interval_coverage']:.3f}",
        )
    r = result["random"]
    table.add_row(
        "all modes, random profiles",
        str(r["windows"]),
        f"{r['part_accuracy']:.3f}",
        f"{r['exact_accuracy']:.3f}",
        f"{r['set_accuracy']:.3f}",
        "per mode (JSON)",
        f"{r['interval_coverage']:.3f}",
    )
    b = result["baseline"]
    table.add_row(
        "paper-style sigmoid outputs",
        str(r["windows"]),
        f"{b['sigmoid_output_part_accuracy']:.3f}",
        f"{b['sigmoid_output_exact_accuracy']:.3f}",
        "-",
        "-",
        "-",
    )
    table.add_row(
        "baseline: sklearn MLP",
        str(r["windows"]),
        f"{b['part_accuracy']:.3f}",
        f"{b['exact_accuracy']:.3f}",
        "-",
        "-",
        "-",
    )
    con.print(table)
    w, n = result["withheld"], result["none"]
    con.print(
        f"withheld {w['mode']}: called unknown {w['unknown_rate']:.3f}; known faults called "
        f"unknown {w['known_called_unknown']:.3f}; fault-free runs alarming "
        f"{n['alarm_rate']:.3f} (target {n['target']:g})"
    )
