"""Where the benchmark's tasks run: joblib's processes, a local Dask cluster or a remote one.

Every task is deterministic and single-threaded (:mod:`~ssme_detect.bench.tasks`), so the
result depends on the settings alone, not on the scheduler or the number of workers.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.core.parallel import parallel_map

__all__ = ["CONNECT_TIMEOUT_S", "map_conditions", "scheduler_context"]

CONNECT_TIMEOUT_S = 5.0
"""How long a ``tcp://`` Dask scheduler has to answer before the benchmark gives up."""


@contextlib.contextmanager
def scheduler_context(scheduler: Any) -> Iterator[Any]:
    """``None``: joblib's processes; ``"local:N"``: a Dask LocalCluster of N workers;
    ``"tcp://..."``: that Dask scheduler; a ``distributed.Client``: that client."""
    if scheduler is None:
        yield None
        return
    try:
        import joblib
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError(
            "scheduler needs dask.distributed (pip install 'ssme-detect[cluster]')"
        ) from None
    if isinstance(scheduler, Client):
        with joblib.parallel_config(backend="dask"):
            yield scheduler
        return
    if not isinstance(scheduler, str):
        raise ConfigError(
            f"scheduler must be 'local:N', a 'tcp://host:port' address or a Client; got "
            f"{describe(scheduler)}"
        )
    if scheduler.startswith("local:"):
        try:
            n = int(scheduler.split(":", 1)[1])
        except ValueError:
            n = 0
        if n < 1:
            raise ConfigError(
                f"scheduler 'local:N' needs N >= 1 workers; got {describe(scheduler)}"
            )
        with (
            LocalCluster(n_workers=n, threads_per_worker=1, dashboard_address=None) as cluster,
            Client(cluster) as client,
            joblib.parallel_config(backend="dask"),
        ):
            yield client
        return
    if not scheduler.startswith("tcp://"):
        raise ConfigError(
            f"scheduler must be 'local:N' or a 'tcp://host:port' address; got {describe(scheduler)}"
        )
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(
            f"scheduler {scheduler!r} did not answer within {CONNECT_TIMEOUT_S:g} s "
            f"({type(exc).__name__}); is a Dask scheduler listening there?"
        ) from None
    with client, joblib.parallel_config(backend="dask"):
        yield client


def map_conditions(
    fn: Callable[..., Any],
    args: Sequence[tuple[Any, ...]],
    *,
    n_jobs: int,
    label: str,
) -> list[Any]:
    # results arrive in submission order, one per condition, as the workers finish them
    return parallel_map(fn, args, n_jobs=n_jobs, label=label)
