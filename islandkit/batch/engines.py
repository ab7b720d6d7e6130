"""Where islands run: the :class:`Engine` protocol the scheduler drives, a local process pool and a Dask cluster.

An engine takes tasks (the dicts :func:`~islandkit.batch.worker._work` reads) and hands back the
result dicts ``_work`` returns; a worker that dies surfaces as :class:`WorkerDied` from
:meth:`Engine.outcome`, a local pool that cannot take work as :class:`PoolBroken` from
:meth:`Engine.submit`. What to do about either (retries, isolation) is the scheduler's business.
"""
from __future__ import annotations

import asyncio
import logging
import os
import time
from contextlib import contextmanager
from typing import Hashable, Iterable, Iterator, Protocol, runtime_checkable

from .errors import BLAS_ENV, BatchError, BatchUsageError, PoolBroken, WorkerDied, _one_line
from .worker import _init_worker, _work

__all__ = ["Engine", "LocalEngine", "DaskEngine", "WorkerDied", "PoolBroken"]


@runtime_checkable
class Engine(Protocol):
    """What :class:`~islandkit.batch.scheduler.Scheduler` needs of a place to run islands.

    A handle is whatever :meth:`submit` returns (hashable: the scheduler keys its in-flight table by
    it); the scheduler only passes handles back to the same engine.
    """

    #: How many islands the scheduler keeps in flight at once.
    capacity: int
    #: Threads each island may use (the task's ``threads``).
    island_threads: int
    #: True if one worker's death breaks every task in flight (a local process pool): the
    #: scheduler then reruns those islands one at a time, so only the one that killed its worker
    #: is charged an attempt, and calls :meth:`restart`. False if the engine reschedules the other
    #: tasks of a lost worker itself (a Dask cluster): a death is then charged to its island alone.
    breaks_on_death: bool

    def submit(self, task: dict) -> Hashable:
        """Start one island; raise :class:`PoolBroken` if the engine cannot take work until :meth:`restart`."""

    def wait(self, handles: Iterable[Hashable], timeout: float) -> list:
        """Block up to ``timeout`` seconds until at least one of ``handles`` is done; return the done ones."""

    def outcome(self, handle: Hashable) -> dict:
        """The result dict of a done task; raise :class:`WorkerDied` (with a one-line note) if its worker died."""

    def salvage(self, handle: Hashable) -> dict | None:
        """After a break: the result of a task that finished before its pool broke, None if it did not."""

    def restart(self) -> None:
        """A fresh pool after a break (every task in flight is lost)."""

    def close(self, kill: bool = False) -> None:
        """Stop: let running tasks end (``kill=False``) or stop them now (``kill=True``). Idempotent."""

    def finish(self) -> None:
        """Undo what the engine changed in this process (after :meth:`close`)."""


class LocalEngine:
    """A ProcessPoolExecutor, recreated when a worker dies."""

    breaks_on_death = True

    def __init__(self, workers: int, start_method: str) -> None:
        import multiprocessing

        self.workers = workers
        self.capacity = workers
        # The workers share the cores: an island gets its share, one thread when they fill the machine.
        self.island_threads = max(1, (os.cpu_count() or 1) // workers)
        self.context = multiprocessing.get_context(start_method)
        self.executor = None
        self._closing = None  # an executor shut down without waiting, joined by finish()
        self._procs: dict = {}
        self._saved_env: dict[str, str | None] = {}
        # Spawned workers read this before they import numpy, so BLAS starts with one thread.
        for key in BLAS_ENV:
            self._saved_env[key] = os.environ.get(key)
            os.environ.setdefault(key, "1")
        self._start()

    def _start(self) -> None:
        from concurrent.futures import ProcessPoolExecutor

        self.executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=self.context,
                                            initializer=_init_worker, initargs=(os.getpid(),))

    def submit(self, task: dict):
        from concurrent.futures.process import BrokenProcessPool

        try:
            handle = self.executor.submit(_work, task)
        except BrokenProcessPool:  # a worker died since the last look; the loop restarts the pool
            raise PoolBroken() from None
        # Keep the worker Process objects: after a break their exit codes say how a worker died.
        self._procs.update(getattr(self.executor, "_processes", None) or {})
        return handle

    def wait(self, handles: Iterable, timeout: float) -> list:
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(list(handles), timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def outcome(self, handle) -> dict:
        from concurrent.futures.process import BrokenProcessPool

        try:
            return handle.result()
        except BrokenProcessPool as exc:
            raise WorkerDied(self._death_note(exc)) from None

    def salvage(self, handle) -> dict | None:
        try:
            return handle.result(timeout=0) if handle.done() else None
        except Exception:  # noqa: BLE001 - BrokenProcessPool
            return None

    def _death_note(self, exc: BaseException) -> str:
        codes = []
        for proc in list(self._procs.values()):
            code = getattr(proc, "exitcode", None)
            if code not in (None, 0):
                codes.append(code)
        how = ""
        if codes:
            code = codes[0]
            how = f" (killed by signal {-code})" if code < 0 else f" (exit code {code})"
        return f"the worker process died{how} while running this island: out of memory, os._exit or a signal"

    def restart(self) -> None:
        self.close(kill=True)
        self._start()
        self._procs = {}

    def close(self, kill: bool = False) -> None:
        executor, self.executor = self.executor, None
        if executor is None:
            return
        if kill:
            procs = list(getattr(executor, "_processes", {}).values() or [])
            for proc in procs:
                try:
                    proc.terminate()
                except (OSError, AttributeError):
                    pass
            executor.shutdown(wait=False, cancel_futures=True)
            deadline = time.monotonic() + 3.0
            for proc in procs:
                try:
                    proc.join(max(0.0, deadline - time.monotonic()))
                    if proc.is_alive():
                        proc.kill()
                        proc.join(1.0)
                except (OSError, AttributeError, ValueError):
                    pass
        else:
            # Every result is in: the workers exit while the batch writes its manifest, summary and
            # index (a few tenths of a second of interpreter teardown each); finish() joins them.
            executor.shutdown(wait=False, cancel_futures=True)
            self._closing = executor

    def finish(self) -> None:
        closing, self._closing = self._closing, None
        if closing is not None:
            closing.shutdown(wait=True)
        for key, value in self._saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class DaskEngine:
    """One task per island on a Dask cluster; the cluster reschedules the tasks of a lost worker."""

    breaks_on_death = False

    def __init__(self, address: str, timeout: float) -> None:
        try:
            import distributed
        except ImportError:
            raise BatchUsageError('--scheduler needs Dask: pip install "islandkit[dask]"') from None
        self.distributed = distributed
        self.address = address
        _check_address(address)
        with _quiet_loggers():
            try:
                self.client = distributed.Client(address, timeout=timeout, set_as_default=False)
            except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError for a bad address
                raise BatchError(f"cannot reach the Dask scheduler at {address!r} within {timeout:g} s "
                                 f"({_one_line(exc)})") from None
        try:
            threads = sum(self.client.nthreads().values())
        except Exception:  # noqa: BLE001
            threads = 1
        self.capacity = max(2, 2 * threads)
        # A cluster's cores are its workers' threads, each kept busy with an island of its own.
        self.island_threads = 1

    def submit(self, task: dict):
        return self.client.submit(_work, task, pure=False, key=f"island-{task['seed']}-{task['attempt']}-"
                                                              f"{os.urandom(4).hex()}")

    def wait(self, handles: Iterable, timeout: float) -> list:
        try:
            with self.client.as_current():
                done, _ = self.distributed.wait(list(handles), timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            self._check_scheduler()
            return []
        except (Exception, asyncio.CancelledError) as exc:  # noqa: BLE001 - FuturesCancelledError is a BaseException
            self._check_scheduler(exc)
            raise
        return list(done)

    def _check_scheduler(self, exc: BaseException | None = None) -> None:
        """:class:`BatchError` in one line if the client has lost its scheduler (killed, or its host
        gone): its futures were cancelled for that reason, or it is closed or reconnecting."""
        status = str(getattr(self.client, "status", "running"))
        lost = exc is not None and ("connection-lost" in str(exc) or "lost the connection" in str(exc))
        if lost or status not in ("running", "newly-created") and (exc is not None or "clos" in status
                                                                    or "fail" in status):
            raise BatchError(f"lost the Dask scheduler at {self.address!r} (the connection closed; client "
                             f"{status}); the islands recorded so far are in the manifest: rerun the batch "
                             f"to go on") from None

    def outcome(self, handle) -> dict:
        try:
            return handle.result()
        except (Exception, asyncio.CancelledError) as exc:  # noqa: BLE001 - KilledWorker and friends
            self._check_scheduler(exc)
            if type(exc).__name__ == "KilledWorker":
                raise WorkerDied(f"the Dask workers running this island died ({_one_line(exc)})") from None
            raise WorkerDied(f"the Dask task failed: {_one_line(exc)}") from None

    def salvage(self, handle) -> dict | None:  # never asked: a cluster does not break (breaks_on_death is False)
        return None

    def restart(self) -> None:  # never asked: submit never raises PoolBroken
        pass

    def close(self, kill: bool = False) -> None:
        client, self.client = self.client, None
        if client is None:
            return
        if kill:  # an interrupted batch: drop what the cluster still runs for us
            try:
                client.cancel(list(client.futures), force=True)
            except Exception:  # noqa: BLE001
                pass
        with _quiet_loggers():
            try:
                client.close(timeout=5)
            except Exception:  # noqa: BLE001
                pass

    def finish(self) -> None:
        pass


def _check_address(address: str) -> None:
    """:class:`BatchUsageError` unless ``address`` reads as a scheduler address (``tcp://HOST:PORT``, or
    another scheme Dask knows): a malformed one would fail inside ``Client()``, whose half-built
    object then prints a traceback from its ``__del__`` seconds later."""
    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            _, port = parse_host_port(location)
            if not 0 < int(port) < 65536:
                raise ValueError(f"port {port} out of range")
    except (ValueError, TypeError) as exc:
        raise BatchUsageError(f"--scheduler {address!r}: not a scheduler address ({_one_line(exc)}); "
                              f"expected tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786") from None


@contextmanager
def _quiet_loggers() -> Iterator[None]:
    loggers = [logging.getLogger(n) for n in ("distributed", "distributed.client", "distributed.core",
                                                "distributed.comm", "tornado")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


#: The names the engines had inside the single-module ``islandkit.batch``.
_LocalEngine = LocalEngine
_DaskEngine = DaskEngine
