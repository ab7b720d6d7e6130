"""What runs in a worker process: one island generated, summarised, judged by ``--keep``, exported and hashed (:func:`_work`).

Also the local pool's worker initializer (one BLAS thread, Ctrl-C left to the parent, an exit
when the parent is gone), the malloc-threshold fix for workers started like Dask's
(:func:`_undo_frozen_mmap_threshold`) and the test-only failure hooks. The pipeline, numpy and
PIL are imported when an island runs, never at import time.
"""
from __future__ import annotations

import io
import os
import re
import resource
import signal
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from ..options import ExportOptions
from .errors import BLAS_ENV, THUMB_FORMAT, THUMB_PX, THUMB_SUFFIX, _one_line
from .manifest import _file_record
from .names import _kept

# Test-only failure hooks, read by the worker (never set them in production):
#   ISLANDKIT_BATCH_FAIL_SEEDS=3,5        the island raises RuntimeError on every attempt
#   ISLANDKIT_BATCH_CRASH_SEEDS=3         the worker process dies (os._exit(70)) on every attempt
#   ISLANDKIT_BATCH_CRASH_ONCE_SEEDS=3    the worker process dies on the first attempt only
#   ISLANDKIT_BATCH_DELAY_SECONDS=0.5     every island sleeps this long before it is exported
_HOOK_FAIL = "ISLANDKIT_BATCH_FAIL_SEEDS"
_HOOK_CRASH = "ISLANDKIT_BATCH_CRASH_SEEDS"
_HOOK_CRASH_ONCE = "ISLANDKIT_BATCH_CRASH_ONCE_SEEDS"
_HOOK_DELAY = "ISLANDKIT_BATCH_DELAY_SECONDS"

_LIMITS = None


def _init_worker(parent_pid: int) -> None:
    """Initializer of local pool workers: one BLAS thread for life, Ctrl-C left to the parent, and an
    exit when the parent is gone (a ``kill -9`` of the batch leaves no orphan working on)."""
    global _LIMITS
    for key in BLAS_ENV:
        os.environ.setdefault(key, "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from threadpoolctl import threadpool_limits

    _LIMITS = threadpool_limits(limits=1, user_api="blas")

    start_parent = os.getppid()  # the batch (spawn) or its fork server (forkserver)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != start_parent or not _alive(parent_pid):
                os._exit(1)

    threading.Thread(target=watch, name="islandkit-parent-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _hook_seeds(var: str) -> set[int]:
    text = os.environ.get(var, "")
    return {int(t) for t in re.split(r"[,\s]+", text) if t.strip().isdigit()}


#: glibc's mallopt parameters, and the thresholds its own adaptation reaches at most (64-bit): an
#: mmap threshold of 32 MiB and a trim threshold of twice that.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD_MAX = 32 * 1024 * 1024
_malloc_tuned = False


def _undo_frozen_mmap_threshold() -> None:
    """Let texture-sized arrays come from the heap again in a worker started with
    ``MALLOC_TRIM_THRESHOLD_`` set (Dask's nanny sets it to 64 KiB for every worker).

    Setting any malloc threshold switches off glibc's adaptive mmap threshold, which then stays at
    128 KiB, and the heap is trimmed whenever 64 KiB lie free at its top: every array above that
    size (the texture, the masks, the heightmap grid) is mapped afresh and its pages zeroed on
    first touch, and islands ran 20-50 % slower than in a local worker. Both thresholds are set
    where glibc's own adaptation would take them; a user's ``MALLOC_MMAP_THRESHOLD_`` is left
    alone, and other C libraries are not touched.
    """
    global _malloc_tuned
    if _malloc_tuned:
        return
    _malloc_tuned = True
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ or "MALLOC_MMAP_THRESHOLD_" in os.environ:
        return
    try:
        if not sys.platform.startswith("linux") or not os.confstr("CS_GNU_LIBC_VERSION"):
            return
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)
        libc.mallopt(_M_TRIM_THRESHOLD, 2 * _MMAP_THRESHOLD_MAX)
    except (OSError, ValueError, AttributeError):
        pass


def _test_hooks(seed: int, attempt: int) -> None:
    """Test-only failure injection (see the ISLANDKIT_BATCH_* variables at the top of the module)."""
    if seed in _hook_seeds(_HOOK_CRASH) or (attempt == 1 and seed in _hook_seeds(_HOOK_CRASH_ONCE)):
        os._exit(70)
    if seed in _hook_seeds(_HOOK_FAIL):
        raise RuntimeError(f"test failure hook ({_HOOK_FAIL}) for seed {seed}")


def _peak_rss_bytes() -> int | None:
    try:
        return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024  # kB on Linux
    except (OSError, ValueError):
        return None


def _thumbnail(island: Any, name: str, options: ExportOptions) -> bytes:
    """A THUMB_PX-wide PNG of the island's shaded map (the ``preview`` format), rendered at THUMB_PX
    by the format's own writer into a temporary folder: at that size the map has no scale bar or
    legend, which a published NAME.preview.png shrunk to a thumbnail would show as clutter; the
    render costs a few tens of milliseconds. The file is read back at once and thrown away, so it
    skips export_many's staging, fsync and atomic publish (a third of the thumbnail's time)."""
    from PIL import Image

    def shrink(path: Path) -> bytes:
        with Image.open(path) as image:
            small = image.convert("RGB").resize((THUMB_PX, THUMB_PX), Image.Resampling.LANCZOS)
        buf = io.BytesIO()
        small.save(buf, format="PNG")
        return buf.getvalue()

    from ..formats import get_format

    small = options.replace(preview_size=THUMB_PX)
    with tempfile.TemporaryDirectory(prefix="islandkit-thumb-") as tmp:
        (path,) = get_format(THUMB_FORMAT).write(island, Path(tmp), name, small)
        return shrink(path)


def _work(task: dict) -> dict:
    """Generate, summarise, select and export one island (in a worker process). Never raises for a
    failure of the island: it comes back as ``status: failed`` with a one-line ``error``."""
    start = time.perf_counter()
    seed, name, out = task["seed"], task["name"], Path(task["out"])
    result: dict[str, Any] = {"seed": seed, "name": name, "status": "failed", "error": None, "reason": None,
                              "summary": None, "files": [], "thumbnail": None}
    try:
        _test_hooks(seed, task["attempt"])
        _undo_frozen_mmap_threshold()
        from .. import formats
        from ..pipeline import generate
        from ..summary import summary
        from ..threads import limit_threads

        with limit_threads(task.get("threads", 1)):
            island = generate(task["config"])
            result["summary"] = summary(island)
            delay = float(os.environ.get(_HOOK_DELAY, "0") or 0)
            if delay > 0:
                time.sleep(delay)
            reason = _kept(result["summary"], task["keep"])
            if reason is not None:
                result.update(status="skipped", reason=reason)
            else:
                paths = formats.export_many(island, task["formats"], out, name, task["options"])
                result["files"] = [_file_record(out, p) for p in paths]
                if task["thumbnail"]:
                    result["thumbnail"] = _thumbnail(island, name, task["options"])
                result["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - the island fails, the batch goes on
        result.update(status="failed", error=_one_line(exc))
    except MemoryError as exc:
        result.update(status="failed", error=_one_line(exc))
    result["seconds"] = round(time.perf_counter() - start, 3)
    result["peak_rss_bytes"] = _peak_rss_bytes()
    result["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return result
