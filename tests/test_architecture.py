"""The architecture's import contract (pyproject's [tool.importlinter], docs/architecture.md).

Each stage imports only the stages below it and no generic stage imports the engine or the
SSME study; the old paths of moved modules keep working for one release.
"""

from __future__ import annotations

import importlib
import shutil
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import pytest

from ssme_detect._moved import MOVED

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "ssme_detect"


def _lint(cwd: Path, env_path: Path | None = None) -> subprocess.CompletedProcess[str]:
    import os

    env = dict(os.environ)
    if env_path is not None:
        env["PYTHONPATH"] = str(env_path)
    lint = Path(sys.executable).with_name("lint-imports")
    return subprocess.run(
        [str(lint), "--no-cache", "--no-logo", str(cwd / "pyproject.toml")],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _contracts() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


def test_the_import_contract_holds() -> None:
    res = _lint(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 kept, 0 broken" in res.stdout


def test_the_contract_breaks_when_a_generic_module_imports_the_study(tmp_path: Path) -> None:
    """The check can fail: a copy of the package with one forbidden import is refused."""
    copy = tmp_path / "src"
    shutil.copytree(
        PACKAGE,
        copy / "ssme_detect",
        ignore=shutil.ignore_patterns("shipped", "data", "__pycache__"),
    )
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    victim = copy / "ssme_detect" / "detect" / "cusum.py"
    victim.write_text(victim.read_text() + "\nfrom ssme_detect.ssme import scenarios  # noqa\n")
    res = _lint(tmp_path, env_path=copy)
    assert res.returncode != 0
    assert "ssme_detect.detect.cusum -> ssme_detect.ssme.scenarios" in res.stdout
    assert "Generic stages know no engine BROKEN" in res.stdout


def test_every_top_level_module_is_a_layer_or_a_moved_alias() -> None:
    """The exhaustive layers contract may ignore only the aliases of moved modules."""
    (layers,) = [c for c in _contracts()["contracts"] if c["id"] == "layers"]
    ignored = set(layers["exhaustive_ignores"])
    aliases = {old.split(".", 1)[1] for old in MOVED if old.count(".") == 1}
    assert ignored == aliases | {"_version", "_moved"}


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_moved_module_keeps_its_old_path_with_a_warning(old: str) -> None:
    new = MOVED[old]
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"{old} moved to {new}"):
        aliased = importlib.import_module(old)
    assert aliased is importlib.import_module(new)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert importlib.import_module(old) is aliased  # once per session, not per import


def test_no_module_of_the_package_imports_an_old_path() -> None:
    """The package itself uses the new homes, so users see the warning only for their code."""
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        if path.name == "_moved.py":
            continue  # the table of old paths
        text = path.read_text()
        for old in MOVED:
            if (
                path.relative_to(PACKAGE).with_suffix("").as_posix().replace("/", ".")
                == old.split(".", 1)[1]
            ):
                continue
            if f"from {old} import" in text or f"import {old}\n" in text:
                offenders.append(f"{path.relative_to(PACKAGE)}: {old}")
    assert not offenders
