"""Progress: the ``report`` channel stages and writers speak into, and the stderr display of the command line.

Writers keep their plain ``write(island, folder, name, options)`` signature; an export sets the
callback for its duration (:func:`reporting`), and writers that stream or take long call
:func:`report` with how far they are. :class:`StderrProgress` shows it: a tqdm bar on a terminal,
plain stage lines otherwise.
"""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Callable, Iterator, TextIO

__all__ = ["StderrProgress", "reporting", "report"]

_callback: ContextVar[Callable[[str, int, int], None] | None] = ContextVar("islandkit_progress", default=None)


@contextmanager
def reporting(callback: Callable[[str, int, int], None] | None) -> Iterator[None]:
    """Send :func:`report` calls made inside the block to ``callback(stage, done, total)``."""
    token = _callback.set(callback)
    try:
        yield
    finally:
        _callback.reset(token)


def report(stage: str, done: int, total: int) -> None:
    """Tell the current export's progress callback (if any) that ``done`` of ``total`` are finished."""
    callback = _callback.get()
    if callback is not None:
        callback(stage, done, total)

# Runs shorter than this print nothing, and neither do stages shorter than the second figure:
# a progress line for a blink of work is noise.
_QUIET_FOR_SECONDS = 1.0
_STAGE_WORTH_A_LINE = 0.25


class StderrProgress:
    """A ``progress(stage, done, total)`` callback that reports to a stream.

    On a terminal, stages that report steps (Lloyd iterations, cells written) get a tqdm bar while
    they run; on a terminal and elsewhere (logs, CI, pipes), every stage that took a noticeable time
    gets one line when it finishes, once the run has taken longer than a second. ``quiet``
    silences everything; ``timings`` collects each stage's wall time for ``--verbose``.
    """

    def __init__(self, stream: TextIO | None = None, *, quiet: bool = False) -> None:
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.is_terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self._stage_start = self.start
        self._bar = None
        self._bar_stage: str | None = None
        self.timings: dict[str, float] = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.quiet:
            if done >= total:
                self._finish_stage(stage, now)
            return
        if total > 1 and self.is_terminal:
            self._update_bar(stage, done, total)
        if done >= total:
            self._close_bar()
            elapsed_stage = self._finish_stage(stage, now)
            # The bar (leave=False) clears itself; this line stays, on a terminal and in a log alike.
            if now - self.start > _QUIET_FOR_SECONDS and elapsed_stage > _STAGE_WORTH_A_LINE:
                print(f"islandkit: {stage} done in {elapsed_stage:.2f} s ({now - self.start:.1f} s elapsed)",
                      file=self.stream, flush=True)

    def _finish_stage(self, stage: str, now: float) -> float:
        elapsed = now - self._stage_start
        self.timings[stage] = self.timings.get(stage, 0.0) + elapsed
        self._stage_start = now
        return elapsed

    def _update_bar(self, stage: str, done: int, total: int) -> None:
        if self._bar_stage != stage:
            self._close_bar()
            from tqdm import tqdm

            cells = total > 1000  # the streaming writers count cells; the others count a few steps
            self._bar = tqdm(total=total, desc=f"islandkit: {stage}", unit="cell" if cells else "step",
                             unit_scale=cells, file=self.stream, leave=False)
            self._bar_stage = stage
        assert self._bar is not None
        self._bar.update(done - self._bar.n)

    def _close_bar(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            self._bar_stage = None

    def close(self) -> None:
        self._close_bar()
