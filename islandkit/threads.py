"""How many threads one island's work may use: every core in ``islandkit export``, one in a batch worker.

A single export has the machine to itself, so the png stage encodes on a second thread and KD-tree
queries spread over all cores. In a batch every core already runs its own island (one worker
process each); threads inside an island would then only take turns with the other workers' islands
and add switching, so batch workers run their islands inside :func:`limit_threads` with their share
of the cores (one each when there are as many workers as cores).
"""
from __future__ import annotations

import os
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from contextlib import contextmanager
from contextvars import ContextVar, copy_context
from typing import Callable, Iterator

__all__ = ["island_threads", "limit_threads", "island_executor", "THREADS_ENV"]

#: Environment variable that caps the threads of every island in this process (an integer >= 1).
THREADS_ENV = "ISLANDKIT_THREADS"

# A context variable, not a global: a Dask worker may run islands on several threads at once.
_limit: ContextVar[int | None] = ContextVar("islandkit_island_threads", default=None)


def island_threads() -> int:
    """The threads one island may use here: the limit of the enclosing :func:`limit_threads`, else ``ISLANDKIT_THREADS``
    when it is a positive integer, else the number of cores."""
    limit = _limit.get()
    if limit is not None:
        return limit
    try:
        value = int(os.environ.get(THREADS_ENV, ""))
    except ValueError:
        value = 0
    return value if value >= 1 else (os.cpu_count() or 1)


@contextmanager
def limit_threads(threads: int) -> Iterator[None]:
    """Let each island in the block use at most ``threads`` threads (1: the calling thread alone)."""
    token = _limit.set(max(1, int(threads)))
    try:
        yield
    finally:
        _limit.reset(token)


class _Inline(Executor):
    """An executor that runs each call at once on the calling thread (the one-thread case)."""

    def submit(self, fn: Callable, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to whoever reads the result, as a pool would
            future.set_exception(exc)
        return future


class _ContextPool(ThreadPoolExecutor):
    """A thread pool whose calls run in a copy of the submitting thread's context variables: the
    export's memoized products, progress callback and thread limit reach the worker threads."""

    def submit(self, fn: Callable, /, *args, **kwargs) -> Future:
        return super().submit(copy_context().run, fn, *args, **kwargs)


def island_executor(max_workers: int) -> Executor:
    """A thread pool of at most ``max_workers`` threads, or an inline executor when the island may
    use one thread only. Use it as a context manager, like ``ThreadPoolExecutor``; each call runs
    in a copy of the caller's context (so :func:`islandkit.formats.memoized` results are shared)."""
    threads = min(max_workers, island_threads())
    return _ContextPool(max_workers=threads) if threads > 1 else _Inline()
