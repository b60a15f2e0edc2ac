"""A batch of candidates scored here, on local processes, or on a Dask cluster (ROS-free).

A search scores a generation's candidates with a batched function ``fn(chunk, *shared)`` (one
cost per candidate, e.g. :func:`~dea_plant_sim.identification.loss_batch` with the records
shared). :class:`ChunkedMap` splits the candidates into contiguous chunks, one per worker,
scores them where it was told to, and puts the costs back in order. Each candidate's cost
depends only on the candidate (the batched simulation never mixes plants), so the costs, and a
seeded search's path, are the same whichever runs them.

- ``workers=1`` (the default): in this process, one batch.
- ``workers=N``: N local processes (started with ``spawn``: no state inherited from the
  caller), the shared arguments sent to each once.
- ``scheduler="tcp://host:8786"``: the workers of a running Dask distributed cluster
  (``dask scheduler``, ``dask worker ADDRESS``); the shared arguments are scattered to every
  worker once, each chunk is a task.
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

BatchFn = Callable[..., Sequence[float] | NDArray[np.float64]]

_shared: tuple[BatchFn, tuple[Any, ...]] | None = None  # in a local worker process


def _install(fn: BatchFn, shared: tuple[Any, ...]) -> None:
    global _shared  # the worker process's one copy of the shared arguments
    _shared = (fn, shared)


def _run_installed(chunk: list[Any]) -> NDArray[np.float64]:
    assert _shared is not None, "the worker process was not initialised"
    fn, shared = _shared
    return np.asarray(fn(chunk, *shared), dtype=np.float64)


def _run(fn: BatchFn, chunk: list[Any], *shared: Any) -> NDArray[np.float64]:  # noqa: ANN401
    return np.asarray(fn(chunk, *shared), dtype=np.float64)


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS``, as a search's command line takes them."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=_positive_int, default=1, help="local processes to score on (1: this one)"
    )
    where.add_argument(
        "--scheduler", help="a Dask distributed scheduler's address (tcp://host:8786) to score on"
    )


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        msg = f"must be >= 1, got {value}"
        raise argparse.ArgumentTypeError(msg)
    return value


def split(items: Sequence[Any], parts: int) -> list[list[Any]]:
    """``items`` in at most ``parts`` contiguous chunks of near-equal length, in order."""
    if parts < 1:
        msg = f"parts must be >= 1, got {parts}"
        raise ValueError(msg)
    bounds = np.linspace(0, len(items), min(parts, max(len(items), 1)) + 1).round().astype(int)
    return [list(items[a:b]) for a, b in itertools.pairwise(bounds) if b > a]


class ChunkedMap:
    """``fn(chunk, *shared)`` over chunks of candidates, here, on processes or on Dask.

    Args:
        fn: A module-level function (it is pickled by name), one cost per candidate.
        shared: Arguments every chunk is scored with (sent to each worker once).
        workers: Local processes (1: this process).
        scheduler: A Dask scheduler's address; then ``workers`` is not used.
        connect_timeout: s to wait for the scheduler to answer.

    Raises:
        ValueError: If ``workers`` < 1, or both are given.
        RuntimeError: If the Dask scheduler cannot be reached, or has no workers.

    """

    def __init__(
        self,
        fn: BatchFn,
        shared: tuple[Any, ...] = (),
        *,
        workers: int = 1,
        scheduler: str | None = None,
        connect_timeout: float = 10.0,
    ) -> None:
        """Start the local processes, or connect to the cluster."""
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            msg = f"workers must be an integer >= 1, got {workers!r}"
            raise ValueError(msg)
        if scheduler is not None and workers != 1:
            msg = "give workers or a scheduler, not both"
            raise ValueError(msg)
        self._fn, self._shared = fn, shared
        self._pool: ProcessPoolExecutor | None = None
        self._client: Any = None
        self._scattered: list[Any] = []
        self.parts = workers
        if scheduler is not None:
            self._connect(scheduler, connect_timeout)
        elif workers > 1:
            self._pool = ProcessPoolExecutor(
                workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_install,
                initargs=(fn, shared),
            )

    def _connect(self, scheduler: str, timeout: float) -> None:
        from distributed import Client  # only a cluster run needs Dask

        try:
            self._client = Client(scheduler, timeout=f"{timeout}s")  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError) as error:
            msg = f"cannot reach the Dask scheduler at {scheduler}: {error}"
            raise RuntimeError(msg) from error
        threads = sum(self._client.nthreads().values())
        if threads == 0:
            self._client.close()
            msg = f"the Dask scheduler at {scheduler} has no workers"
            raise RuntimeError(msg)
        self.parts = threads
        self._scattered = [self._client.scatter(a, broadcast=True) for a in self._shared]

    @property
    def where(self) -> str:
        """Where the chunks run, for a log line."""
        if self._client is not None:
            return f"Dask at {self._client.scheduler.address} ({self.parts} worker threads)"
        if self._pool is not None:
            return f"{self.parts} local processes"
        return "this process"

    def __call__(self, items: Sequence[Any]) -> NDArray[np.float64]:
        """The costs of ``items``, in order."""
        chunks = split(items, self.parts)
        if self._client is not None:
            futures = self._client.map(
                _run,
                [self._fn] * len(chunks),
                chunks,
                *[[s] * len(chunks) for s in self._scattered],
                pure=False,
            )
            parts = self._client.gather(futures)
        elif self._pool is not None:
            parts = list(self._pool.map(_run_installed, chunks))
        else:
            parts = [_run(self._fn, chunk, *self._shared) for chunk in chunks]
        return np.concatenate(parts) if parts else np.zeros(0)

    def close(self) -> None:
        """Stop the local processes, or leave the cluster (it keeps running)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> ChunkedMap:
        """The map itself."""
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        """:meth:`close`."""
        self.close()
