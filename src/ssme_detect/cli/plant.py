"""Your own plant: ``identify --data``, ``calibrate`` and ``detect`` on CSV / Parquet records.

A data folder holds one CSV (or Parquet) file per run with the same columns; time in
``t_s`` unless ``--time-column`` says otherwise; the sample interval is taken from the data
unless ``--dt`` is given. The commands are :mod:`ssme_detect.workflow`'s functions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import JsonOpt, QuietOpt, choice, console, emit, session
from ssme_detect.core.artefact import SUFFIX, check_artefact_path
from ssme_detect.core.errors import ConfigError, describe

DataOpt = Annotated[
    Path, typer.Option("--data", help="A folder of CSV/Parquet files (one per run), or one file.")
]
TimeOpt = Annotated[str, typer.Option("--time-column", help="The time column [s].")]
DtOpt = Annotated[
    float | None,
    typer.Option("--dt", help="Sample interval [s] (default: the data's own); resamples if given."),
]
SamplesOpt = Annotated[
    str | None,
    typer.Option(
        "--samples",
        help="FIRST:LAST sample range scored in every record (negative counts from the end).",
    ),
]


def parse_samples(text: str | None) -> tuple[int, int] | None:
    """``"FIRST:LAST"`` (either may be empty) as a pair; ConfigError naming ``--samples``."""
    if text is None:
        return None
    first, sep, last = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return (int(first) if first.strip() else 0, int(last) if last.strip() else 0)
    except ValueError:
        raise ConfigError(
            f"--samples must be FIRST:LAST with integers (e.g. 100:2000 or 100:); got "
            f"{describe(text)}"
        ) from None


def identify_plant(
    *,
    data: Path,
    inputs: str | None,
    outputs: str | None,
    out: Path,
    indices: str,
    max_index: int,
    time_column: str,
    dt: float | None,
    json_path: Path | None,
    quiet: bool,
) -> None:
    """``identify --data``: a stable alpha-canonical model of the user's plant, one file."""
    from ssme_detect.cli.identify import _parse_indices
    from ssme_detect.workflow import identify_records, read_records
    from ssme_detect.workflow.records import describe_records

    if outputs is None:
        raise ConfigError("--outputs must name the output columns, e.g. --outputs C,D")
    if inputs is None:
        raise ConfigError("--inputs must name the input columns, or be '' for a time series")
    check_artefact_path("--out", out)
    with session(quiet, files={"--out": out, "--json": json_path}, inputs={"--data": data}) as rep:
        if rep is not None:
            rep.stage(f"reading {data}")
        records = read_records(data, inputs=inputs, outputs=outputs, time_column=time_column, dt=dt)
        if rep is not None:
            rep.stage(f"identifying from {records.n_runs} runs ({records.dt:g} s)")
        pm = identify_records(records, indices=_parse_indices(indices), max_index=max_index)
        pm.save(out)
        result = {
            "model_file": str(out),
            "indices": list(pm.model.structure.indices),
            "search": pm.search,
            "spectral_radius": pm.spectral_radius,
            "ridge": pm.ridge,
            "nrmse": dict(zip(pm.outputs, pm.nrmse.tolist(), strict=True)),
            "fingerprint": pm.fingerprint(),
            "records": describe_records(records),
        }
        emit(json_path, result, {"command": "identify", "data": str(data), "indices": indices})
    console().print(
        f"model of {len(pm.outputs)} outputs and {len(pm.inputs)} inputs, indices "
        f"{pm.model.structure.indices} ({pm.search}), spectral radius {pm.spectral_radius:.3f}, "
        f"one-step NRMSE mean {float(pm.nrmse.mean()):.3g}; written to {out}"
    )


@app.command()
def calibrate(
    model: Annotated[Path, typer.Option("--model", help=f"The plant model ({SUFFIX}).")],
    data: DataOpt,
    out: Annotated[Path, typer.Option("--out", help=f"Where to write the detector ({SUFFIX}).")],
    detector: Annotated[
        str, typer.Option("--detector", help="chi2, mewma, cusum (one per output) or glr.")
    ] = "chi2",
    rate: Annotated[float, typer.Option("--rate", help="Target false-alarm rate.")] = 0.01,
    per: Annotated[
        str, typer.Option("--per", help="The rate per 'sample' or per 'hour'.")
    ] = "sample",
    samples: SamplesOpt = None,
    residual: Annotated[
        str, typer.Option("--residual", help="'filter' (eq. 11) or 'model' (eq. 12).")
    ] = "filter",
    lam: Annotated[float, typer.Option("--lam", help="MEWMA smoothing in (0, 1].")] = 0.2,
    shift: Annotated[
        float, typer.Option("--shift", help="CUSUM step [standard deviations].")
    ] = 1.0,
    window: Annotated[int, typer.Option("--window", help="GLR window [samples].", min=1)] = 20,
    time_column: TimeOpt = "t_s",
    dt: DtOpt = None,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Calibrate a detector on normal records to a false-alarm rate per sample or per hour."""
    from ssme_detect.workflow import DETECTORS, calibrate_records, load_plant_model

    choice("--detector", detector, DETECTORS)
    choice("--per", per, ("sample", "hour"))
    choice("--residual", residual, ("filter", "model"))
    window_range = parse_samples(samples)
    check_artefact_path("--out", out)
    with session(
        quiet,
        files={"--out": out, "--json": json_path},
        inputs={"--data": data, "--model": model},
    ) as rep:
        pm = load_plant_model(model)
        records = pm.read_records(data, time_column=time_column, dt=dt)
        if rep is not None:
            rep.stage(f"calibrating {detector} on {records.n_runs} runs")
        det = calibrate_records(
            pm,
            records,
            detector=detector,
            rate=rate,
            per=per,
            samples=window_range,
            residual=residual,
            lam=lam,
            shift=shift,
            window=window,
        )
        det.save(out)
        emit(
            json_path,
            {
                "detector_file": str(out),
                "detector": detector,
                "residual": residual,
                **det.calibration,
            },
            {"command": "calibrate", "model": str(model), "data": str(data), "detector": detector},
        )
    c = det.calibration
    console().print(
        f"{detector} threshold {c['threshold']:.6g}: {c['alarms']} alarms where {c['allowed']} are "
        f"allowed ({rate:g} per {per}); written to {out}"
    )


@app.command()
def detect(
    model: Annotated[Path, typer.Option("--model", help=f"The plant model ({SUFFIX}).")],
    detector: Annotated[
        Path, typer.Option("--detector", help=f"The calibrated detector ({SUFFIX}).")
    ],
    data: DataOpt,
    json_path: Annotated[
        Path, typer.Option("--json", help="Where to write the alarms of every run.")
    ],
    samples: SamplesOpt = None,
    residuals: Annotated[
        Path | None,
        typer.Option("--residuals", help="A folder for each run's residuals (CSV)."),
    ] = None,
    time_column: TimeOpt = "t_s",
    dt: DtOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Run a calibrated detector on test records; write the alarms (and residuals)."""
    from ssme_detect.workflow import (
        detect_records,
        load_plant_detector,
        load_plant_model,
    )
    from ssme_detect.workflow.detection import write_residuals

    window_range = parse_samples(samples)
    with session(
        quiet,
        files={"--json": json_path},
        folders={"--residuals": residuals},
        inputs={"--data": data, "--model": model, "--detector": detector},
    ):
        pm = load_plant_model(model)
        pd_ = load_plant_detector(detector)
        records = pm.read_records(data, time_column=time_column, dt=dt)
        runs, res = detect_records(pm, pd_, records, samples=window_range)
        if residuals is not None:
            write_residuals(residuals, runs, res, pm.outputs)
        emit(
            json_path,
            {"runs": [r.to_json() for r in runs], "detector": pd_.kind, "residual": pd_.residual},
            {
                "command": "detect",
                "model": str(model),
                "detector": str(detector),
                "data": str(data),
            },
        )
    con = console()
    for r in runs:
        first = "-" if r.first_alarm is None else str(r.first_alarm)
        con.print(
            f"{r.name}: {len(r.alarms)} alarms, first at sample {first}, "
            f"fraction {r.alarm_fraction:.4f}"
        )
