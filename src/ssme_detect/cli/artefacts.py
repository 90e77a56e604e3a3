"""Saved files from the command line: ``inspect`` one, ``upgrade`` one of the 0.1 format."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ssme_detect.cli._app import app
from ssme_detect.cli._common import JsonOpt, QuietOpt, console, emit, session
from ssme_detect.core.artefact import SUFFIX
from ssme_detect.core.errors import ConfigError


@app.command()
def inspect(
    path: Annotated[Path, typer.Argument(help=f"An artefact file ({SUFFIX}).")],
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Verify a saved model, detector, classifier, diagnoser or monitor checkpoint and say
    what it holds."""
    from ssme_detect.upgrade import describe_artefact

    with session(quiet, files={"--json": json_path}, inputs={"PATH": path}):
        info = describe_artefact(path)
        emit(json_path, info, {"command": "inspect", "path": str(path)})
    con = console()
    con.print(
        f"{info['file']}: {info['schema']} ({info['bytes']} bytes, verified), made by "
        f"ssme-detect {info['package_version']}"
    )
    for name, a in info["arrays"].items():
        con.print(f"  {name:32s} {a['dtype']:8s} {tuple(a['shape'])}")


@app.command()
def upgrade(
    old: Annotated[Path, typer.Argument(help="The .json file of a model saved by 0.1.")],
    new: Annotated[Path, typer.Argument(help=f"The artefact to write ({SUFFIX}).")],
    json_path: JsonOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Convert a model saved by ssme-detect 0.1 (JSON + side file) into one verified file.

    The 0.1 format did not protect its JSON document: convert only a file you trust, or
    re-create the model with this version.
    """
    from ssme_detect.core._legacy import side_files
    from ssme_detect.core.artefact import check_artefact_path
    from ssme_detect.core.fileio import check_path
    from ssme_detect.upgrade import upgrade_artefact

    check_artefact_path("NEW", check_path("NEW", new))
    if check_path("OLD", old).is_dir():
        raise ConfigError(f"OLD: {str(old)!r} is a folder; give the .json file of a 0.1 model")
    sides: dict[str, Path | None] = {"OLD": check_path("OLD", old)}
    sides.update({f"OLD's file {p.name}": p for p in side_files(old)})
    with session(quiet, files={"NEW": new, "--json": json_path}, inputs=sides):
        kind, out = upgrade_artefact(old, new)
        emit(
            json_path,
            {"kind": kind, "old": str(old), "new": str(out)},
            {"command": "upgrade", "old": str(old), "new": str(new)},
        )
    console().print(f"{kind} {old} -> {out} (one file, every byte verified on loading)")
