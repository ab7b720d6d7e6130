"""The names every batch module shares: file names, limits, the batch's errors and the one-line error text.

A leaf: it imports nothing of the batch package, and of islandkit only the two error bases.
"""
from __future__ import annotations

from ..options import ExportOptionError
from ..publish import ExportError

__all__ = [
    "BatchUsageError",
    "BatchError",
    "WorkerDied",
    "PoolBroken",
    "MAX_SEEDS",
    "MANIFEST_NAME",
    "SUMMARY_NAME",
    "CONTACT_SHEET_NAME",
    "INDEX_NAME",
    "LOCK_NAME",
    "THUMBS_DIR",
    "THUMB_PX",
    "CONTACT_SHEET_MAX",
    "BLAS_ENV",
]

#: Most seeds one batch takes.
MAX_SEEDS = 10_000_000
MANIFEST_NAME = "manifest.jsonl"
SUMMARY_NAME = "summary.csv"
CONTACT_SHEET_NAME = "contact_sheet.png"
INDEX_NAME = "index.html"
#: Hidden files of the batch itself: a lock so two batches do not fill one folder at once, and the
#: thumbnails of islands when ``png`` is not among the formats (for index.html and the contact sheet).
LOCK_NAME = ".islandkit-batch.lock"
THUMBS_DIR = ".islandkit-thumbs"
THUMB_PX = 128
#: The contact sheet shows at most this many islands (the first by seed).
CONTACT_SHEET_MAX = 4096
#: Environment that makes BLAS libraries start with one thread; set for spawned workers.
BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
            "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


class BatchUsageError(ExportOptionError):
    """Bad batch arguments (seeds, names, ``keep``, folder): refused before any work, exit code 2."""


class BatchError(ExportError):
    """The batch could not run (scheduler unreachable, folder busy): exit code 1, nothing written."""


class WorkerDied(Exception):
    """A worker process ended while running an island (os._exit, OOM kill, a signal)."""


class PoolBroken(Exception):
    """The local pool cannot take work: a worker died since the last look."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
