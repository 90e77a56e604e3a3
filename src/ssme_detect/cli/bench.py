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
