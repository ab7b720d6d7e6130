"""The run loop: which island goes to the engine next, what a result or a worker's death does, what the manifest records.

:class:`Scheduler` hands seeds to an :class:`~islandkit.batch.engines.Engine` in seed order, skips
the ones already done (resume), retries failures, and when a worker death breaks a local pool
reruns the islands that were in flight one at a time, so the island that killed its worker is the
only one charged an attempt. Every finished island is appended to the manifest and shown by the
:class:`Display`.
"""
from __future__ import annotations

import sys
import time
from collections import deque
from pathlib import Path
from typing import Callable, Hashable

from .._version import __version__
from .engines import Engine
from .errors import THUMBS_DIR, PoolBroken, WorkerDied
from .manifest import _files_intact, _hash_of, _Manifest, _write_atomic
from .names import Keep, _kept
from .seeds import Seeds

__all__ = ["Scheduler", "Display"]


class Display:
    """The tqdm bar over islands (on a terminal), per-island lines with ``verbose``, the closing line."""

    def __init__(self, total: int, quiet: bool, verbose: bool, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.quiet, self.verbose = quiet, verbose
        self.counts = {"ok": 0, "failed": 0, "skipped": 0, "up to date": 0}
        self.start = time.perf_counter()
        self.bar = None
        if not quiet and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="island", file=self.stream, dynamic_ncols=True, desc="islandkit batch")

    def record(self, row: dict, fresh: bool) -> None:
        key = row["status"] if fresh else "up to date"
        self.counts[key] += 1
        if self.verbose and not self.quiet and fresh:
            what = {"ok": f"{len(row['files'])} files", "failed": row.get("error"), "skipped": row.get("reason")}
            took = "" if row.get("seconds") is None else f" in {row['seconds']:.2f} s"
            line = f"islandkit: seed {row['seed']} {row['name']}: {row['status']}{took} ({what[row['status']]})"
            if self.bar is not None:
                self.bar.write(line, file=self.stream)
            else:
                print(line, file=self.stream, flush=True)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"failed {self.counts['failed']}, skipped {self.counts['skipped']}",
                                     refresh=False)

    def close(self, finished: bool) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self.quiet or not finished:
            return
        elapsed = time.perf_counter() - self.start
        done = self.counts["ok"] + self.counts["failed"] + self.counts["skipped"]
        rate = done / elapsed * 60 if elapsed > 0 else 0.0
        print(f"islandkit: batch: {self.counts['ok']} ok, {self.counts['failed']} failed, "
              f"{self.counts['skipped']} skipped, {self.counts['up to date']} already done; "
              f"{done} islands in {elapsed:.1f} s ({rate:.1f} islands/min)", file=self.stream, flush=True)


class Scheduler:
    """One batch's run loop over an engine: call :meth:`run` once.

    It owns the islands in flight (``handle -> (seed, attempt, isolated)``), the retry queue, and
    the suspects: islands in flight when a worker death broke the pool, rerun alone and uncharged.
    Hand-out order: suspects one at a time (nothing else in flight); otherwise retries first, then
    the seeds in order, skipping those already done.
    """

    #: Seconds one wait on the engine lasts before the loop looks again.
    poll_seconds = 0.5

    def __init__(self, engine: Engine, manifest: _Manifest, display: Display, seeds: Seeds,
                 name_of: Callable[[int], str], config, options, formats: list[str], keep: tuple[Keep, ...],
                 retries: int, out: Path, thumbs: bool) -> None:
        self.engine, self.manifest, self.display = engine, manifest, display
        self.name_of, self.config, self.options, self.formats = name_of, config, options, formats
        self.keep, self.retries, self.out, self.thumbs = keep, retries, out, thumbs
        self._config_dict = config.to_dict()
        self._options_dict = options.to_dict()
        self._seed_iter = iter(seeds)
        self.retry_queue: deque[tuple[int, int]] = deque()  # (seed, attempt) to run again, normally
        self.suspects: deque[tuple[int, int]] = deque()     # (seed, attempt) in flight at a death: one at a time
        self.inflight: dict[Hashable, tuple[int, int, bool]] = {}  # handle -> (seed, attempt, isolated)
        self.exhausted = False

    # -- what an island is ------------------------------------------------------------------------------

    def hash_of(self, seed: int) -> str:
        return _hash_of({**self._config_dict, "seed": seed}, self._options_dict, self.formats)

    def task(self, seed: int, attempt: int) -> dict:
        return {"seed": seed, "name": self.name_of(seed), "config": self.config.replace(seed=seed),
                "formats": self.formats, "options": self.options, "out": str(self.out), "keep": self.keep,
                "attempt": attempt, "thumbnail": self.thumbs,
                "threads": self.engine.island_threads}

    def up_to_date(self, seed: int) -> dict | None:
        """The manifest row that makes running ``seed`` again unnecessary, or None."""
        row = self.manifest.rows.get((seed, self.name_of(seed)))
        if row is None or row.get("config_hash") != self.hash_of(seed):
            return None
        if row.get("status") == "ok" and _files_intact(self.out, row.get("files") or []):
            if (self.thumbs
                    and not (self.out / THUMBS_DIR / f"{row['name']}.png").is_file()):
                return None
            return row
        if (row.get("status") == "skipped" and isinstance(row.get("summary"), dict)
                and _kept(row["summary"], self.keep)):
            return row
        return None

    def finish(self, seed: int, attempt: int, result: dict) -> None:
        """Record an island's last attempt: its thumbnail aside, its row in the manifest and the display."""
        thumbnail = result.pop("thumbnail", None)
        if thumbnail is not None:
            folder = self.out / THUMBS_DIR
            folder.mkdir(exist_ok=True)
            _write_atomic(folder / f"{result['name']}.png", thumbnail)
        row = {
            "seed": seed,
            "name": result["name"],
            "status": result["status"],
            "error": result.get("error"),
            "reason": result.get("reason"),
            "attempts": attempt,
            "seconds": result.get("seconds"),
            "peak_rss_bytes": result.get("peak_rss_bytes"),
            "worker": result.get("worker"),
            "config_hash": self.hash_of(seed),
            "islandkit_version": __version__,
            "summary": result.get("summary"),
            "files": result.get("files") or [],
        }
        self.manifest.append(row)
        self.display.record(row, fresh=True)

    def failed(self, seed: int, error: str, seconds: float | None = None) -> dict:
        """The result of an island whose worker died (``_work`` could not say it failed)."""
        return {"seed": seed, "name": self.name_of(seed), "status": "failed", "error": error, "seconds": seconds,
                "summary": None, "files": []}

    # -- the loop ---------------------------------------------------------------------------------------

    def run(self) -> None:
        """Until every seed is recorded or up to date (KeyboardInterrupt and engine errors pass through)."""
        while True:
            try:
                self._hand_out()
            except PoolBroken:
                if not self.inflight:  # a worker died idle: nothing to blame, start a fresh pool
                    self.engine.restart()
                    continue
                # Otherwise the handles in flight report the death below, and the pool restarts there.
            if not self.inflight:
                if self.exhausted and not self.retry_queue and not self.suspects:
                    return
                continue
            done = self.engine.wait(self.inflight, timeout=self.poll_seconds)
            if self._collect(done):
                self._after_break()

    def _submit(self, seed: int, attempt: int, isolated: bool) -> None:
        self.inflight[self.engine.submit(self.task(seed, attempt))] = (seed, attempt, isolated)

    def _hand_out(self) -> None:
        """Fill the engine: a suspect alone, one at a time; otherwise retries first, then seeds in order."""
        if self.suspects:
            if not self.inflight:
                seed, attempt = self.suspects.popleft()
                try:
                    self._submit(seed, attempt, True)
                except PoolBroken:
                    self.suspects.appendleft((seed, attempt))
                    raise
            return
        while len(self.inflight) < self.engine.capacity:
            if self.retry_queue:
                seed, attempt = self.retry_queue.popleft()
            elif not self.exhausted:
                seed = next(self._seed_iter, None)
                if seed is None:
                    self.exhausted = True
                    continue
                attempt = 1
                row = self.up_to_date(seed)
                if row is not None:
                    self.display.record(row, fresh=False)
                    continue
            else:
                break
            try:
                self._submit(seed, attempt, False)
            except PoolBroken:
                self.retry_queue.appendleft((seed, attempt))  # not charged: it never ran
                raise

    def _collect(self, done: list) -> bool:
        """Record, retry or suspect each done handle; True if a worker death broke the pool."""
        died = False
        for handle in done:
            seed, attempt, isolated = self.inflight.pop(handle)
            try:
                result = self.engine.outcome(handle)
            except WorkerDied as exc:
                died = died or self.engine.breaks_on_death
                if self.engine.breaks_on_death and not isolated:
                    # Which island killed the pool is not known: rerun each one in flight alone, uncharged.
                    self.suspects.append((seed, attempt))
                    continue
                result = self.failed(seed, str(exc))
            if result["status"] == "failed" and attempt <= self.retries:
                (self.suspects if died and isolated else self.retry_queue).append((seed, attempt + 1))
                continue
            self.finish(seed, attempt, result)
        return died

    def _after_break(self) -> None:
        """Everything still in flight died with the pool, unless it finished just before; then a fresh pool."""
        for handle in list(self.inflight):
            seed, attempt, isolated = self.inflight.pop(handle)
            result = self.engine.salvage(handle)
            if result is None:
                self.suspects.append((seed, attempt))
            elif result["status"] == "failed" and attempt <= self.retries:
                self.retry_queue.append((seed, attempt + 1))
            else:
                self.finish(seed, attempt, result)
        self.engine.restart()


#: The name the display had inside the single-module ``islandkit.batch``.
_Display = Display
