"""Commands of the engine model: ``steady``, ``simulate``, ``faults``, ``step-response``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, cast

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import SEED_MAX, JsonOpt, QuietOpt, choice, console, emit, session
from ssme_detect.core.errors import ConfigError, FaultSpecError
from ssme_detect.engine.channels import SAMPLE_INTERVAL_S
from ssme_detect.engine.trim import MR_RANGE, POWER_RANGE

PowerOpt = Annotated[
    float,
    typer.Option(
        help="Chamber pressure request, % of rated power.",
        min=POWER_RANGE[0],
        max=POWER_RANGE[1],
    ),
]
MrOpt = Annotated[
    float, typer.Option(help="Mixture ratio request (O/F).", min=MR_RANGE[0], max=MR_RANGE[1])
]


@app.command()
def steady(
    power: PowerOpt = 104.5,
    mr: MrOpt = 6.03,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Trim the engine to a steady Pc and MR and print the operating point."""
    from ssme_detect.engine import EngineModel, trim

    with session(quiet, files={"--json": json_path}):
        tp = trim(EngineModel(), power, mr)
        result: dict[str, Any] = {
            "power_pct": power,
            "mr_request": mr,
            **tp.outputs,
            "opov_deg": tp.opov_deg,
            "fpov_deg": tp.fpov_deg,
        }
        emit(json_path, result, {"command": "steady", "power": power, "mr": mr})
    con = console()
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


def _faults_of(specs: list[str]) -> tuple[Any, ...]:
    from ssme_detect.engine import parse_fault, parse_faults

    for spec in specs:  # each one on its own first, so the message names it
        try:
            parse_fault(spec)
        except FaultSpecError as exc:
            raise FaultSpecError(f"--fault {spec!r}: {exc}") from None
    try:
        return parse_faults(specs)
    except FaultSpecError as exc:
        raise FaultSpecError(f"--fault: {exc}") from None


@app.command()
def simulate(
    profile: Annotated[str, typer.Option(help="paper | flight | steady")] = "paper",
    fault: Annotated[
        list[str] | None,
        typer.Option("--fault", help="<mode>:<args>[@<onset s>]; repeatable. See `faults`."),
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Write the run as CSV here.")] = None,
    power: Annotated[
        float | None,
        typer.Option(
            help="Power (% RPL) for --profile steady.", min=POWER_RANGE[0], max=POWER_RANGE[1]
        ),
    ] = None,
    mr: Annotated[
        float | None,
        typer.Option(help="MR for --profile steady.", min=MR_RANGE[0], max=MR_RANGE[1]),
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Run length [s].")] = None,
    dt: Annotated[float, typer.Option(help="Sample interval [s].")] = SAMPLE_INTERVAL_S,
    inputs: Annotated[
        Path | None,
        typer.Option(
            help="CSV of t_s, opov_cmd_deg, fpov_cmd_deg (and optionally ccv_cmd_frac) to replay."
        ),
    ] = None,
    noise: Annotated[str, typer.Option(help="none | default")] = "default",
    mode: Annotated[str | None, typer.Option(help="replay | closed (request profiles)")] = None,
    seed: Annotated[int, typer.Option(help="Noise seed.", min=0, max=SEED_MAX)] = 0,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Simulate one run, nominal or with faults, and write it as CSV."""
    from ssme_detect.engine import CommandHistory
    from ssme_detect.engine import simulate as _simulate
    from ssme_detect.engine.simulate import check_run_size

    choice("--noise", noise, ("none", "default"))
    if inputs is None:
        choice("--profile", profile, ("paper", "flight", "steady"))
    if mode is not None:
        choice("--mode", mode, ("replay", "closed"))
    if profile == "steady" and inputs is None and (power is None or mr is None):
        raise ConfigError("--profile steady needs --power and --mr")
    specs = fault or []
    faults = _faults_of(specs)
    with session(quiet, files={"--out": out, "--json": json_path}, inputs={"--inputs": inputs}):
        prof: Any = CommandHistory.from_csv(inputs) if inputs is not None else profile
        check_run_size(
            prof,
            power=power,
            mr=mr,
            duration=duration,
            dt=dt,
            faults=faults,
            names={"duration": "--duration", "dt": "--dt", "faults": "--fault"},
            labels=specs,
        )
        run = _simulate(
            prof,
            faults,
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
        config = {
            "command": "simulate",
            "profile": profile,
            "faults": specs,
            "power": power,
            "mr": mr,
            "duration": duration,
            "dt": dt,
            "inputs": str(inputs) if inputs else None,
            "noise": noise,
            "mode": mode,
        }
        emit(json_path, summary, config, seed)
    con = console()
    con.print(
        f"{run.n_samples} samples of {len(run.columns)} columns" + (f" -> {out}" if out else "")
    )
    for f in run.meta["faults"]:
        con.print(
            f"  {f['spec']}: onset {f['onset_s']:g} s, binds at "
            + (f"{f['bind_s']:g} s" if f["bind_s"] is not None else "never")
        )


@app.command()
def faults(json_path: JsonOpt = None, quiet: QuietOpt = False) -> None:
    """List every fault mode with its arguments and units."""
    from ssme_detect.engine import FAULT_MODES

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
    with session(quiet, files={"--json": json_path}):
        emit(json_path, {"modes": rows}, {"command": "faults"})
    con = console()
    for r in rows:
        con.print(f"{r['usage']:48s} {r['description']}")


@app.command("step-response")
def step_response_cmd(
    power: Annotated[
        float,
        typer.Option(
            help="Operating point, % of rated power.", min=POWER_RANGE[0], max=POWER_RANGE[1]
        ),
    ] = 104.5,
    mr: Annotated[
        float, typer.Option(help="Operating point mixture ratio.", min=MR_RANGE[0], max=MR_RANGE[1])
    ] = 6.03,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Time constants of the linearised engine and open-loop valve step responses."""
    from ssme_detect.engine import EngineModel, linearize, step_response

    with session(quiet, files={"--json": json_path}):
        model = EngineModel()
        lin = linearize(model, power, mr)
        steps = {v: step_response(model, power, mr, v) for v in ("opov", "fpov")}
        result: dict[str, Any] = {
            "power_pct": power,
            "mr": mr,
            "time_constants_s": [float(t) for t in lin.time_constants()],
            "steps": {
                v: {
                    "step_deg": s.step_deg,
                    "gain_per_deg": s.gain,
                    # null where the response is not monotone (strict JSON has no NaN)
                    "t63_s": {k: (v if v == v else None) for k, v in s.t63_s.items()},
                    "monotone": s.monotone,
                    "peak": s.peak,
                    "peak_s": s.peak_s,
                    "settling_s": s.settling_s,
                }
                for v, s in steps.items()
            },
        }
        emit(json_path, result, {"command": "step-response", "power": power, "mr": mr})
    con = console()
    con.print("time constants [s]: " + ", ".join(f"{t:.4f}" for t in result["time_constants_s"]))
    for v, s in steps.items():
        for k in s.gain:
            shape = (
                f"t63 {s.t63_s[k]:.3f} s"
                if s.monotone[k]
                else f"not monotone: peak {s.peak[k]:+.4g} at {s.peak_s[k]:.3f} s"
            )
            con.print(
                f"{v} step -> {k:12s} gain {s.gain[k]:10.4f}/deg  {shape}, "
                f"settles (2 %) in {s.settling_s[k]:.3f} s"
            )
