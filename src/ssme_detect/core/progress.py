"""Progress of long steps, reported to whoever listens (the command line), silent otherwise.

Library code marks its long steps with :func:`stage` (a line: "simulating 25 experiments")
and its loops of known length with :func:`track` (a bar with an estimate of the time
left). Nothing is shown unless a :class:`Reporter` is installed with :func:`reporting`;
the command line installs one that writes to standard error, off with ``--quiet``, so
progress never mixes with a command's results on standard output.
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from collections.abc import Iterable, Iterator
from typing import Protocol, TypeVar

__all__ = ["Reporter", "TextReporter", "active_reporter", "reporting", "stage", "track"]

T = TypeVar("T")


class Reporter(Protocol):
    """What a progress listener offers."""

    def stage(self, message: str) -> None:
        """A step starts."""

    def advance(self, description: str, done: int, total: int) -> None:
        """``done`` of ``total`` items of a loop are finished."""


_REPORTER: contextvars.ContextVar[Reporter | None] = contextvars.ContextVar(
    "ssme_detect_progress", default=None
)


def active_reporter() -> Reporter | None:
    """The installed reporter, or None."""
    return _REPORTER.get()


def stage(message: str) -> None:
    """Report that a step starts (no-op without a reporter)."""
    r = _REPORTER.get()
    if r is not None:
        r.stage(message)


def track(items: Iterable[T], description: str, total: int | None = None) -> Iterator[T]:
    """Iterate ``items``, reporting each one done (no-op without a reporter)."""
    r = _REPORTER.get()
    if r is None:
        yield from items
        return
    n = total if total is not None else len(items)  # type: ignore[arg-type]
    r.advance(description, 0, n)
    for k, item in enumerate(items, start=1):
        yield item
        r.advance(description, k, n)


@contextlib.contextmanager
def reporting(reporter: Reporter | None) -> Iterator[None]:
    """Install ``reporter`` for the block (None: silence)."""
    token = _REPORTER.set(reporter)
    try:
        yield
    finally:
        _REPORTER.reset(token)


class TextReporter:
    """Plain lines on a stream: each stage with the time since the start, loops with an ETA.

    Parameters
    ----------
    write
        Writes one line (e.g. ``lambda s: print(s, file=sys.stderr)``).
    every_s
        Least time between two lines of one loop (its first and last are always shown).
    """

    def __init__(self, write: object, every_s: float = 5.0) -> None:
        self._write = write
        self._t0 = time.perf_counter()
        self._every = every_s
        self._loops: dict[str, tuple[float, float]] = {}  # description -> (start, last shown)

    def _line(self, text: str) -> None:
        self._write(f"[{time.perf_counter() - self._t0:6.1f} s] {text}")  # type: ignore[operator]

    def stage(self, message: str) -> None:
        """Print the stage with the time since the start."""
        self._line(message)

    def advance(self, description: str, done: int, total: int) -> None:
        """Print the loop's state at its start, its end, and at most every ``every_s``."""
        now = time.perf_counter()
        if done == 0 or description not in self._loops:
            self._loops[description] = (now, now)
            if done == 0:
                self._line(f"{description}: 0/{total}")
                return
        start, last = self._loops[description]
        if done < total and now - last < self._every:
            return
        self._loops[description] = (start, now)
        rate = (now - start) / max(done, 1)
        left = "" if done >= total else f", about {rate * (total - done):.0f} s left"
        self._line(f"{description}: {done}/{total}{left}")
