"""The ``ssme-detect`` command line.

Every command takes ``--json PATH`` and writes its machine-readable result there:
strict JSON (missing values are null) with a ``provenance`` block (package version,
command, seed, configuration and its hash). Errors on bad input print one line,
``error: ...``, and exit with status 2; no partial output file is left behind.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar, cast

import typer

from . import __version__
from .errors import SSMEDetectError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    help="Model-based fault detection and diagnosis for the Space Shuttle Main Engine.",
)

JsonOpt = Annotated[
    Path | None, typer.Option("--json", help="Write the machine-readable result to this file.")
]
F = TypeVar("F", bound=Callable[..., Any])


def _emit(
    json_path: Path | None, result: dict[str, Any], config: dict[str, Any], seed: int | None = None
) -> None:
    from .fileio import provenance, write_json

    if json_path is not None:
        write_json(json_path, {**result, "provenance": provenance(config, seed)})


def _console() -> Any:
    from rich.console import Console

    return Console()


def _print_version(value: bool) -> None:
    if value:
        typer.echo(__version__)
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", is_eager=True, callback=_print_version
        ),
    ] = False,
) -> None:
    """Model-based fault detection and diagnosis for the Space Shuttle Main Engine."""


@app.command()
def steady(
    power: Annotated[
        float, typer.Option(help="Chamber pressure request, % of rated power.")
    ] = 104.5,
    mr: Annotated[float, typer.Option(help="Mixture ratio request (O/F).")] = 6.03,
    json_path: JsonOpt = None,
) -> None:
    """Trim the engine to a steady Pc and MR and print the operating point."""
    from .engine import EngineModel, trim

    tp = trim(EngineModel(), power, mr)
    result: dict[str, Any] = {
        "power_pct": power,
        "mr_request": mr,
        **tp.outputs,
        "opov_deg": tp.opov_deg,
        "fpov_deg": tp.fpov_deg,
    }
    _emit(json_path, result, {"command": "steady", "power": power, "mr": mr})
    con = _console()
    for k in (
        "pc_psia",
        "mr",
        "s_hpft_rpm",
        "s_hpot_rpm",
        "p_fpb_psia",
        "p_opb_psia",
        "t_fpb_k",
        "t_opb_k",
        "flow_total_lbs",
        "opov_deg",
        "fpov_deg",
    ):
        con.print(f"{k:16s} {result[k]:12.3f}")


@app.command()
def simulate(
    profile: Annotated[str, typer.Option(help="paper | flight | steady")] = "paper",
    fault: Annotated[
        list[str] | None,
        typer.Option("--fault", help="<mode>:<args>[@<onset s>]; repeatable. See `faults`."),
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Write the run as CSV here.")] = None,
    power: Annotated[float | None, typer.Option(help="Power (% RPL) for --profile steady.")] = None,
    mr: Annotated[float | None, typer.Option(help="MR for --profile steady.")] = None,
    duration: Annotated[float | None, typer.Option(help="Run length [s].")] = None,
    dt: Annotated[float, typer.Option(help="Sample interval [s].")] = 0.04,
    inputs: Annotated[
        Path | None, typer.Option(help="CSV of t_s, opov_cmd_deg, fpov_cmd_deg to replay.")
    ] = None,
    noise: Annotated[str, typer.Option(help="none | default")] = "default",
    mode: Annotated[str | None, typer.Option(help="replay | closed (request profiles)")] = None,
    seed: Annotated[int, typer.Option(help="Noise seed.")] = 0,
    json_path: JsonOpt = None,
) -> None:
    """Simulate one run, nominal or with faults, and write it as CSV."""
    from .engine import CommandHistory
    from .engine import simulate as _simulate
    from .errors import ConfigError

    if noise not in ("none", "default"):
        raise ConfigError(f"--noise must be 'none' or 'default'; got {noise!r}")
    prof: Any = CommandHistory.from_csv(inputs) if inputs is not None else profile
    if inputs is None and profile not in ("paper", "flight", "steady"):
        raise ConfigError(f"--profile must be paper, flight or steady; got {profile!r}")
    run = _simulate(
        prof,
        fault or [],
        mode=cast(Any, mode),
        power=power,
        mr=mr,
        duration=duration,
        dt=dt,
        noise=noise,
        seed=seed,
    )
    if out is not None:
        run.to_csv(out)
    summary = {
        "n_samples": run.n_samples,
        "dt_s": run.dt,
        "columns": list(run.columns),
        "meta": dict(run.meta),
        "out": str(out) if out is not None else None,
        "final": {c: float(run[c][-1]) for c in ("pc_psia", "mr", "s_hpft_rpm", "s_hpot_rpm")},
    }
    _emit(
        json_path,
        summary,
        {
            "command": "simulate",
            "profile": profile,
            "faults": fault or [],
            "power": power,
            "mr": mr,
            "duration": duration,
            "dt": dt,
            "inputs": str(inputs) if inputs else None,
            "noise": noise,
            "mode": mode,
        },
        seed,
    )
    con = _console()
    con.print(
        f"{run.n_samples} samples of {len(run.columns)} columns" + (f" -> {out}" if out else "")
    )
    for f in run.meta["faults"]:
        con.print(
            f"  {f['spec']}: onset {f['onset_s']:g} s, binds at "
            + (f"{f['bind_s']:g} s" if f["bind_s"] is not None else "never")
        )


@app.command()
def faults(json_path: JsonOpt = None) -> None:
    """List every fault mode with its arguments and units."""
    from .engine import FAULT_MODES

    rows = [
        {
            "mode": m.name,
            "usage": m.usage,
            "sensor": m.sensor,
            "description": m.description,
            "args": [{"name": a.name, "unit": a.unit, "min": a.lo, "max": a.hi} for a in m.args],
        }
        for m in FAULT_MODES.values()
    ]
    _emit(json_path, {"modes": rows}, {"command": "faults"})
    con = _console()
    for r in rows:
        con.print(f"{r['usage']:48s} {r['description']}")


@app.command("step-response")
def step_response_cmd(
    power: Annotated[float, typer.Option(help="Operating point, % of rated power.")] = 104.5,
    mr: Annotated[float, typer.Option(help="Operating point mixture ratio.")] = 6.03,
    json_path: JsonOpt = None,
) -> None:
    """Time constants of the linearised engine and open-loop valve step responses."""
    from .engine import EngineModel, linearize, step_response

    model = EngineModel()
    lin = linearize(model, power, mr)
    steps = {v: step_response(model, power, mr, v) for v in ("opov", "fpov")}
    result: dict[str, Any] = {
        "power_pct": power,
        "mr": mr,
        "time_constants_s": [float(t) for t in lin.time_constants()],
        "steps": {
            v: {"step_deg": s.step_deg, "gain_per_deg": s.gain, "t63_s": s.t63_s}
            for v, s in steps.items()
        },
    }
    _emit(json_path, result, {"command": "step-response", "power": power, "mr": mr})
    con = _console()
    con.print("time constants [s]: " + ", ".join(f"{t:.4f}" for t in result["time_constants_s"]))
    for v, s in steps.items():
        for k in s.gain:
            con.print(f"{v} step -> {k:12s} gain {s.gain[k]:10.4f}/deg  t63 {s.t63_s[k]:.3f} s")


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for figures.")] = Path("demo-output"),
    json_path: JsonOpt = None,
) -> None:
    """The six training faults, the paper's two tests, and the diagnosis level on new faults."""
    import numpy as np

    from .engine import Scenario, parse_faults, simulate_batch
    from .plots import plot_runs

    specs = [
        "opov-stuck:45",
        "opov-stuck:47",
        "opov-stuck:50",
        "fpov-stuck:53",
        "fpov-stuck:57",
        "fpov-stuck:59.5",
    ]
    out.mkdir(parents=True, exist_ok=True)
    batch = simulate_batch(
        [Scenario("paper", (), seed=0)]
        + [Scenario("paper", parse_faults(s), seed=i + 1) for i, s in enumerate(specs)]
    )
    runs = list(batch)
    fig = plot_runs(
        runs,
        ["nominal", *specs],
        out / "paper_profile_faults.png",
        title="paper profile: nominal and the six training faults (open-loop replay)",
    )
    nominal = runs[0]
    rows = []
    for spec, run in zip(specs, runs[1:], strict=True):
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
    _emit(json_path, {"runs": rows, "figures": [str(fig)]}, {"command": "demo", "out": str(out)})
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
    con = _console()
    con.print(table)
    con.print(f"figure: {fig}")
    _reproduce_table(_run_reproduce(out / "reproduce", 0, None, con), con)
    _run_diagnose(_DEMO_FAULTS, "corner-sweep-a", 0, con)


def _run_reproduce(out: Path, seed: int, json_path: Path | None, con: Any) -> dict[str, Any]:
    from .reproduce import PaperSettings, reproduce

    settings = PaperSettings(seed=seed)
    result = reproduce(out, settings, progress=lambda m: con.print(f"[dim]{m}[/dim]"))
    _emit(json_path, result, {"command": "reproduce", "out": str(out), "seed": seed}, seed)
    return result


def _reproduce_table(result: dict[str, Any], con: Any) -> None:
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
    seed: Annotated[int, typer.Option(help="Seed of the networks and the sensor noise.")] = 0,
    json_path: JsonOpt = None,
) -> None:
    """The paper's whole pipeline: engine, linked model, residuals, training, two tests."""
    con = _console()
    _reproduce_table(_run_reproduce(out, seed, json_path, con), con)


_DEMO_FAULTS = (
    "opov-stuck:47.3@2.2",
    "fpov-stuck:56.1@1.7",
    "sensor-bias:pc_psia:40@3",
    "hpot-efficiency:0.05@2.5",
    "ox-leak:0.02@2",
)


@app.command()
def diagnose(
    fault: Annotated[
        list[str] | None,
        typer.Option("--fault", help="<mode>:<args>@<onset s>, one run each; repeatable."),
    ] = None,
    profile: Annotated[
        str, typer.Option(help="corner-sweep-a | corner-sweep-b (18 s each)")
    ] = "corner-sweep-a",
    seed: Annotated[int, typer.Option(help="Sensor-noise seed of the first run.")] = 0,
    json_path: JsonOpt = None,
) -> None:
    """Simulate faults (and one fault-free run) and diagnose them with the diagnosis level."""
    con = _console()
    result = _run_diagnose(tuple(fault) if fault else _DEMO_FAULTS, profile, seed, con)
    _emit(json_path, result, {"command": "diagnose", "profile": profile, "seed": seed}, seed)


def _run_diagnose(faults: tuple[str, ...], profile: str, seed: int, con: Any) -> dict[str, Any]:
    import warnings

    from .diagnose import DiagnoserSettings, default_diagnoser
    from .engine import Scenario, parse_faults, simulate_batch
    from .errors import ConfigError
    from .ident.linked import ExtrapolationWarning
    from .pipeline import engine_residuals
    from .scenarios import corner_sweeps

    duration = DiagnoserSettings().duration
    sweeps = {p.name: p for p in corner_sweeps(duration)}
    if profile not in sweeps:
        raise ConfigError(f"profile must be one of {list(sweeps)}; got {profile!r}")
    prof = sweeps[profile]
    specs = [parse_faults(f) for f in faults]  # bad specs fail before any training
    say = lambda m: con.print(f"[dim]{m}[/dim]")  # noqa: E731
    diag = default_diagnoser(progress=say)
    scen = [Scenario(prof, (), seed=seed)] + [
        Scenario(prof, f, seed=seed + 1 + i) for i, f in enumerate(specs)
    ]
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
    from rich import box
    from rich.table import Table

    table = Table(title=f"diagnosis level, profile {profile}", box=box.SIMPLE, pad_edge=False)
    for col in ("fault", "diagnosis", "severity [90% interval]", "alarm [s]"):
        table.add_column(col, overflow="fold")
    for name, d in zip(("none", *faults), answers, strict=True):
        sev = "-"
        if d.severity is not None and d.interval is not None:
            sev = f"{d.severity:.3g} [{d.interval[0]:.3g}, {d.interval[1]:.3g}] {d.unit}"
        alt = f" (or {', '.join(d.alternatives)})" if d.alternatives else ""
        if d.label == "unknown" and d.nearest:
            alt = f" (nearest {d.nearest}, extrapolated)"
        alarm = "-" if d.alarm < 0 else f"{d.alarm * dt:.2f}"
        table.add_row(name, d.label + alt, sev, alarm)
    con.print(table)
    return {"profile": profile, "runs": rows}


@app.command()
def diagnosis(
    seed: Annotated[int, typer.Option(help="Seed of every draw and network.")] = 0,
    n_train: Annotated[int, typer.Option(help="Training runs per fault mode.")] = 120,
    n_calibration: Annotated[int, typer.Option(help="Calibration runs per mode.")] = 50,
    n_test: Annotated[int, typer.Option(help="Test runs per mode (random profiles).")] = 40,
    n_grid: Annotated[int, typer.Option(help="Grid runs per valve and profile.")] = 20,
    json_path: JsonOpt = None,
) -> None:
    """Train the diagnosis level on every fault mode and measure it on fresh faults."""
    from .diagnose import DiagnoserSettings
    from .diagnosis_report import diagnosis_report
    from .pipeline import default_linked_model

    con = _console()
    say = lambda m: con.print(f"[dim]{m}[/dim]")  # noqa: E731
    settings = DiagnoserSettings(seed=seed, n_train=n_train, n_calibration=n_calibration)
    result = diagnosis_report(
        default_linked_model(progress=say), settings, n_test=n_test, n_grid=n_grid, progress=say
    )
    config = {"command": "diagnosis", "seed": seed, "n_train": n_train,
              "n_calibration": n_calibration, "n_test": n_test, "n_grid": n_grid}  # fmt: skip
    _emit(json_path, result, config, seed)
    _diagnosis_table(result, con)


def _diagnosis_table(result: dict[str, Any], con: Any) -> None:
    from rich import box
    from rich.table import Table

    table = Table(title="diagnosis level on fresh faults", box=box.SIMPLE, pad_edge=False)
    for col in ("test", "windows", "part acc.", "mode acc.", "mode or alt.", "severity MAE",
                "90% coverage"):  # fmt: skip
        table.add_column(col)
    for g in result["grid"]:
        table.add_row(
            f"stuck grid, {g['profile']}", str(g["windows"]), f"{g['part_accuracy']:.3f}",
            f"{g['mode_accuracy']:.3f}", f"{g['set_accuracy']:.3f}",
            f"{g['severity_mae_deg']:.3f} deg",
            f"{g['interval_coverage']:.3f}",
        )  # fmt: skip
    r = result["random"]
    table.add_row(
        "all modes, random profiles", str(r["windows"]), f"{r['part_accuracy']:.3f}",
        f"{r['exact_accuracy']:.3f}", f"{r['set_accuracy']:.3f}", "per mode (JSON)",
        f"{r['interval_coverage']:.3f}",
    )  # fmt: skip
    b = result["baseline"]
    table.add_row(
        "paper-style sigmoid outputs", str(r["windows"]),
        f"{b['sigmoid_output_part_accuracy']:.3f}", f"{b['sigmoid_output_exact_accuracy']:.3f}",
        "-", "-", "-",
    )  # fmt: skip
    table.add_row(
        "baseline: sklearn MLP", str(r["windows"]), f"{b['part_accuracy']:.3f}",
        f"{b['exact_accuracy']:.3f}", "-", "-", "-",
    )  # fmt: skip
    con.print(table)
    w, n = result["withheld"], result["none"]
    con.print(
        f"withheld {w['mode']}: called unknown {w['unknown_rate']:.3f}; known faults called "
        f"unknown {w['known_called_unknown']:.3f}; fault-free runs alarming "
        f"{n['alarm_rate']:.3f} (target {n['target']:g})"
    )


def _parse_indices(text: str) -> tuple[int, ...] | None:
    from .errors import ConfigError

    if text == "auto":
        return None
    try:
        out = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(
            f"--indices must be 'auto' or comma-separated integers like 1,1,1,1; got {text!r}"
        ) from None
    if any(v < 1 for v in out):
        raise ConfigError(f"--indices must be integers >= 1; got {text!r}")
    return out


@app.command()
def identify(
    out: Annotated[
        Path,
        typer.Option(help="Where to write the linked model (.json; arrays go beside it as .npz)."),
    ],
    indices: Annotated[
        str,
        typer.Option(help="Observability indices, e.g. 1,1,1,1, or auto (selected from the data)."),
    ] = "auto",
    figures: Annotated[
        Path | None, typer.Option(help="Folder for the Fig. 2-3 PNGs (default: beside --out).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the excitation.")] = 0,
    json_path: JsonOpt = None,
) -> None:
    """Identify the 25 point models, link them, validate, and save the linked model."""
    import time

    from .cache import cache_dir, cache_key
    from .engine import EngineModel, paper_profile
    from .engine.plant import PAPER_OUTPUTS
    from .errors import ConfigError
    from .identification import IdentificationSettings, evaluate_on_profile, identify_ssme
    from .plots import plot_model_comparison

    if out.suffix != ".json":
        raise ConfigError(f"--out must end in .json; got {str(out)!r}")
    if not out.parent.exists():
        raise ConfigError(f"--out folder {str(out.parent)!r} does not exist")
    settings = IdentificationSettings(indices=_parse_indices(indices), seed=seed)
    con = _console()
    t0 = time.perf_counter()
    model = EngineModel()
    res = identify_ssme(settings, model, progress=lambda m: con.print(f"[dim]{m}[/dim]"))
    fig_dir = figures if figures is not None else out.parent
    fig_dir.mkdir(parents=True, exist_ok=True)
    paper = evaluate_on_profile(res.linked, paper_profile(), model, res.global_model)
    figs = []
    for ev, tag in ((paper, "paper"), (res.validation, "validation")):
        for name, chans in (("fig2", (0, 1)), ("fig3", (2, 3))):
            idx = list(chans)
            figs.append(
                str(
                    plot_model_comparison(
                        ev.t_s,
                        ev.y[:, idx],
                        ev.y_model[:, idx],
                        ev.y_filter[:, idx],
                        [PAPER_OUTPUTS[i] for i in idx],
                        fig_dir / f"{name}_{tag}.png",
                        title=f"linked model and filter vs the nonlinear engine ({tag} profile)",
                    )
                )
            )
    json_file, npz_file = res.linked.save(out)
    cached: Path | None = None
    try:
        cached = cache_dir() / (cache_key("linked", settings.to_dict()) + ".json")
        res.linked.save(cached)
    except OSError as exc:  # the cache is a convenience: never lose the result over it
        con.print(f"[yellow]warning: could not write the cache ({exc})[/yellow]")
        cached = None
    elapsed = time.perf_counter() - t0
    sel = res.selection
    result = {
        "nrmse": res.validation.nrmse,
        "nrmse_paper_profile": paper.nrmse,
        "n_point_models": len(res.fits),
        "indices": list(res.indices),
        "selected_indices": list(sel.best) if sel is not None else None,
        "index_scores": {",".join(map(str, k)): v for k, v in sel.scores.items()}
        if sel is not None
        else None,
        "ridge": res.extra["ridge"],
        "excitation_amplitude_deg": settings.amplitude_deg,
        "tuning_command_deviation_deg": res.extra["tuning_command_deviation_deg"],
        "regression": [
            {k: d[k] for k in ("name", "r2", "adj_r2", "loo_rmse", "value_std", "jarque_bera_p")}
            for d in res.linked.diagnostics
        ],
        "ridge_scores": res.extra["ridge_scores"],
        "comparison": res.extra["comparison"],
        "global_linear_order": res.global_model.order,
        "global_linear_order_scores": res.global_order_scores,
        "model_files": [str(json_file), str(npz_file)],
        "cache": str(cached) if cached is not None else None,
        "figures": figs,
        "elapsed_s": elapsed,
    }
    _emit(json_path, result, {"command": "identify", **settings.to_dict()}, seed)
    con.print(
        f"{len(res.fits)} point models, indices {res.indices} (data select "
        f"{sel.best if sel else '-'}), global N4SID order {res.global_model.order}"
    )
    for kind, vals in res.validation.nrmse.items():
        con.print(f"  NRMSE {kind:14s} " + "  ".join(f"{k} {v:.4f}" for k, v in vals.items()))
    con.print(f"saved {json_file} and {npz_file} in {elapsed:.1f} s")


@app.command()
def benchmark(
    quick: Annotated[
        bool, typer.Option("--quick/--full", help="The quick campaign or the full one.")
    ] = True,
    seed: Annotated[int, typer.Option(help="Campaign seed (onsets, magnitudes, noise).")] = 0,
    report: Annotated[
        Path | None, typer.Option(help="Folder for the Markdown table and the plots.")
    ] = None,
    jobs: Annotated[int, typer.Option(help="joblib workers (-1: every core).")] = -1,
    scheduler: Annotated[
        str | None,
        typer.Option(help="Run on Dask: 'local:N' (a local cluster of N workers) or tcp://..."),
    ] = None,
    progress: Annotated[bool, typer.Option(help="Show progress bars.")] = True,
    json_path: JsonOpt = None,
) -> None:
    """Compare every detector at one false-alarm rate on simulated faults, with the oracle."""
    from .bench.benchmark import run_benchmark
    from .bench.campaign import CampaignSettings
    from .bench.report import markdown_table, write_report
    from .errors import ConfigError

    if report is not None and report.exists() and not report.is_dir():
        raise ConfigError(f"--report must be a folder; got the file {str(report)!r}")
    settings = CampaignSettings.quick(seed) if quick else CampaignSettings.full(seed)
    result = run_benchmark(settings, n_jobs=jobs, scheduler=scheduler, progress=progress)
    doc = result.to_dict()
    config = {"command": "benchmark", "campaign": settings.name, "seed": seed}
    _emit(json_path, doc, config, seed)
    if report is not None:
        write_report(result, report)
    typer.echo(markdown_table(doc))


def _pairs(text: str | None, what: str) -> dict[str, str]:
    from .errors import ConfigError

    out: dict[str, str] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, sep, val = item.partition("=")
        if not sep or not key.strip() or not val.strip():
            raise ConfigError(f"{what} must be comma-separated NAME=VALUE pairs; got {item!r}")
        out[key.strip()] = val.strip()
    return out


@app.command()
def gap(
    real: Annotated[
        Path, typer.Option(help="Real runs: a CSV, a folder of CSVs, or a Parquet file.")
    ],
    sim: Annotated[Path | None, typer.Option(help="Paired simulated runs (same layout).")] = None,
    model: Annotated[
        str | None, typer.Option(help="A model to re-run: 'engine' or 'linked:PATH'.")
    ] = None,
    inputs: Annotated[str, typer.Option(help="Input columns, comma-separated.")] = (
        "opov_cmd_deg,fpov_cmd_deg"
    ),
    outputs: Annotated[str, typer.Option(help="Output columns, comma-separated.")] = (
        "pc_psia,mr,s_hpft_rpm,s_hpot_rpm"
    ),
    rename: Annotated[str | None, typer.Option(help="FILE_NAME=NAME,... column renames.")] = None,
    units: Annotated[
        str | None, typer.Option(help="COLUMN=FILE_UNIT:MODEL_UNIT,... e.g. pc_psia=kPa:psia.")
    ] = None,
    dt: Annotated[float, typer.Option(help="The model's sample interval [s].")] = 0.04,
    region: Annotated[str | None, typer.Option(help="Output whose bins define regions.")] = None,
    max_leftover: Annotated[
        float,
        typer.Option(
            help="Largest share of the gap an explanation may leave (sensor-lag: at most "
            "0.05; sensor-bias, sensor-gain, delay: none beyond the noise)."
        ),
    ] = 0.2,
    report: Annotated[Path | None, typer.Option(help="Folder for gap.md and the plots.")] = None,
    json_path: JsonOpt = None,
) -> None:
    """Diagnose the sim-to-real gap: where it lies, which effect causes it, how far it shrinks.

    --rename and --units describe the real files; paired --sim files use the model's names
    and units.
    """
    from .engine.sensors import DEFAULT_NOISE
    from .errors import ConfigError
    from .gap.diagnosis import diagnose_gap
    from .gap.intake import read_runs
    from .gap.report import gap_markdown, write_gap_report
    from .gap.simulators import model_simulator

    if (sim is None) == (model is None):
        raise ConfigError("give exactly one of --sim (paired runs) or --model (a model to re-run)")
    if report is not None and report.exists() and not report.is_dir():
        raise ConfigError(f"--report must be a folder; got the file {str(report)!r}")
    if model is not None and model != "engine" and not model.startswith("linked:"):
        raise ConfigError(f"--model must be 'engine' or 'linked:PATH'; got {model!r}")
    if not 0 < max_leftover <= 1:  # before reading anything
        raise ConfigError(f"max_leftover must be in (0, 1]; got {max_leftover!r}")
    ins = tuple(c.strip() for c in inputs.split(",") if c.strip())
    outs = tuple(c.strip() for c in outputs.split(",") if c.strip())
    conv = {}
    for col, spec in _pairs(units, "--units").items():
        a, sep, b = spec.partition(":")
        if not sep:
            raise ConfigError(f"--units entries must be COLUMN=FILE_UNIT:MODEL_UNIT; got {spec!r}")
        conv[col] = (a, b)
    real_runs = read_runs(
        real, inputs=ins, outputs=outs, dt=dt, rename=_pairs(rename, "--rename"), units=conv
    )
    noise = {c: DEFAULT_NOISE[c] ** 2 for c in outs if c in DEFAULT_NOISE}
    if model is not None:
        simulator, is_engine = model_simulator(model, real_runs)
        result = diagnose_gap(real_runs, simulator=simulator, engine=is_engine, noise_var=noise,
                              region=region, max_leftover=max_leftover)  # fmt: skip
    else:  # exactly one of --sim and --model was checked above
        # --rename and --units describe the real files; the simulated ones are the model's
        sim_runs = read_runs(cast(Path, sim), inputs=ins, outputs=outs, dt=dt)
        result = diagnose_gap(real_runs, sim=sim_runs, noise_var=noise, region=region,
                              max_leftover=max_leftover)  # fmt: skip
    doc = result.to_dict()
    doc["intake"] = real_runs.report
    config = {"command": "gap", "real": str(real), "sim": None if sim is None else str(sim),
              "model": model, "inputs": list(ins), "outputs": list(outs), "dt": dt}  # fmt: skip
    _emit(json_path, doc, config)
    if report is not None:
        write_gap_report(result, report)
    typer.echo(gap_markdown(doc))


@app.command("gap-trials")
def gap_trials_cmd(
    n: Annotated[int, typer.Option(help="Number of trials (hidden effects).")] = 50,
    seed: Annotated[int, typer.Option(help="Campaign seed (effects, magnitudes, profiles).")] = 0,
    jobs: Annotated[int, typer.Option(help="joblib workers (-1: every core).")] = -1,
    report: Annotated[Path | None, typer.Option(help="Folder for trials.md.")] = None,
    json_path: JsonOpt = None,
) -> None:
    """The blind check of `gap`: hidden effects made inside the engine, diagnosed, scored."""
    from .errors import ConfigError
    from .gap.report import trials_markdown
    from .gap.trials import gap_trials

    if report is not None and report.exists() and not report.is_dir():
        raise ConfigError(f"--report must be a folder; got the file {str(report)!r}")
    if not (jobs == -1 or jobs >= 1):
        raise ConfigError(f"--jobs must be -1 or an integer >= 1; got {jobs}")
    import os

    workers = (os.cpu_count() or 1) if jobs == -1 else jobs
    doc = gap_trials(n, seed, n_jobs=workers)
    _emit(json_path, doc, {"command": "gap-trials", "n": n, "seed": seed}, seed)
    text = trials_markdown(doc)
    if report is not None:
        from .fileio import atomic_write

        report.mkdir(parents=True, exist_ok=True)
        atomic_write(report / "trials.md", lambda fh: fh.write(text))
    typer.echo(text)


@app.command("gap-downstream")
def gap_downstream_cmd(
    seed: Annotated[int, typer.Option(help="Seed of the runs, noise and networks.")] = 0,
    jobs: Annotated[int, typer.Option(help="joblib workers (-1: every core).")] = -1,
    json_path: JsonOpt = None,
) -> None:
    """What the gap's correction does for the detector's false alarms and the classifier."""
    import os

    from joblib import Parallel, delayed

    from .errors import ConfigError
    from .gap.downstream import DEFAULT_STUDY, downstream_study
    from .gap.report import downstream_markdown

    if not (jobs == -1 or jobs >= 1):
        raise ConfigError(f"--jobs must be -1 or an integer >= 1; got {jobs}")
    workers = (os.cpu_count() or 1) if jobs == -1 else jobs
    studies = Parallel(n_jobs=workers)(
        delayed(downstream_study)(h, seed=seed) for h in DEFAULT_STUDY
    )
    _emit(json_path, {"studies": studies}, {"command": "gap-downstream", "seed": seed}, seed)
    typer.echo(downstream_markdown(studies))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning package errors into one-line messages."""
    try:
        # standalone mode: click reports usage errors itself and exits with status 2
        app(args=argv, standalone_mode=True, prog_name="ssme-detect")
    except SSMEDetectError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
