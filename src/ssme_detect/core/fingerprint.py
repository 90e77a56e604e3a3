"""A fingerprint of the code behind a result: what cache keys and shipped models are keyed on.

:func:`code_fingerprint` hashes the source of a module of the package and of every module
of the package it imports, directly or not (each ``import`` statement anywhere in the file,
function-level ones included, but not those under ``if TYPE_CHECKING:``, which never run;
and the ``__init__`` of every package on the way), together
with the package's data files (those in its ``data/`` folders). A cached or shipped result
made by other code (an edited engine, identification or classifier, a changed thermo table)
therefore has another key and is never returned; code the result does not depend on (the
command line, the benchmark, the gap tool) does not change the key.

The hash is of the files' bytes, so it is the same on every machine and Python version for
the same checkout.
"""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

from ssme_detect.core.errors import ConfigError, describe

__all__ = ["code_fingerprint", "module_closure"]

_ROOT = Path(__file__).resolve().parent.parent  # the package, above core/
_PACKAGE = "ssme_detect"
_SKIP_DIRS = {"__pycache__", "shipped"}
_SKIP_SUFFIXES = {".pyc", ".nbi", ".nbc", ".py"}


def _file_of(module: str) -> Path | None:
    parts = module.split(".")
    if parts[0] != _PACKAGE:
        return None
    base = _ROOT.joinpath(*parts[1:])
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node of ``tree`` but those under ``if TYPE_CHECKING:``: imports for type
    checkers only never run, so the code behind a result does not include them."""
    out: list[ast.AST] = []
    todo: list[ast.AST] = [tree]
    while todo:
        node = todo.pop()
        out.append(node)
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            todo.extend(node.orelse)
            continue
        todo.extend(ast.iter_child_nodes(node))
    return out


def _imports(module: str, path: Path) -> set[str]:
    tree = ast.parse(path.read_bytes(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    here = module.split(".") if is_pkg else module.split(".")[:-1]
    out: set[str] = set()
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                prefix = ".".join([*base, node.module] if node.module else base)
            else:
                prefix = node.module or ""
            out.add(prefix)
            out.update(f"{prefix}.{a.name}" for a in node.names)  # submodules imported by name
    return {m for m in out if m == _PACKAGE or m.startswith(_PACKAGE + ".")}


@functools.cache
def module_closure(module: str) -> tuple[str, ...]:
    """``module`` and every package module it imports, transitively, sorted."""
    if _file_of(module) is None:
        raise ConfigError(f"module must be a module of {_PACKAGE}; got {describe(module)}")
    seen: set[str] = set()
    todo = [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        path = _file_of(m)
        if path is None:
            continue  # a name imported from a module, not a module
        seen.add(m)
        parts = m.split(".")
        todo.extend(".".join(parts[:k]) for k in range(1, len(parts)))  # parent packages
        todo.extend(_imports(m, path))
    return tuple(sorted(seen))


def _data_files() -> list[Path]:
    """The files of every ``data/`` folder of the package (the thermo table): what the code
    reads besides itself. Other stray files (editor backups) do not change the key."""
    out = []
    for p in sorted(_ROOT.rglob("*")):
        rel = p.relative_to(_ROOT)
        if (
            p.is_file()
            and "data" in rel.parts[:-1]
            and not (set(rel.parts) & _SKIP_DIRS)
            and p.suffix not in _SKIP_SUFFIXES
            and not p.name.startswith(".")
        ):
            out.append(p)
    return out


@functools.cache
def code_fingerprint(module: str) -> str:
    """SHA-256 (hex, 16 characters) of ``module``'s import closure and the data files.

    Parameters
    ----------
    module
        A module of the package, e.g. ``"ssme_detect.ident.linked"``.
    """
    h = hashlib.sha256()
    for m in module_closure(module):
        path = _file_of(m)
        if path is not None:  # module_closure keeps resolvable modules only
            h.update(m.encode() + b"\0" + path.read_bytes() + b"\0")
    for p in _data_files():
        h.update(str(p.relative_to(_ROOT)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]
