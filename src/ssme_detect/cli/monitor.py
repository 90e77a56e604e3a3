"""The monitor from the command line: ``monitor`` and ``monitor-calibrate``."""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import threading
from pathlib import Path
from typing import Annotated, Any

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import SEED_MAX, JsonOpt, QuietOpt, emit, say_of, session
from ssme_detect.core.errors import ConfigError

_PROFILES = ("paper", "flight", "corner-sweep-a", "corner-sweep-b")


def _profile(name: str) -> Any:
    from ssme_detect.engine.profiles import flight_profile, paper_profile
    from ssme_detect.ssme.scenarios import corner_sweeps

    if name not in _PROFILES:
        raise ConfigError(f"--profile must be one of {', '.join(_PROFILES)}; got {name!r}")
    if name == "paper":
        return paper_profile()
    if name == "flight":
        return flight_profile()
    return {p.name: p for p in corner_sweeps()}[name]


def _speed(text: str) -> float:
    if text == "max":
        return math.inf
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"--speed must be 'max' or a number > 0 (1: real time); got {text!r}")
    return v


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f"--listen must be HOST:PORT (port 0 picks a free one); got {text!r}")
    return host, int(port)


def _same(a: Path, b: Path) -> bool:
    return a.expanduser().resolve() == b.expanduser().resolve()


def _chain(
    model: Path | None,
    detector: Path | None,
    diagnoser: Path | None,
    profile: str | None,
    schedule: str | None,
    say: Any,
) -> Any:
    from ssme_detect.workflow import load_plant_detector, load_plant_model

    if model is not None:
        from ssme_detect.monitor import plant_chain

        if diagnoser is not None or profile is not None or schedule is not None:
            raise ConfigError(
                "--model (your own plant) takes --detector alone: --diagnoser, --profile and "
                "--schedule belong to the SSME chain"
            )
        if detector is None:
            raise ConfigError(
                "--model needs --detector: a detector calibrated on it (ssme-detect calibrate)"
            )
        return plant_chain(load_plant_model(model), load_plant_detector(detector))
    from ssme_detect.ssme.diagnoser_store import load_diagnoser
    from ssme_detect.ssme.diagnoser_training import default_diagnoser
    from ssme_detect.ssme.monitor import ssme_chain

    cols = None
    if schedule is not None:
        cols = tuple(c.strip() for c in schedule.split(","))
        if len(cols) != 2 or not all(cols):
            raise ConfigError(
                f"--schedule must name two columns, POWER,MR (the requests); got {schedule!r}"
            )
    if (cols is None) == (profile is None):
        raise ConfigError(
            "the SSME chain needs the request: --schedule POWER_COLUMN,MR_COLUMN or --profile "
            f"({', '.join(_PROFILES)}), one of the two"
        )
    prof = _profile(profile) if profile is not None else None
    diag = load_diagnoser(diagnoser) if diagnoser is not None else default_diagnoser(progress=say)
    det = load_plant_detector(detector) if detector is not None else None
    return ssme_chain(diag, detector=det, schedule=cols, profile=prof)  # type: ignore[arg-type]


@app.command()
def monitor(
    replay: Annotated[
        list[Path] | None,
        typer.Option(
            metavar="FILE",
            help="A recorded run (CSV or JSON lines) to replay; repeat it for a fleet "
            "(each file one engine, named by the file, unless --id names a column).",
        ),
    ] = None,
    follow: Annotated[
        Path | None, typer.Option(help="A file still being written: read it as it grows.")
    ] = None,
    listen: Annotated[
        str | None, typer.Option(help="HOST:PORT: accept TCP connections (lines of samples).")
    ] = None,
    speed: Annotated[
        str, typer.Option(help="Replay speed: 'max' or a factor (1: real time).")
    ] = "max",
    diagnoser: Annotated[
        Path | None, typer.Option(help="SSME: a saved diagnoser (default: the shipped one).")
    ] = None,
    model: Annotated[
        Path | None, typer.Option(help="Your own plant: its model (ssme-detect identify --data).")
    ] = None,
    detector: Annotated[
        Path | None,
        typer.Option(help="A calibrated detector (calibrate / monitor-calibrate)."),
    ] = None,
    profile: Annotated[
        str | None, typer.Option(help=f"SSME: the request profile ({', '.join(_PROFILES)}).")
    ] = None,
    schedule: Annotated[
        str | None, typer.Option(help="SSME: the request columns, POWER,MR.")
    ] = None,
    engine_id: Annotated[
        str | None, typer.Option("--id", help="The column naming each sample's engine.")
    ] = None,
    time_column: Annotated[str, typer.Option("--time", help="The time column [s].")] = "t_s",
    events: Annotated[
        Path | None, typer.Option(help="Append the events here (JSON lines; default stdout).")
    ] = None,
    checkpoint: Annotated[
        Path | None, typer.Option(help="Resume from this file if it exists; save the state to it.")
    ] = None,
    checkpoint_every: Annotated[
        float, typer.Option(help="Wall seconds between checkpoints.", min=0.0)
    ] = 10.0,
    heartbeat: Annotated[
        float | None, typer.Option(help="Data seconds between heartbeats.", min=0.0)
    ] = 1.0,
    max_gap: Annotated[
        int, typer.Option(help="Most missing samples held before a stream restarts.", min=0)
    ] = 25,
    late: Annotated[
        float | None, typer.Option(help="Seconds behind real time before a sample is late.")
    ] = None,
    idle: Annotated[
        float,
        typer.Option(help="--follow: stop after this many seconds without growth.", min=0.0),
    ] = 5.0,
    max_connections: Annotated[
        int | None, typer.Option(help="--listen: stop after this many connections closed.", min=1)
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Watch live streams: residuals, alarms and diagnoses, sample by sample (JSON lines)."""
    from ssme_detect.core.fileio import check_path
    from ssme_detect.monitor import Columns, Monitor, SamplePolicy, load_checkpoint
    from ssme_detect.monitor.runner import Runner

    replays = list(replay or [])
    sources = [s for s in (replays or None, follow, listen) if s is not None]
    if len(sources) > 1:
        raise ConfigError("give one source: --replay, --follow, --listen (or none: standard input)")
    rate = _speed(speed)
    if not replays and speed != "max":
        raise ConfigError("--speed paces a --replay; live sources come at their own pace")
    addr = _address(listen) if listen is not None else None
    if late is not None and not (math.isfinite(late) and late > 0):
        raise ConfigError(f"--late must be a number of seconds > 0; got {late!r}")
    inputs: list[tuple[str, Path | None]] = [
        *(("--replay", p) for p in replays),
        ("--follow", follow),
        ("--model", model),
        ("--detector", detector),
        ("--diagnoser", diagnoser),
    ]
    if events is not None:
        check_path("--events", events)
        for opt, path in [*inputs, ("--checkpoint", checkpoint)]:
            if path is not None and _same(events, path):
                raise ConfigError(f"--events must not be the file given as {opt}: {str(path)!r}")
        if events.exists() and events.is_dir():
            raise ConfigError(f"--events must be a file; {str(events)!r} is a folder")
    if checkpoint is not None:
        check_path("--checkpoint", checkpoint)
        for opt, path in inputs:
            if path is not None and _same(checkpoint, path):
                raise ConfigError(
                    f"--checkpoint must not be the file given as {opt}: {str(path)!r}"
                )
    for path in replays:
        if not path.is_file():
            raise ConfigError(f"--replay: {str(path)!r} is not a file")
    if len({p.stem for p in replays}) < len(replays) and engine_id is None:
        raise ConfigError(
            "--replay: two files share a name, and each file's name is its engine; rename "
            "one or give --id COLUMN"
        )
    with session(quiet) as rep:
        chain = _chain(model, detector, diagnoser, profile, schedule, say_of(rep))
    policy = SamplePolicy(max_gap=max_gap, late_after=late if late is not None else math.inf)
    if checkpoint is not None and checkpoint.exists():
        mon = load_checkpoint(checkpoint, chain, policy=policy)
    else:
        mon = Monitor(chain, policy=policy)
    out = events.open("a", encoding="utf-8") if events is not None else sys.stdout

    def write(line: str) -> None:
        out.write(line + "\n")
        out.flush()

    runner = Runner(
        mon,
        write,
        speed=rate,
        heartbeat_s=heartbeat,
        checkpoint=checkpoint,
        checkpoint_every=checkpoint_every,
    )

    def columns(default: str = "0") -> Columns:
        return Columns(
            chain.inputs,
            chain.outputs,
            chain.schedule,
            time=time_column,
            engine_id=engine_id,
            default=default,
        )

    def stop(_sig: int, _frame: Any) -> None:
        raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, stop) if main_thread else None
    try:
        _run(runner, columns, replays, follow, addr, idle, max_connections)
    except KeyboardInterrupt:
        runner.save()  # the open windows continue on resume
        raise
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
        if out is not sys.stdout:
            out.close()
    if not quiet:
        _summary(runner.summary, runner.monitor.engines)


def _summary(summary: dict[str, dict[str, Any]], order: tuple[str, ...]) -> None:
    """Each engine's first alarm and last diagnosis, on standard error."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    table = Table(title="monitor", box=box.SIMPLE, pad_edge=False)
    for col in ("engine", "samples", "alarms", "first alarm [s]", "diagnosis"):
        table.add_column(col, overflow="fold")
    for engine in order:
        one = summary.get(engine, {})
        end = one.get("end", {})
        first = one.get("first_alarm")
        d = one.get("diagnosis")
        text = "none"
        if d is not None:
            text = str(d.get("label"))
            if d.get("label") == "unknown" and d.get("nearest"):
                text += f" (nearest {d['nearest']})"
            if d.get("severity") is not None and d.get("interval") is not None:
                lo, hi = d["interval"]
                text += f", {d['severity']:.4g} [{lo:.4g}, {hi:.4g}] {d.get('unit', '')}"
        elif first is not None:
            text = "alarm"
        first_s = "-" if first is None else f"{first['t_s']:.2f}"
        samples, alarms = str(end.get("samples", "-")), str(end.get("alarms", "-"))
        table.add_row(engine, samples, alarms, first_s, text)
    Console(stderr=True).print(table)


def _run(
    runner: Any,
    columns: Any,
    replays: list[Path],
    follow: Path | None,
    addr: tuple[str, int] | None,
    idle: float,
    max_connections: int | None,
) -> None:
    import time

    from ssme_detect.monitor import Event
    from ssme_detect.monitor.sources import follow as follow_lines
    from ssme_detect.monitor.sources import serve

    if replays:
        with contextlib.ExitStack() as stack:
            files = [
                stack.enter_context(p.open("r", encoding="utf-8", newline="")) for p in replays
            ]
            runner.replay(
                [
                    (columns(p.stem), (ln.rstrip("\r\n") for ln in fh))
                    for p, fh in zip(replays, files, strict=True)
                ]
            )
    elif follow is not None:
        cols = columns()
        for ln in follow_lines(follow, idle=idle):
            runner.line(cols, ln, arrival=time.time())
    elif addr is not None:
        parsers: dict[int, Any] = {}

        def on_line(conn: int, text: str) -> None:
            runner.line(parsers.setdefault(conn, columns()), text, arrival=time.time())

        def on_listen(host: str, port: int) -> None:
            runner.emit([Event("listening", None, None, None, {"host": host, "port": port})])

        serve(
            addr[0],
            addr[1],
            on_line,
            on_listen=on_listen,
            on_close=lambda c: parsers.pop(c, None),
            max_connections=max_connections,
        )
    else:
        cols = columns()
        for ln in sys.stdin:
            runner.line(cols, ln.rstrip("\r\n"), arrival=time.time())
    runner.close()


@app.command("monitor-calibrate")
def monitor_calibrate(
    out: Annotated[Path, typer.Option(help="Where to write the detector (.sdm).")],
    rate: Annotated[float, typer.Option(help="False alarms per hour.")] = 10.0,
    hours: Annotated[float, typer.Option(help="Hours of fault-free runs to calibrate on.")] = 4.0,
    seed: Annotated[
        int, typer.Option(help="Seed of the profiles and the noise.", min=0, max=SEED_MAX)
    ] = 0,
    diagnoser: Annotated[
        Path | None, typer.Option(help="A saved diagnoser (default: the shipped one).")
    ] = None,
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """SSME: calibrate the diagnoser's GLR to a false-alarm rate per hour, for the monitor."""
    from ssme_detect.core.artefact import check_artefact_path
    from ssme_detect.ssme.diagnoser_store import load_diagnoser
    from ssme_detect.ssme.diagnoser_training import default_diagnoser
    from ssme_detect.ssme.monitor import calibrate_monitor_detector

    check_artefact_path("--out", out)
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"--rate must be a number > 0 (alarms per hour); got {rate!r}")
    if not (math.isfinite(hours) and hours > 0):
        raise ConfigError(f"--hours must be a number > 0; got {hours!r}")
    with session(
        quiet, files={"--out": out, "--json": json_path}, inputs={"--diagnoser": diagnoser}
    ) as rep:
        say = say_of(rep)
        diag = (
            load_diagnoser(diagnoser) if diagnoser is not None else default_diagnoser(progress=say)
        )
        det = calibrate_monitor_detector(diag, rate=rate, hours=hours, seed=seed, progress=say)
        det.save(out)
        result = {"detector": str(out), "calibration": det.calibration}
        emit(
            json_path, result, {"command": "monitor-calibrate", "rate": rate, "hours": hours}, seed
        )
    if not quiet:
        c = det.calibration
        print(
            f"GLR at {c['target']:g}/h: threshold {c['threshold']:.4g}, {c['alarms']} alarms in "
            f"{c['exposure']:.3g} h (allowed {c['allowed']}) -> {out}",
            file=sys.stderr,
        )
