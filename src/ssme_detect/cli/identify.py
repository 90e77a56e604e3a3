"""``identify``: the SSME's point models and linked model, or (``--data``) your own plant's."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import SEED_MAX, JsonOpt, QuietOpt, console, emit, say_of, session
from ssme_detect.core.artefact import SUFFIX, check_artefact_path
from ssme_detect.core.errors import ConfigError, describe


def _parse_indices(text: str) -> tuple[int, ...] | None:
    if text == "auto":
        return None
    try:
        out = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(
            f"--indices must be 'auto' or comma-separated integers like 1,1,1,1; got "
            f"{describe(text)}"
        ) from None
    if any(v < 1 for v in out):
        raise ConfigError(f"--indices must be integers >= 1; got {describe(text)}")
    return out


@app.command()
def identify(
    out: Annotated[
        Path,
        typer.Option(help=f"Where to write the linked model (one {SUFFIX} file)."),
    ],
    indices: Annotated[
        str,
        typer.Option(help="Observability indices, e.g. 1,1,1,1, or auto (selected from the data)."),
    ] = "auto",
    figures: Annotated[
        Path | None, typer.Option(help="Folder for the Fig. 2-3 PNGs (default: beside --out).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the excitation.", min=0, max=SEED_MAX)] = 0,
    data: Annotated[
        Path | None,
        typer.Option(
            "--data",
            help="Your own plant: a folder of CSV/Parquet records (one per run). Without it, "
            "the SSME's 25 point models are identified from the engine.",
        ),
    ] = None,
    inputs: Annotated[
        str | None,
        typer.Option("--inputs", help="With --data: input columns A,B ('' for a time series)."),
    ] = None,
    outputs: Annotated[
        str | None, typer.Option("--outputs", help="With --data: output columns C,D.")
    ] = None,
    max_index: Annotated[
        int, typer.Option("--max-index", help="With --data: largest index searched.", min=1)
    ] = 3,
    time_column: Annotated[
        str, typer.Option("--time-column", help="With --data: the time column [s].")
    ] = "t_s",
    dt: Annotated[
        float | None,
        typer.Option("--dt", help="With --data: sample interval [s] (default: the data's)."),
    ] = None,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Identify a model: the SSME's linked model, or with --data your own plant's."""
    import time

    if data is not None:
        from ssme_detect.cli.plant import identify_plant

        identify_plant(
            data=data,
            inputs=inputs,
            outputs=outputs,
            out=out,
            indices=indices,
            max_index=max_index,
            time_column=time_column,
            dt=dt,
            json_path=json_path,
            quiet=quiet,
        )
        return
    for option, value in (("--inputs", inputs), ("--outputs", outputs)):
        if value is not None:
            raise ConfigError(f"{option} applies to your own data: give --data with it")

    from ssme_detect.core.cache import cache_dir, cache_key
    from ssme_detect.engine import EngineModel, paper_profile
    from ssme_detect.engine.plant import PAPER_OUTPUTS
    from ssme_detect.plots import plot_model_comparison
    from ssme_detect.ssme.engine_residuals import LINKED_CODE
    from ssme_detect.ssme.identification import (
        IdentificationSettings,
        evaluate_on_profile,
        identify_ssme,
    )

    check_artefact_path("--out", out)
    settings = IdentificationSettings(indices=_parse_indices(indices), seed=seed)
    fig_dir = figures if figures is not None else (out.parent if str(out.parent) else Path("."))
    with session(
        quiet, files={"--out": out, "--json": json_path}, folders={"--figures": fig_dir}
    ) as rep:
        t0 = time.perf_counter()
        model = EngineModel()
        res = identify_ssme(settings, model, progress=say_of(rep))
        paper = evaluate_on_profile(res.linked, paper_profile(), model, res.global_model)
        figs = []
        for ev, tag in ((paper, "paper"), (res.validation, "validation")):
            for name, chans in (("fig2", (0, 1)), ("fig3", (2, 3))):
                idx = list(chans)
                fig = plot_model_comparison(
                    ev.t_s,
                    ev.y[:, idx],
                    ev.y_model[:, idx],
                    ev.y_filter[:, idx],
                    [PAPER_OUTPUTS[i] for i in idx],
                    fig_dir / f"{name}_{tag}.png",
                    title=f"linked model and filter vs the nonlinear engine ({tag} profile)",
                )
                figs.append(str(fig))
        model_file = res.linked.save(out)
        cached: Path | None = None
        try:
            cached = cache_dir() / (
                cache_key("linked", settings.to_dict(), code=LINKED_CODE) + SUFFIX
            )
            res.linked.save(cached)
        except (OSError, ConfigError) as exc:  # the cache is a convenience: never lose the result
            if rep is not None:
                rep.stage(f"warning: could not write the cache ({exc})")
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
                {
                    k: d[k]
                    for k in ("name", "r2", "adj_r2", "loo_rmse", "value_std", "jarque_bera_p")
                }
                for d in res.linked.diagnostics
            ],
            "ridge_scores": res.extra["ridge_scores"],
            "comparison": res.extra["comparison"],
            "global_linear_order": res.global_model.order,
            "global_linear_order_scores": res.global_order_scores,
            "model_file": str(model_file),
            "cache": str(cached) if cached is not None else None,
            "figures": figs,
            "elapsed_s": elapsed,
        }
        emit(json_path, result, {"command": "identify", **settings.to_dict()}, seed)
    con = console()
    con.print(
        f"{len(res.fits)} point models, indices {res.indices} (data select "
        f"{sel.best if sel else '-'}), global N4SID order {res.global_model.order}"
    )
    for kind, vals in res.validation.nrmse.items():
        con.print(f"  NRMSE {kind:14s} " + "  ".join(f"{k} {v:.4f}" for k, v in vals.items()))
    con.print(f"saved {model_file} in {elapsed:.1f} s")
