"""``islandkit batch``: thousands of seeds into one folder, with a manifest, resume and failure isolation.

:func:`run` generates and exports one island per seed, each through
:func:`islandkit.formats.export_many` (the same staging and atomic publish as ``islandkit export``),
on a local process pool or on a Dask cluster (``scheduler="tcp://HOST:PORT"``), and returns the
manifest rows of its islands.

The folder it fills:

- ``NAME.*``: the files of every published island (``NAME`` from ``name_template``);
- ``manifest.jsonl``: one JSON object a line, one line per island (the last line of a seed and
  name is the one that counts; the file is compacted to one line per island at the start and the
  end of every run). Lines are appended by the submitting process only, each as one ``write`` of
  the whole line followed by ``fsync``, as each island finishes;
- ``summary.csv``: one row per island of the manifest, rewritten atomically at the end;
- ``index.html``: the same rows as a page, each with a thumbnail, sortable by any column, linking
  to the island's ``NAME.html`` when ``html`` is a format (:mod:`~islandkit.batch.index`);
- ``contact_sheet.png`` (``contact_sheet=True``): a thumbnail of every ok island, labelled with its seed.

Resume: an island whose manifest row is ``ok``, carries the same ``config_hash`` (island config,
export options, formats and islandkit version) and whose files all still have their recorded size
and sha256 is not redone; nor is one ``skipped`` by ``keep`` under the same hash whose recorded
summary still falls outside ``keep``. Everything else runs.

Failure isolation: an island that raises, or whose worker process dies, is tried ``retries`` more
times; then it is recorded ``failed`` with a one-line error and the batch goes on. When a local
worker dies while several islands are in flight, the pool is recreated and those islands are rerun
one at a time, so the island that killed its worker is the only one charged an attempt.

The package, by what each module computes (each imports only the ones above it):

- :mod:`~islandkit.batch.errors`: shared file names, limits and errors;
- :mod:`~islandkit.batch.seeds`: the seed language (:class:`Seeds`, :func:`parse_seeds`);
- :mod:`~islandkit.batch.names`: name templates, their 255-byte checks, ``--keep`` rules;
- :mod:`~islandkit.batch.manifest`: config and file hashes, the manifest read, appended, compacted;
- :mod:`~islandkit.batch.worker`: one island in a worker process;
- :mod:`~islandkit.batch.engines`: the :class:`Engine` protocol, the local pool and Dask;
- :mod:`~islandkit.batch.scheduler`: the run loop (:class:`Scheduler`) and the progress display;
- :mod:`~islandkit.batch.outputs`: ``summary.csv`` and the contact sheet;
- :mod:`~islandkit.batch.index`: ``index.html``;
- :mod:`~islandkit.batch.runner`: :func:`run`;
- :mod:`~islandkit.batch.cli`: the ``islandkit batch`` command.

The package's own modules import neither numpy nor the pipeline at import time (``import
islandkit`` itself does, through the package's ``__init__`` and :mod:`islandkit.config`); the
worker functions import the pipeline when they run (workers are spawned with one BLAS thread).
"""
from __future__ import annotations

from .cli import add_arguments, cli_run
from .engines import DaskEngine, Engine, LocalEngine
from .errors import (CONTACT_SHEET_NAME, INDEX_NAME, MANIFEST_NAME, MAX_SEEDS, SUMMARY_NAME, BatchError, BatchUsageError,
                     PoolBroken, WorkerDied)
from .manifest import config_hash, read_manifest
from .names import Keep, name_function, parse_keep
from .runner import run
from .scheduler import Display, Scheduler
from .seeds import Seeds, parse_seeds
from .worker import _undo_frozen_mmap_threshold  # noqa: F401 - the old import path

__all__ = [
    "run",
    "Seeds",
    "parse_seeds",
    "parse_keep",
    "name_function",
    "config_hash",
    "read_manifest",
    "BatchUsageError",
    "BatchError",
    "MAX_SEEDS",
    "MANIFEST_NAME",
    "SUMMARY_NAME",
    "CONTACT_SHEET_NAME",
    "INDEX_NAME",
    "Keep",
    "Engine",
    "LocalEngine",
    "DaskEngine",
    "WorkerDied",
    "PoolBroken",
    "Scheduler",
    "Display",
    "add_arguments",
    "cli_run",
]
