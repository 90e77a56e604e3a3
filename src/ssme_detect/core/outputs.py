"""The outputs of one command: checked before any work, written together or not at all.

A command declares its output files and folders, and its inputs, in an :class:`OutputPlan`
and runs inside it (``with OutputPlan(...):``). On entry every output is checked, before
anything is computed:

- a file output must not be a folder or a special file, its folder must exist and take a
  new file, and an existing read-only file is not replaced;
- a folder output must not be a file, and its nearest existing parent must take a new
  folder;
- no output may be one of the inputs (the same file, also through a link), lie inside an
  input folder, or coincide with another output.

While the plan is active, every write of the package that goes through
:func:`~ssme_detect.core.fileio.atomic_write` to a declared output is *staged*: a file output is
written to a hidden file beside it, a folder output's files to a hidden staging folder.
Nothing is visible under the final names until the command has finished without error;
then :meth:`OutputPlan.commit` moves everything into place with ``os.replace`` /
``os.rename`` (each atomic), with a Ctrl-C held until the moves are done, and rolls back
what it had moved if a move fails. On any error, Ctrl-C included, the staged files are
removed and the earlier versions of the outputs are left as they were. Writes to paths
that are not declared (the cache) are not staged.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

from ssme_detect.core.errors import ConfigError

__all__ = ["OutputPlan", "active_plan", "committed_outputs"]

_ACTIVE: contextvars.ContextVar[OutputPlan | None] = contextvars.ContextVar(
    "ssme_detect_output_plan", default=None
)
_COMMITTED: list[str] = []


def committed_outputs(*, reset: bool = False) -> list[str]:
    """The outputs committed in this process since the last reset (for the CLI's last line)."""
    out = list(_COMMITTED)
    if reset:
        _COMMITTED.clear()
    return out


def active_plan() -> OutputPlan | None:
    """The plan of the command now running, or None (library use: writes go straight out)."""
    return _ACTIVE.get()


def _resolved(path: Path) -> Path:
    return Path(os.path.realpath(path))


def _same(a: Path, b: Path) -> bool:
    if _resolved(a) == _resolved(b):
        return True
    try:
        return os.path.samefile(a, b)  # hard links
    except OSError:
        return False


def _inside(path: Path, folder: Path) -> bool:
    p, f = _resolved(path), _resolved(folder)
    return p != f and f in p.parents


def _nearest_existing(path: Path) -> Path:
    p = Path(os.path.abspath(path))
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def _can_create_in(folder: Path) -> str | None:
    """None if a new file can be made in ``folder``, else why not."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".ssme-detect-probe.", dir=folder)
    except OSError as exc:
        return exc.strerror or type(exc).__name__
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    return None


@dataclass
class _Folder:
    option: str
    final: Path
    existed: bool
    staging: Path | None = None
    requested: bool = False


@dataclass
class _File:
    option: str
    final: Path
    staged: Path | None = None


@dataclass
class OutputPlan:
    """Declared outputs and inputs of one command (see the module notes).

    Parameters
    ----------
    files, folders
        Output files and folders by the option that named them (``{"--json": path}``);
        None values are skipped. A file inside a declared folder is part of the folder.
    inputs
        Input files or folders by option; outputs may not be, or lie inside, any of them.
    """

    files: Mapping[str, Path | str | None] = field(default_factory=dict)
    folders: Mapping[str, Path | str | None] = field(default_factory=dict)
    inputs: Mapping[str, Path | str | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._files: list[_File] = []
        self._folders: list[_Folder] = []
        self._inputs: list[tuple[str, Path]] = []
        self._lock = threading.Lock()
        self._token: contextvars.Token[OutputPlan | None] | None = None
        self.committed: list[str] = []

    # -- checks -------------------------------------------------------------------------
    def check(self) -> None:
        """Check every output against the rules of the module notes; ConfigError if not."""
        from ssme_detect.core.fileio import check_path

        self._inputs = [
            (opt, check_path(opt, p)) for opt, p in self.inputs.items() if p is not None
        ]
        folders = [(o, check_path(o, p)) for o, p in self.folders.items() if p is not None]
        files = [(o, check_path(o, p)) for o, p in self.files.items() if p is not None]
        self._check_against_inputs([*folders, *files])  # before any probe file is made
        for opt, p in folders:
            self._check_folder(opt, p)
            self._folders.append(_Folder(opt, p, p.exists()))
        # outermost first: a folder declared inside another is staged with it
        self._folders.sort(key=lambda f: len(Path(os.path.abspath(f.final)).parts))
        for opt, p in files:
            if self._folder_of(p) is None:
                self._check_file(opt, p)
            else:
                self._check_file_in_folder(opt, p)
            self._files.append(_File(opt, p))

    def _check_against_inputs(self, outs: list[tuple[str, Path]]) -> None:
        for opt, p in outs:
            for iopt, ip in self._inputs:
                if _same(p, ip) or (ip.exists() and p.exists() and os.path.samefile(p, ip)):
                    raise ConfigError(
                        f"{opt}: {str(p)!r} is also the input {iopt}; an output never "
                        "overwrites an input"
                    )
                if ip.is_dir() and _inside(p, ip):
                    raise ConfigError(
                        f"{opt}: {str(p)!r} lies inside the input folder {iopt} "
                        f"{str(ip)!r}; write outputs elsewhere"
                    )
        for i, (opt, p) in enumerate(outs):
            for opt2, p2 in outs[i + 1 :]:
                if _same(p, p2):
                    raise ConfigError(f"{opt} and {opt2} are the same path {str(p)!r}")

    @staticmethod
    def _check_existing_file(opt: str, p: Path) -> None:
        if p.exists() or p.is_symlink():
            if p.is_dir():
                raise ConfigError(f"{opt}: {str(p)!r} is a folder; expected a file name")
            if not p.is_file():
                raise ConfigError(
                    f"{opt}: {str(p)!r} is not a regular file (outputs are written by "
                    "replacing the file)"
                )
            if not os.access(p, os.W_OK):
                raise ConfigError(f"{opt}: {str(p)!r} is read-only; it is not replaced")

    def _check_file(self, opt: str, p: Path) -> None:
        self._check_existing_file(opt, p)
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.exists():
            raise ConfigError(f"{opt}: the folder {str(parent)!r} of {str(p)!r} does not exist")
        if not parent.is_dir():
            raise ConfigError(
                f"{opt}: {str(_nearest_file(parent))!r} is a file, so {str(p)!r} cannot be written"
            )
        why = _can_create_in(parent)
        if why is not None:
            raise ConfigError(f"{opt}: cannot write in the folder {str(parent)!r} ({why})")

    def _check_file_in_folder(self, opt: str, p: Path) -> None:
        """A file in a declared folder: its folder is declared, or exists, or is made by
        the plan only if it is declared; a file on the way is refused."""
        self._check_existing_file(opt, p)
        parent = p.parent if str(p.parent) else Path(".")
        if parent.is_dir() or any(_same(parent, f.final) for f in self._folders):
            return
        blocker = _nearest_existing(parent)
        if blocker.is_file():
            raise ConfigError(f"{opt}: {str(blocker)!r} is a file, so {str(p)!r} cannot be written")
        raise ConfigError(f"{opt}: the folder {str(parent)!r} of {str(p)!r} does not exist")

    @staticmethod
    def _check_folder(opt: str, p: Path) -> None:
        if p.exists():
            if not p.is_dir():
                raise ConfigError(f"{opt}: {str(p)!r} is a file; expected a folder")
            why = _can_create_in(p)
            if why is not None:
                raise ConfigError(f"{opt}: cannot write in the folder {str(p)!r} ({why})")
            return
        base = _nearest_existing(p)
        if not base.is_dir():
            raise ConfigError(
                f"{opt}: {str(base)!r} is a file, so the folder {str(p)!r} cannot be made"
            )
        why = _can_create_in(base)
        if why is not None:
            raise ConfigError(f"{opt}: cannot make the folder {str(p)!r} in {str(base)!r} ({why})")

    # -- staging ------------------------------------------------------------------------
    def _folder_of(self, p: Path) -> _Folder | None:
        for f in self._folders:  # outermost first
            if p == f.final or _inside(p, f.final):
                return f
        return None

    def _staging(self, f: _Folder) -> Path:
        if f.staging is None:
            base = f.final if f.existed else _nearest_existing(f.final)
            name = Path(os.path.abspath(f.final)).name or "output"
            f.staging = Path(tempfile.mkdtemp(prefix=f".{name}.staging.", dir=base))
        return f.staging

    def _refuse_input(self, p: Path) -> None:
        for iopt, ip in self._inputs:
            if _same(p, ip):
                raise ConfigError(
                    f"the output {str(p)!r} would overwrite the input {iopt}; nothing written"
                )

    @staticmethod
    def _refuse_blocked(f: _Folder, path: Path, as_folder: bool) -> None:
        """Refuse a write whose final path, inside an existing folder output, is blocked: a
        file where a folder is needed on the way, or a folder where the file goes."""
        final = Path(os.path.abspath(f.final))
        target = Path(os.path.abspath(path))
        for q in [*reversed(target.parents), target]:
            if q == final or final not in q.parents:
                continue
            if q != target and q.exists() and not q.is_dir():
                raise ConfigError(
                    f"{f.option}: {str(q)!r} is a file where the command writes the folder "
                    f"{str(q)!r}; move it away"
                )
        if as_folder and target.exists() and not target.is_dir():
            raise ConfigError(f"{f.option}: {str(target)!r} is a file; expected a folder")
        if not as_folder and target.is_dir():
            raise ConfigError(f"{f.option}: {str(target)!r} is a folder where a file goes")

    def route(self, path: Path) -> Path | None:
        """Where a write to ``path`` goes now: its staging path, or None if undeclared."""
        with self._lock:
            for fl in self._files:
                if _same(path, fl.final) and self._folder_of(fl.final) is None:
                    if fl.staged is None:
                        fd, tmp = tempfile.mkstemp(
                            prefix=f".{fl.final.name}.",
                            suffix=".partial",
                            dir=fl.final.parent if str(fl.final.parent) else ".",
                        )
                        os.close(fd)
                        fl.staged = Path(tmp)
                    return fl.staged
            f = self._folder_of(path)
            if f is None:
                return None
            self._refuse_input(path)
            self._refuse_blocked(f, path, as_folder=False)
            rel = Path(os.path.abspath(path)).relative_to(os.path.abspath(f.final))
            out = self._staging(f) / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            return out

    def folder(self, path: Path) -> bool:
        """Note that the folder ``path`` is wanted; True if the plan makes it at commit."""
        with self._lock:
            f = self._folder_of(path)
            if f is None:
                return False
            f.requested = True
            if path != f.final:
                self._refuse_blocked(f, path, as_folder=True)
                rel = Path(os.path.abspath(path)).relative_to(os.path.abspath(f.final))
                (self._staging(f) / rel).mkdir(parents=True, exist_ok=True)
            return True

    # -- commit / discard ---------------------------------------------------------------
    def _moves(self) -> list[tuple[Path, Path]]:
        moves: list[tuple[Path, Path]] = []
        for fl in self._files:
            if fl.staged is not None:
                moves.append((fl.staged, fl.final))
        for f in self._folders:
            if f.staging is None:
                continue
            if not f.final.exists():
                moves.append((f.staging, f.final))
                continue
            for root, _dirs, names in os.walk(f.staging):
                for n in names:
                    src = Path(root) / n
                    moves.append((src, f.final / src.relative_to(f.staging)))
        return moves

    def commit(self) -> None:
        """Move every staged output into place, all or none.

        A Ctrl-C is held until the moves and the clean-up are done; a move that fails
        rolls back those before it (earlier versions restored, new files and the folders
        made for them removed) and re-raises.
        """
        # a handler that only notes the signal: masking SIGINT in the main thread would not
        # do, since the kernel then hands it to another thread (numba's, BLAS's), and Python
        # raises KeyboardInterrupt in the main thread all the same
        got: list[int] = []
        previous: Any = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, lambda signum, _frame: got.append(signum))
        try:
            self._commit()
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
        if got and previous is not signal.SIG_IGN:
            raise KeyboardInterrupt  # after every output is in place and the clean-up is done

    def _commit(self) -> None:
        done: list[tuple[Path, Path | None, bool]] = []  # final, backup, is-new-folder
        made: list[Path] = []  # folders made for the outputs, outermost first
        pending: Path | None = None  # a backup made for a move that has not happened yet

        def parents_of(dst: Path) -> None:
            missing = [q for q in [*reversed(dst.parents)] if not q.exists()]
            for q in missing:
                q.mkdir()
                made.append(q)

        try:
            for f in self._folders:  # requested but empty folders are still made
                if f.requested and f.staging is None and not f.final.exists():
                    parents_of(f.final / "x")
            for src, dst in self._moves():
                parents_of(dst)
                if src.is_dir():  # a whole new folder: one rename
                    os.rename(src, dst)
                    done.append((dst, None, True))
                    continue
                backup: Path | None = None
                if dst.exists():
                    backup = dst.with_name(f".{dst.name}.{os.getpid()}.backup")
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(backup)
                    pending = backup
                    try:
                        os.link(dst, backup)
                    except OSError:  # no hard links on this file system
                        shutil.copy2(dst, backup)
                os.replace(src, dst)
                done.append((dst, backup, False))
                pending = None
        except BaseException:
            if pending is not None:
                with contextlib.suppress(OSError):
                    os.unlink(pending)
            for dst, backup, new_folder in reversed(done):
                with contextlib.suppress(OSError):
                    if new_folder:
                        shutil.rmtree(dst)
                    elif backup is not None:
                        os.replace(backup, dst)
                    else:
                        os.unlink(dst)
            for q in reversed(made):
                with contextlib.suppress(OSError):
                    q.rmdir()  # only if empty: a folder made for the outputs, nothing else
            self.discard()
            raise
        for _dst, backup, _ in done:
            if backup is not None:
                with contextlib.suppress(OSError):
                    os.unlink(backup)
        self.discard()
        self.committed = [str(f.final) for f in self._folders] + [
            str(fl.final) for fl in self._files if self._folder_of(fl.final) is None
        ]
        _COMMITTED.extend(self.committed)

    def discard(self) -> None:
        """Remove every staged file and folder (the outputs' earlier versions stay)."""
        for fl in self._files:
            if fl.staged is not None:
                with contextlib.suppress(OSError):
                    os.unlink(fl.staged)
                fl.staged = None
        for f in self._folders:
            if f.staging is not None:
                shutil.rmtree(f.staging, ignore_errors=True)
                f.staging = None

    # -- context manager ----------------------------------------------------------------
    def __enter__(self) -> OutputPlan:
        self.check()
        self._token = _ACTIVE.set(self)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._token is not None:
            _ACTIVE.reset(self._token)
            self._token = None
        try:
            if exc_type is None:
                self.commit()
        finally:  # also when a Ctrl-C lands here, before commit() holds it off
            self.discard()


def _nearest_file(path: Path) -> Path:
    p = Path(os.path.abspath(path))
    while p.parent != p and not p.is_file():
        p = p.parent
    return p


@contextlib.contextmanager
def no_plan() -> Iterator[None]:
    """Run a block with no active plan (writes go straight out)."""
    token = _ACTIVE.set(None)
    try:
        yield
    finally:
        _ACTIVE.reset(token)
