"""Parallel execution backends for sweeps, all through joblib.

``local`` is joblib's own process pool (loky); ``dask`` and ``ray`` run the
same tasks on a cluster through ``joblib.parallel_config(backend=...)``, so
nothing else changes.  Each needs its extra; a missing one is a one-line error
naming it.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
from collections.abc import Callable, Iterator

from ..errors import DrumcError

BACKENDS = ("dask", "ray")
EXTRAS = {"joblib": "sweep", "dask": "dask", "ray": "ray"}


class MissingExtra(DrumcError):
    """A parallel backend whose packages are not installed."""


def require(module: str, what: str) -> None:
    if importlib.util.find_spec(module) is None:
        extra = EXTRAS[module]
        raise MissingExtra(f"{what} needs the '{extra}' extra: pip install 'drumc[{extra}]'")


def check_backend(jobs: int, backend: str | None) -> None:
    """Fail early, before any work, if the packages for ``jobs``/``backend`` are missing."""
    if jobs != 1 or backend is not None:
        require("joblib", f"drumc sweep -j {jobs}" if backend is None else "drumc sweep")
    if backend == "dask":
        require("dask", "--backend dask")
        if importlib.util.find_spec("distributed") is None:
            require("distributed", "--backend dask")
    elif backend == "ray":
        require("ray", "--backend ray")


def parallel_map(
    fn: Callable,
    argument_tuples: list[tuple],
    jobs: int,
    backend: str | None,
    scheduler: str | None = None,
) -> Iterator:
    """``fn(*args)`` for every tuple, in order, as results arrive."""
    from joblib import Parallel, delayed, parallel_config

    with (
        _cluster(backend, jobs, scheduler),
        parallel_config(backend=backend or "loky", n_jobs=jobs),
    ):
        # Tasks are already batched to ~0.1 s each (run.chunks): one per dispatch.
        yield from Parallel(batch_size=1, return_as="generator")(
            delayed(fn)(*args) for args in argument_tuples
        )


@contextlib.contextmanager
def _cluster(backend: str | None, jobs: int, scheduler: str | None):
    """A dask client (the given scheduler, else a local cluster), or ray registered."""
    if backend == "dask":
        from dask.distributed import Client

        address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
        client = (
            Client(address) if address else Client(n_workers=max(jobs, 1), threads_per_worker=1)
        )
        try:
            yield
        finally:
            client.close()
    elif backend == "ray":
        from ray.util.joblib import register_ray

        register_ray()
        yield
    else:
        yield
