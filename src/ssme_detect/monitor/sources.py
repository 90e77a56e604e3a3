"""Where the lines come from: a file, standard input, a file still being written, a socket.

:func:`follow` reads a file as it grows (``tail -f``): complete lines only, waiting
``poll`` seconds at its end, and stopping after ``idle`` seconds without growth (None:
never). :func:`serve` accepts TCP connections with :mod:`asyncio` streams, each one
engine or several (one line per sample, a CSV header first or JSON objects), and hands
each line to a callback with the connection's own column parser; it stops after
``max_connections`` connections have closed (None: never).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from ssme_detect.core.errors import DataError

__all__ = ["follow", "serve"]


def follow(
    path: Path, *, idle: float | None = 5.0, poll: float = 0.02, wait_for: float = 10.0
) -> Iterator[str]:
    """Lines of ``path`` as it is written (module docstring); waits ``wait_for`` s for it
    to appear."""
    start = time.monotonic()
    while not path.exists():
        if time.monotonic() - start > wait_for:
            raise DataError(f"--follow: {str(path)!r} did not appear within {wait_for:g} s")
        time.sleep(poll)
    with path.open("r", encoding="utf-8", newline="") as fh:
        part = ""
        quiet_since = time.monotonic()
        while True:
            chunk = fh.readline()
            if chunk:
                quiet_since = time.monotonic()
                part += chunk
                if part.endswith("\n"):
                    yield part.rstrip("\r\n")
                    part = ""
                continue
            if idle is not None and time.monotonic() - quiet_since > idle:
                if part:
                    yield part
                return
            time.sleep(poll)


def serve(
    host: str,
    port: int,
    on_line: Callable[[int, str], None],
    *,
    on_listen: Callable[[str, int], None] | None = None,
    on_close: Callable[[int], None] | None = None,
    max_connections: int | None = None,
) -> None:
    """Serve TCP connections until ``max_connections`` have closed (module docstring).

    ``on_line(connection, line)`` gets every line; ``on_listen(host, port)`` the bound
    address (``port=0`` picks a free one); ``on_close(connection)`` each closed one.
    """

    async def main() -> None:
        done = asyncio.Event()
        closed = 0
        counter = 0

        async def handle(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            nonlocal closed, counter
            counter += 1
            conn = counter
            try:
                while True:
                    raw = await reader.readline()
                    if not raw:
                        break
                    on_line(conn, raw.decode("utf-8", errors="replace").rstrip("\r\n"))
            finally:
                writer.close()
                if on_close is not None:
                    on_close(conn)
                closed += 1
                if max_connections is not None and closed >= max_connections:
                    done.set()

        server = await asyncio.start_server(handle, host, port)
        bound = server.sockets[0].getsockname()
        if on_listen is not None:
            on_listen(str(bound[0]), int(bound[1]))
        async with server:
            await done.wait()

    asyncio.run(main())
