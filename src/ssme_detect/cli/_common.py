"""What every command shares: the ``--json`` and ``--quiet`` options, the run context, results.

:func:`session` opens a command's run: it checks every output path and input against the
rules of :class:`~ssme_detect.core.outputs.OutputPlan` *before* any work (so a command that
cannot write fails in a moment, not after minutes), installs the progress reporter on
standard error (silent with ``--quiet``), and commits every output together when the
command succeeds.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Annotated, Any

import typer

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.outputs import OutputPlan
from ssme_detect.core.progress import Reporter, TextReporter, reporting

__all__ = [
    "SEED_MAX",
    "JsonOpt",
    "QuietOpt",
    "console",
    "emit",
    "pairs",
    "session",
    "stderr_reporter",
]

SEED_MAX = 2**31 - 1
"""Largest seed an option takes: the commands derive further seeds from it (seed + 1, ...),
and every one must stay a valid numpy, torch and scikit-learn seed (< 2**32)."""

JsonOpt = Annotated[
    Path | None, typer.Option("--json", help="Write the machine-readable result to this file.")
]
QuietOpt = Annotated[
    bool, typer.Option("--quiet", "-q", help="Show no progress on standard error.")
]


def console() -> Any:
    """The console results are printed on (standard output)."""
    from rich.console import Console

    return Console()


class _RichReporter:
    """Stages as dim lines with the elapsed time; loops as a rich bar with the time left."""

    def __init__(self) -> None:
        import time

        from rich.console import Console

        self._con = Console(stderr=True)
        self._t0 = time.perf_counter()
        self._clock = time.perf_counter
        self._bars: dict[str, Any] = {}

    def stage(self, message: str) -> None:
        self._con.print(f"[dim][{self._clock() - self._t0:6.1f} s] {message}[/dim]")

    def advance(self, description: str, done: int, total: int) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        if description not in self._bars:
            bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("left"),
                TimeRemainingColumn(),
                console=self._con,
                transient=True,
            )
            bar.start()
            self._bars[description] = (bar, bar.add_task(description, total=total))
        bar, task = self._bars[description]
        bar.update(task, completed=done, total=total)
        if done >= total:
            bar.stop()
            del self._bars[description]
            self.stage(f"{description}: {done}/{total} done")

    def close(self) -> None:
        for bar, _ in self._bars.values():
            bar.stop()
        self._bars.clear()


def stderr_reporter(quiet: bool) -> Reporter | None:
    """The reporter a command installs: none when quiet; a rich one on a terminal."""
    if quiet:
        return None
    if sys.stderr.isatty():
        return _RichReporter()
    return TextReporter(lambda m: print(m, file=sys.stderr, flush=True))


@contextlib.contextmanager
def session(
    quiet: bool,
    *,
    files: Mapping[str, Path | None] | None = None,
    folders: Mapping[str, Path | None] | None = None,
    inputs: Mapping[str, Path | None] | None = None,
) -> Iterator[Reporter | None]:
    """Check the outputs, install the progress reporter, and commit the outputs at the end."""
    from ssme_detect.core.cache import SHIPPED

    # the models shipped with the package are inputs of every command
    known = {**(inputs or {}), "(the package's shipped models)": SHIPPED}
    plan = OutputPlan(files=files or {}, folders=folders or {}, inputs=known)
    reporter = stderr_reporter(quiet)
    try:
        with plan, reporting(reporter):
            yield reporter
    finally:
        close = getattr(reporter, "close", None)
        if close is not None:
            close()


def say_of(reporter: Reporter | None) -> Any:
    """A ``progress=`` callback for library functions (None when quiet)."""
    return None if reporter is None else reporter.stage


def emit(
    json_path: Path | None, result: dict[str, Any], config: dict[str, Any], seed: int | None = None
) -> None:
    """Write ``result`` with its provenance to ``json_path`` (staged in the command's plan)."""
    from ssme_detect.core.fileio import provenance, write_json

    if json_path is not None:
        write_json(json_path, {**result, "provenance": provenance(config, seed)})


def pairs(text: str | None, what: str) -> dict[str, str]:
    """``"A=B,C=D"`` as a dict; ConfigError naming ``what`` for a malformed item."""
    out: dict[str, str] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, sep, val = item.partition("=")
        if not sep or not key.strip() or not val.strip():
            raise ConfigError(
                f"{what} must be comma-separated NAME=VALUE pairs; got {describe(item)}"
            )
        out[key.strip()] = val.strip()
    return out


def choice(option: str, value: str, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``, else a ConfigError naming ``option``."""
    if value not in allowed:
        raise ConfigError(f"{option} must be one of {', '.join(allowed)}; got {describe(value)}")
    return value


def jobs_of(option: str, jobs: int) -> int:
    """Worker count: ``-1`` means every core; anything below 1 otherwise is refused."""
    import os

    if not (jobs == -1 or jobs >= 1):
        raise ConfigError(f"{option} must be -1 (every core) or an integer >= 1; got {jobs}")
    return (os.cpu_count() or 1) if jobs == -1 else jobs
