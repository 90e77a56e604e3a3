"""The sim-to-real gap from the command line: ``gap``, ``gap-trials``, ``gap-downstream``."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import SEED_MAX, JsonOpt, QuietOpt, emit, jobs_of, pairs, session
from ssme_detect.core.errors import ConfigError, DataError, describe


def _channel_defaults(
    model: str | None,
    path: Path | None,
    inputs: str | None,
    outputs: str | None,
    dt: float | None,
) -> tuple[str, str, float | None]:
    """--inputs, --outputs and --dt as given, else a plant or linked model's, else the
    SSME's names and the data's own interval (None)."""
    if model is not None and model.startswith("plant:") and path is not None:
        from ssme_detect.workflow.model import load_plant_model

        pm = load_plant_model(path, name="--model")
        return (
            ",".join(pm.inputs) if inputs is None else inputs,
            ",".join(pm.outputs) if outputs is None else outputs,
            pm.dt if dt is None else dt,
        )
    if model is not None and model.startswith("linked:") and path is not None and dt is None:
        from ssme_detect.ident.linked import LinkedModel

        try:
            dt = LinkedModel.load(path).dt
        except DataError as exc:  # the saved model's own message, with the option
            raise DataError(f"--model {model!r}: {exc}") from None
    return (
        "opov_cmd_deg,fpov_cmd_deg" if inputs is None else inputs,
        "pc_psia,mr,s_hpft_rpm,s_hpot_rpm" if outputs is None else outputs,
        dt,
    )


def _heldout(text: str) -> str | list[str]:
    """--heldout: one glob pattern, or run names, comma-separated."""
    if any(c in text for c in "*?["):
        return text.strip()
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigError(f"--heldout must name runs or give a pattern; got {describe(text)}")
    return names


def _noise_levels(
    text: str | None, runs: Any, ssme_sd: Mapping[str, float]
) -> dict[str, dict[str, Any]]:
    """The noise SD of each output and where it comes from (given, the SSME's, estimated)."""
    import numpy as np

    from ssme_detect.gap.noise import estimate_noise_sd

    given: dict[str, float] = {}
    if text is not None and text.strip() != "estimate":
        for ch, value in pairs(text, "--noise").items():
            if ch not in runs.outputs:
                raise ConfigError(
                    f"--noise names {ch!r}, which is not among the --outputs {list(runs.outputs)}"
                )
            try:
                sd = float(value)
            except ValueError:
                sd = float("nan")
            if not (sd > 0 and sd < float("inf")):
                raise ConfigError(f"--noise {ch}={value}: a noise SD must be a number > 0")
            given[ch] = sd
    out: dict[str, dict[str, Any]] = {}
    needs = [c for c in runs.outputs if c not in given and not (c in ssme_sd and text is None)]
    estimated = estimate_noise_sd(runs, outputs=needs) if needs else {}
    # a level for the raw records, on a grid they were low-passed onto: what the filter leaves
    factors = [float(r.get("noise_sd_factor", 1.0)) for r in runs.report] or [1.0]
    factor = float(np.median(factors))
    scaled = "" if factor == 1.0 else f", times {factor:.3g} for the anti-alias filter"
    for ch in runs.outputs:
        if ch in given:
            out[ch] = {"sd": given[ch] * factor, "source": f"given (--noise){scaled}"}
        elif ch in ssme_sd and text is None:
            out[ch] = {
                "sd": float(ssme_sd[ch]) * factor,
                "source": f"the SSME's sensor model{scaled}",
            }
        elif estimated[ch].sd > 0:
            how = (
                "estimated from the steady stretches of the real runs"
                if estimated[ch].method == "steady"
                else "estimated from the real runs' second differences (an upper bound where "
                "the signal moves fast between samples)"
            )
            out[ch] = {"sd": estimated[ch].sd, "source": how, "differences": estimated[ch].n}
        else:
            out[ch] = {"sd": None, "source": "not estimable (no sample-to-sample variation)"}
    return out


@app.command()
def gap(
    real: Annotated[
        Path, typer.Option(help="Real runs: a CSV, a folder of CSVs, or a Parquet file.")
    ],
    sim: Annotated[Path | None, typer.Option(help="Paired simulated runs (same layout).")] = None,
    model: Annotated[
        str | None,
        typer.Option(
            help="A model to re-run: 'engine', 'linked:PATH', or 'plant:PATH' (a model of any "
            "plant from `identify --data`)."
        ),
    ] = None,
    inputs: Annotated[
        str | None,
        typer.Option(
            help="Input columns, comma-separated [default: a plant model's inputs, else the "
            "SSME's opov_cmd_deg,fpov_cmd_deg]."
        ),
    ] = None,
    outputs: Annotated[
        str | None,
        typer.Option(
            help="Output columns, comma-separated [default: a plant model's outputs, else "
            "the SSME's pc_psia,mr,s_hpft_rpm,s_hpot_rpm]."
        ),
    ] = None,
    rename: Annotated[str | None, typer.Option(help="FILE_NAME=NAME,... column renames.")] = None,
    units: Annotated[
        str | None, typer.Option(help="COLUMN=FILE_UNIT:MODEL_UNIT,... e.g. pc_psia=kPa:psia.")
    ] = None,
    sim_rename: Annotated[
        str | None, typer.Option(help="FILE_NAME=NAME,... column renames of the --sim files.")
    ] = None,
    time_column: Annotated[str, typer.Option(help="The files' time column.")] = "t_s",
    time_unit: Annotated[
        str, typer.Option(help="Unit of the files' time column: s, ms, us or min.")
    ] = "s",
    dt: Annotated[
        float | None,
        typer.Option(
            help="The grid's sample interval [s]; runs sampled otherwise are resampled "
            "(anti-aliased) onto it [default: a plant or linked model's own, else the data's]."
        ),
    ] = None,
    anti_alias: Annotated[
        bool | None,
        typer.Option(
            "--anti-alias/--no-anti-alias",
            help="Low-pass the outputs before resampling onto a coarser grid [default: when "
            "--dt is given; a grid set by the --sim files or the model interpolates the raw "
            "samples, so white noise stays white, with a warning].",
        ),
    ] = None,
    heldout: Annotated[
        str | None,
        typer.Option(
            help="Held-out runs: names (comma-separated) or one glob pattern [default: every "
            "third run in name order]."
        ),
    ] = None,
    noise: Annotated[
        str | None,
        typer.Option(
            help="Sensor noise SD per output in the raw records, CHANNEL=SD,..., or 'estimate' "
            "[default: the SSME "
            "sensor model for its four channels (not with --model plant:), else estimated "
            "from the real runs]."
        ),
    ] = None,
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
    quiet: QuietOpt = False,
) -> None:
    """Diagnose the sim-to-real gap: where it lies, which effect causes it, how far it shrinks.

    --rename, --units, --time-column and --time-unit describe the real files; paired --sim
    files use the model's units, the same time column and --sim-rename.
    """
    from ssme_detect.core.intake import TIME_UNITS, read_runs
    from ssme_detect.core.progress import stage
    from ssme_detect.core.units import UNITS
    from ssme_detect.engine.sensors import DEFAULT_NOISE
    from ssme_detect.gap.diagnosis import diagnose_gap
    from ssme_detect.gap.report import gap_markdown, write_gap_report
    from ssme_detect.gap.simulators import model_simulator

    if (sim is None) == (model is None):
        raise ConfigError("give exactly one of --sim (paired runs) or --model (a model to re-run)")
    if model is not None and not (
        model == "engine" or model.startswith("linked:") or model.startswith("plant:")
    ):
        raise ConfigError(
            f"--model must be 'engine', 'linked:PATH' or 'plant:PATH'; got {describe(model)}"
        )
    if not 0 < max_leftover <= 1:  # before reading anything
        raise ConfigError(f"--max-leftover must be in (0, 1]; got {max_leftover:g}")
    model_path = Path(model.split(":", 1)[1]) if model and model != "engine" else None
    if model_path is not None and not model_path.is_file():
        why = "is not a file" if model_path.exists() else "does not exist"
        raise ConfigError(f"--model {model!r}: {str(model_path)!r} {why}")
    filtered = anti_alias if anti_alias is not None else dt is not None
    inputs, outputs, dt = _channel_defaults(model, model_path, inputs, outputs, dt)
    if dt is not None and (not dt > 0 or dt != dt):
        raise ConfigError(f"--dt must be a sample interval > 0 s; got {dt:g}")
    if time_unit not in TIME_UNITS:
        raise ConfigError(
            f"--time-unit must be one of {', '.join(TIME_UNITS)}; got {describe(time_unit)}"
        )
    ins = tuple(c.strip() for c in inputs.split(",") if c.strip())
    outs = tuple(c.strip() for c in outputs.split(",") if c.strip())
    conv = {}
    for col, spec in pairs(units, "--units").items():
        a, sep, b = spec.partition(":")
        if not sep:
            raise ConfigError(
                f"--units entries must be COLUMN=FILE_UNIT:MODEL_UNIT; got {describe(spec)}"
            )
        conv[col] = (a, b)
    for opt, text, cols in (("--inputs", inputs, ins), ("--outputs", outputs, outs)):
        if not cols:
            raise ConfigError(f"{opt} must name at least one column; got {describe(text)}")
    for opt, cols in (("--inputs", ins), ("--outputs", outs)):
        dup = sorted({c for c in cols if cols.count(c) > 1})
        if dup:
            raise ConfigError(f"{opt} names {dup} more than once")
    for col, (a, b) in conv.items():
        for unit in (a, b):
            if unit not in UNITS:
                raise ConfigError(
                    f"--units {col}={a}:{b}: unit {unit!r} is not one of {sorted(UNITS)}"
                )
    if set(ins) & set(outs):
        raise ConfigError(
            f"--inputs and --outputs share the columns {sorted(set(ins) & set(outs))}"
        )
    if region is not None and region not in outs:
        raise ConfigError(
            f"--region must be one of the --outputs {list(outs)}; got {describe(region)}"
        )
    for col in conv:
        if col not in ("t_s", *ins, *outs):
            raise ConfigError(
                f"--units names the column {col!r}, which is not t_s or among the --inputs and "
                f"--outputs {[*ins, *outs]}"
            )
    if "t_s" in conv and time_unit != "s":
        raise ConfigError(
            "give the time column's unit once: --time-unit or --units t_s=..., not both"
        )
    in_paths = {"--real": real, "--sim": sim, "--model": model_path}
    with session(quiet, files={"--json": json_path}, folders={"--report": report}, inputs=in_paths):
        sim_runs = None
        if sim is not None:  # the simulator's side sets the grid unless --dt does
            stage(f"reading the simulated runs ({sim})")
            sim_runs = read_runs(
                sim,
                inputs=ins,
                outputs=outs,
                dt=dt,
                time_column=time_column,
                rename=pairs(sim_rename, "--sim-rename"),
                anti_alias=filtered,
            )
            dt = sim_runs.dt
        stage(f"reading the real runs ({real})")
        real_runs = read_runs(
            real,
            inputs=ins,
            outputs=outs,
            dt=dt,
            time_unit=time_unit,
            time_column=time_column,
            rename=pairs(rename, "--rename"),
            units=conv,
            anti_alias=filtered,
        )
        # the SSME's sensor model for its channels, unless the model is another plant's
        ssme = model is None or not model.startswith("plant:")
        noise_doc = _noise_levels(noise, real_runs, DEFAULT_NOISE if ssme else {})
        noise_var = {c: v["sd"] ** 2 for c, v in noise_doc.items() if v["sd"]}
        held = None if heldout is None else _heldout(heldout)
        side: dict[str, Any] = {"sim": sim_runs}  # exactly one of --sim, --model (checked)
        if model is not None:
            try:
                simulator, is_engine = model_simulator(model, real_runs)
            except DataError as exc:  # the saved model's own message, with the option
                raise DataError(f"--model {model!r}: {exc}") from None
            side = {"simulator": simulator, "engine": is_engine}
        result = diagnose_gap(
            real_runs, noise_var=noise_var, region=region, max_leftover=max_leftover,
            heldout=held, **side,
        )  # fmt: skip
        doc = result.to_dict()
        doc["intake"] = real_runs.report
        doc["noise"] = noise_doc
        config = {
            "command": "gap",
            "real": str(real),
            "sim": None if sim is None else str(sim),
            "model": model,
            "inputs": list(ins),
            "outputs": list(outs),
            "dt": real_runs.dt,
            "time_column": time_column,
            "time_unit": time_unit,
            "heldout": heldout,
            "noise": noise,
            "anti_alias": filtered,
        }
        emit(json_path, doc, config)
        if report is not None:
            write_gap_report(result, report)
    typer.echo(gap_markdown(doc))


@app.command("gap-trials")
def gap_trials_cmd(
    n: Annotated[int, typer.Option(help="Number of trials (hidden effects).", min=1)] = 50,
    seed: Annotated[
        int,
        typer.Option(help="Campaign seed (effects, magnitudes, profiles).", min=0, max=SEED_MAX),
    ] = 0,
    jobs: Annotated[int, typer.Option(help="joblib workers (-1: every core).")] = -1,
    effects: Annotated[
        str,
        typer.Option(
            help="'all': every effect the engine can hide, all candidates; 'ssme': the "
            "study's 14 effects and candidates only (the 0.3 check)."
        ),
    ] = "all",
    report: Annotated[Path | None, typer.Option(help="Folder for trials.md.")] = None,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """The blind check of `gap`: hidden effects made inside the engine, diagnosed, scored."""
    from ssme_detect.core.fileio import atomic_write, ensure_folder
    from ssme_detect.gap.report import trials_markdown
    from ssme_detect.gap.trials import TrialSettings, gap_trials

    if effects not in ("all", "ssme"):
        raise ConfigError(f"--effects must be 'all' or 'ssme'; got {describe(effects)}")
    workers = jobs_of("--jobs", jobs)
    with session(quiet, files={"--json": json_path}, folders={"--report": report}):
        doc = gap_trials(n, seed, n_jobs=workers, settings=TrialSettings(effects=effects))
        config = {"command": "gap-trials", "n": n, "seed": seed, "effects": effects}
        emit(json_path, doc, config, seed)
        text = trials_markdown(doc)
        if report is not None:
            ensure_folder(report)
            atomic_write(report / "trials.md", lambda fh: fh.write(text))
    typer.echo(text)


@app.command("gap-downstream")
def gap_downstream_cmd(
    seed: Annotated[
        int, typer.Option(help="Seed of the runs, noise and networks.", min=0, max=SEED_MAX)
    ] = 0,
    jobs: Annotated[int, typer.Option(help="joblib workers (-1: every core).")] = -1,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """What the gap's correction does for the detector's false alarms and the classifier."""
    from ssme_detect.core.parallel import parallel_map
    from ssme_detect.gap.downstream import DEFAULT_STUDY, downstream_study
    from ssme_detect.gap.report import downstream_markdown

    workers = jobs_of("--jobs", jobs)
    with session(quiet, files={"--json": json_path}):
        studies: list[Any] = parallel_map(
            functools.partial(downstream_study, seed=seed), [(h,) for h in DEFAULT_STUDY],
            n_jobs=workers,
            label="downstream studies",
        )  # fmt: skip
        emit(json_path, {"studies": studies}, {"command": "gap-downstream", "seed": seed}, seed)
    typer.echo(downstream_markdown(studies))
