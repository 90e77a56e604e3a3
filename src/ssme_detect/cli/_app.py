"""The Typer application and the entry point that turns every failure into one line.

:func:`main` runs the app and maps what can go wrong to an exit status and one line on
standard error: a package error (bad input, a damaged file) or a usage error (an unknown
option, a value of the wrong type or out of range) to ``error: ...`` and status 2; Ctrl-C
to ``interrupted`` and status 130. No traceback is shown for any of them, and the
command's outputs are left as they were (:class:`~ssme_detect.core.outputs.OutputPlan`).
"""

from __future__ import annotations

import contextlib
import sys
from typing import Annotated

import typer

from ssme_detect import __version__
from ssme_detect.core.errors import SSMEDetectError

__all__ = ["app", "main"]

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    help="Model-based fault detection and diagnosis for the Space Shuttle Main Engine.",
)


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


INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT, as shells report it)."""


def _interrupted_line(written: list[str]) -> str:
    if not written:
        return "interrupted: no output was written"
    return "interrupted after the outputs were written: " + ", ".join(written)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app; one line and a status for every failure.

    Returns
    -------
    int
        0 on success, 2 for bad input (package or usage errors), 1 when the machine
        refuses (an ``OSError``: a full disk, a folder removed meanwhile), 130 when
        interrupted.
    """
    from ssme_detect.core.outputs import committed_outputs
    from ssme_detect.core.parallel import quiet_resource_trackers

    args = sys.argv[1:] if argv is None else argv
    quiet_resource_trackers()  # nothing of joblib's housekeeping after the last line
    committed_outputs(reset=True)
    try:
        out = app(args=args, standalone_mode=False, prog_name="ssme-detect")
    except SSMEDetectError as exc:
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, typer.Abort):
        print(_interrupted_line(committed_outputs()), file=sys.stderr)
        return INTERRUPTED
    except OSError as exc:  # the machine's, not the input's: a full disk, a vanished folder
        if isinstance(exc, BrokenPipeError):  # e.g. `ssme-detect faults | head -1`
            return 0
        where = f" ({exc.filename})" if exc.filename else ""
        print(
            f"error: {exc.strerror or type(exc).__name__}{where}; the command's outputs were "
            "not written and earlier versions are intact",
            file=sys.stderr,
        )
        return 1
    except typer.Exit as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except typer.TyperException as exc:  # usage errors: unknown option, bad value, ...
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            print(ctx.get_help(), file=sys.stderr)
            return 2
        fmt = getattr(exc, "format_message", None)
        text = fmt() if callable(fmt) else str(exc)
        errors = getattr(exc.__cause__, "errors", None)  # pydantic's, for a value out of range
        if callable(errors):
            with contextlib.suppress(Exception):
                text += f" (got {errors()[0]['input']!r})"
        print(f"error: {_one_line(text)}", file=sys.stderr)
        return int(getattr(exc, "exit_code", 2) or 2)
    code = int(out) if isinstance(out, int) else 0
    if code == INTERRUPTED:  # typer turns Ctrl-C into a return value of 130
        print(_interrupted_line(committed_outputs()), file=sys.stderr)
    return code
