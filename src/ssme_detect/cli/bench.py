"""``benchmark``: every detector at one false-alarm rate on simulated faults, with the oracle."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import SEED_MAX, JsonOpt, QuietOpt, emit, jobs_of, session
from ssme_detect.core.errors import ConfigError, describe


@app.command()
def benchmark(
    quick: Annotated[
        bool, typer.Option("--quick/--full", help="The quick campaign or the full one.")
    ] = True,
    seed: Annotated[
        int, typer.Option(help="Campaign seed (onsets, magnitudes, noise).", min=0, max=SEED_MAX)
    ] = 0,
    report: Annotated[
        Path | None, typer.Option(help="Folder for the Markdown table and the plots.")
    ] = None,
    jobs: Annotated[int, typer.Option(help="joblib workers (-1: every core).")] = -1,
    scheduler: Annotated[
        str | None,
        typer.Option(help="Run on Dask: 'local:N' (a local cluster of N workers) or tcp://..."),
    ] = None,
    progress: Annotated[
        bool, typer.Option(help="Show progress on standard error (same as not --quiet).")
    ] = True,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Compare every detector at one false-alarm rate on simulated faults, with the oracle."""
    from ssme_detect.bench.benchmark import run_benchmark
    from ssme_detect.bench.campaign import CampaignSettings
    from ssme_detect.bench.report import markdown_table, write_report

    n_jobs = jobs_of("--jobs", jobs)
    if scheduler is not None and not scheduler.startswith(("local:", "tcp://")):
        raise ConfigError(
            f"--scheduler must be 'local:N' or tcp://HOST:PORT; got {describe(scheduler)}"
        )
    settings = CampaignSettings.quick(seed) if quick else CampaignSettings.full(seed)
    with session(quiet or not progress, files={"--json": json_path}, folders={"--report": report}):
        try:
            result = run_benchmark(settings, n_jobs=n_jobs, scheduler=scheduler)
        except ConfigError as exc:  # the library names its argument; say the option
            if str(exc).startswith("scheduler "):
                raise ConfigError(f"--{exc}") from None
            raise
        doc = result.to_dict()
        config = {"command": "benchmark", "campaign": settings.name, "seed": seed}
        emit(json_path, doc, config, seed)
        if report is not None:
            write_report(result, report)
    typer.echo(markdown_table(doc))


def _floats(option: str, text: str) -> list[float]:
    """Comma-separated numbers of ``option``."""
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(
            f"{option} must be numbers, comma-separated; got {describe(text)}"
        ) from None


@app.command("benchmark-plant")
def benchmark_plant(
    model: Annotated[Path, typer.Option(help="The plant model the detectors read (.sdm).")],
    faults: Annotated[
        str,
        typer.Option(
            help="KIND:CHANNEL:SIZE,... step faults, KIND sensor or actuator, e.g. "
            "sensor:p1:0.5,actuator:valve0:1."
        ),
    ],
    noise: Annotated[
        str, typer.Option(help="Sensor noise standard deviation: one value, or one per output.")
    ],
    amplitude: Annotated[
        str,
        typer.Option(help="PRBS level about the operating input: one value, or one per input."),
    ],
    plant: Annotated[
        Path | None,
        typer.Option(help="The process, a plant model (.sdm) [default: --model itself]."),
    ] = None,
    detectors: Annotated[str, typer.Option(help="Detectors, comma-separated.")] = (
        "chi2,mewma,cusum,glr"
    ),
    rate: Annotated[float, typer.Option(help="Target false-alarm rate.")] = 0.01,
    per: Annotated[str, typer.Option(help="The rate per 'sample' or per 'hour'.")] = "sample",
    runs: Annotated[
        int, typer.Option(help="Runs per set (calibration, false alarms, each fault).", min=1)
    ] = 10,
    samples: Annotated[int, typer.Option(help="Samples per run.", min=1)] = 1000,
    horizon: Annotated[
        int, typer.Option(help="Samples from a fault's onset within which an alarm detects it.")
    ] = 20,
    residual: Annotated[str, typer.Option(help="'filter' (eq. 11) or 'model' (eq. 12).")] = (
        "filter"
    ),
    seed: Annotated[
        int, typer.Option(help="Seed of the whole benchmark.", min=0, max=SEED_MAX)
    ] = 0,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Every detector at one false-alarm rate on step faults injected into any plant."""
    from ssme_detect.bench.plant_benchmark import check_faults, per_channel, plant_benchmark
    from ssme_detect.cli._common import choice
    from ssme_detect.workflow import DETECTORS, load_plant_model

    choice("--per", per, ("sample", "hour"))
    choice("--residual", residual, ("filter", "model"))
    kinds = tuple(d.strip() for d in detectors.split(",") if d.strip())
    for d in kinds or ("",):
        choice("--detectors", d, DETECTORS)
    with session(quiet, files={"--json": json_path}, inputs={"--model": model, "--plant": plant}):
        pm = load_plant_model(model)
        process = pm if plant is None else load_plant_model(plant, name="--plant")
        injected = check_faults([f for f in faults.split(",") if f.strip()], pm, name="--faults")
        sd = per_channel(_floats("--noise", noise), pm.outputs, name="--noise")
        amp = per_channel(_floats("--amplitude", amplitude), pm.inputs, name="--amplitude")
        try:
            result = plant_benchmark(
                process,
                pm,
                injected,
                noise_sd=sd,
                amplitude=amp,
                detectors=kinds,
                rate=rate,
                per=per,
                n_runs=runs,
                n_samples=samples,
                horizon=horizon,
                residual=residual,
                seed=seed,
                plant_name="--plant" if plant is not None else "--model",
                model_name="--model",
            )
        except ConfigError as exc:  # the library names its argument; say the option
            text = str(exc)
            for arg, opt in (
                ("n_samples ", "--samples "),
                ("n_runs ", "--runs "),
                ("horizon ", "--horizon "),
                ("rate ", "--rate "),
            ):
                if text.startswith(arg):
                    raise ConfigError(opt + text[len(arg) :]) from None
            raise
        config = {
            "command": "benchmark-plant",
            "model": str(model),
            "plant": str(plant if plant is not None else model),
        }
        emit(json_path, result.to_dict(), config, seed)
    typer.echo(result.markdown())
