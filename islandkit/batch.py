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
- ``contact_sheet.png`` (``contact_sheet=True``): a thumbnail of every ok island, labelled with its seed.

Resume: an island whose manifest row is ``ok``, carries the same ``config_hash`` (island config,
export options, formats and islandkit version) and whose files all still have their recorded size
and sha256 is not redone; nor is one ``skipped`` by ``keep`` under the same hash whose recorded
summary still falls outside ``keep``. Everything else runs.

Failure isolation: an island that raises, or whose worker process dies, is tried ``retries`` more
times; then it is recorded ``failed`` with a one-line error and the batch goes on. When a local
worker dies while several islands are in flight, the pool is recreated and those islands are rerun
one at a time, so the island that killed its worker is the only one charged an attempt.

This module imports nothing from numpy at import time; the worker functions import the pipeline
when they run (workers are spawned with one BLAS thread).
"""
from __future__ import annotations

import csv
import fcntl
import hashlib
import io
import json
import logging
import math
import os
import re
import resource
import signal
import socket
import string
import sys
import tempfile
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

from ._version import __version__
from .config import MAX_SEED, IslandConfig
from .options import ExportOptionError, ExportOptions
from .publish import ExportError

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
]

#: Most seeds one batch takes.
MAX_SEEDS = 10_000_000
MANIFEST_NAME = "manifest.jsonl"
SUMMARY_NAME = "summary.csv"
CONTACT_SHEET_NAME = "contact_sheet.png"
#: Hidden files of the batch itself: a lock so two batches do not fill one folder at once, and the
#: thumbnails of islands when ``png`` is not among the formats (for the contact sheet on resume).
LOCK_NAME = ".islandkit-batch.lock"
THUMBS_DIR = ".islandkit-thumbs"
THUMB_PX = 128
#: The contact sheet shows at most this many islands (the first by seed).
CONTACT_SHEET_MAX = 4096
#: Environment that makes BLAS libraries start with one thread; set for spawned workers.
BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
            "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
#: Below this many islands every generated name goes through check_target; above, see _check_names.
_CHECK_EVERY_NAME_UP_TO = 100_000
_MAX_SEEDS_FILE_BYTES = 256 * 1024 * 1024

# Test-only failure hooks, read by the worker (never set them in production):
#   ISLANDKIT_BATCH_FAIL_SEEDS=3,5        the island raises RuntimeError on every attempt
#   ISLANDKIT_BATCH_CRASH_SEEDS=3         the worker process dies (os._exit(70)) on every attempt
#   ISLANDKIT_BATCH_CRASH_ONCE_SEEDS=3    the worker process dies on the first attempt only
#   ISLANDKIT_BATCH_DELAY_SECONDS=0.5     every island sleeps this long before it is exported
_HOOK_FAIL = "ISLANDKIT_BATCH_FAIL_SEEDS"
_HOOK_CRASH = "ISLANDKIT_BATCH_CRASH_SEEDS"
_HOOK_CRASH_ONCE = "ISLANDKIT_BATCH_CRASH_ONCE_SEEDS"
_HOOK_DELAY = "ISLANDKIT_BATCH_DELAY_SECONDS"


class BatchUsageError(ExportOptionError):
    """Bad batch arguments (seeds, names, ``keep``, folder): refused before any work, exit code 2."""


class BatchError(ExportError):
    """The batch could not run (scheduler unreachable, folder busy): exit code 1, nothing written."""


# -- seeds ---------------------------------------------------------------------------------------------


class Seeds:
    """A sorted set of seeds held as merged closed intervals (a range of millions costs nothing)."""

    def __init__(self, intervals: Iterable[tuple[int, int]] = ()) -> None:
        merged: list[list[int]] = []
        for lo, hi in sorted(intervals):
            if merged and lo <= merged[-1][1] + 1:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        self.intervals: tuple[tuple[int, int], ...] = tuple((lo, hi) for lo, hi in merged)

    def __len__(self) -> int:
        return sum(hi - lo + 1 for lo, hi in self.intervals)

    def __iter__(self) -> Iterator[int]:
        for lo, hi in self.intervals:
            yield from range(lo, hi + 1)

    def __contains__(self, seed: object) -> bool:
        return isinstance(seed, int) and any(lo <= seed <= hi for lo, hi in self.intervals)

    def __repr__(self) -> str:
        return "Seeds(" + ",".join(f"{lo}" if lo == hi else f"{lo}-{hi}" for lo, hi in self.intervals) + ")"


_SEED_TOKEN = re.compile(r"^(\d+)(?:-(\d+))?$")


def _parse_token(token: str, where: str) -> tuple[int, int]:
    match = _SEED_TOKEN.match(token)
    if not match:
        if re.match(r"^-\d", token):
            raise BatchUsageError(f"{where}: {token!r} is negative; seeds run from 0 to {MAX_SEED}")
        raise BatchUsageError(f"{where}: {token!r} is not a seed or a range (expected N, LO-HI or a comma list "
                              f"such as 1-5000,7,9)")
    lo = int(match.group(1))
    hi = int(match.group(2)) if match.group(2) is not None else lo
    if lo > hi:
        raise BatchUsageError(f"{where}: {token!r} is a reversed range ({lo} > {hi}); write {hi}-{lo}")
    if hi > MAX_SEED:
        raise BatchUsageError(f"{where}: {token!r} goes above the largest seed {MAX_SEED} (2^53 - 1)")
    return lo, hi


def parse_seeds(specs: Iterable[str] = (), files: Iterable[str | Path] = ()) -> Seeds:
    """The seeds named by ``--seeds`` values (``"1-5000"``, ``"7,9,11"``) and seed files (the same
    tokens separated by commas, spaces or lines; ``#`` starts a comment). Repeats are merged.

    Raises :class:`BatchUsageError` for empty or malformed tokens, negative seeds, reversed ranges,
    seeds above :data:`~islandkit.config.MAX_SEED`, no seed at all, or more than :data:`MAX_SEEDS`.
    """
    intervals: list[tuple[int, int]] = []
    for spec in specs:
        if not isinstance(spec, str):
            raise BatchUsageError(f"--seeds {spec!r}: must be text such as 1-5000 or 7,9,11")
        if not spec.strip():
            raise BatchUsageError("--seeds '': empty; give seeds such as 1-5000 or 7,9,11")
        for token in spec.split(","):
            token = token.strip()
            if not token:
                raise BatchUsageError(f"--seeds {spec!r}: empty item between commas")
            intervals.append(_parse_token(token, f"--seeds {spec!r}"))
        _check_count(intervals)
    for file in files:
        path = Path(file)
        try:
            if path.stat().st_size > _MAX_SEEDS_FILE_BYTES:
                raise BatchUsageError(f"--seeds-file {str(path)!r}: larger than {_MAX_SEEDS_FILE_BYTES} bytes")
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: not UTF-8 text at byte {exc.start}") from None
        except IsADirectoryError:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: is a folder, expected a text file of seeds") from None
        except OSError as exc:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: cannot read it ({exc.strerror or exc})") from None
        before = len(intervals)
        for number, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0]
            for token in re.split(r"[,\s]+", line.strip()):
                if token:
                    intervals.append(_parse_token(token, f"--seeds-file {str(path)!r} line {number}"))
            if number % 10_000 == 0:
                _check_count(intervals)
        if len(intervals) == before:
            raise BatchUsageError(f"--seeds-file {str(path)!r}: holds no seed")
        _check_count(intervals)
    seeds = Seeds(intervals)
    if not seeds.intervals:
        raise BatchUsageError("no seeds: give --seeds (e.g. --seeds 1-5000) or --seeds-file")
    return seeds


def _check_count(intervals: list[tuple[int, int]]) -> None:
    count = len(Seeds(intervals))
    if count > MAX_SEEDS:
        raise BatchUsageError(f"{count} seeds: one batch takes at most {MAX_SEEDS:,}; split it into several batches")


def _as_seeds(seeds: Any, seeds_files: Iterable[str | Path]) -> Seeds:
    if isinstance(seeds, Seeds):
        return seeds if not seeds_files else Seeds([*seeds.intervals, *parse_seeds((), seeds_files).intervals])
    if seeds is None:
        specs: list[str] = []
    elif isinstance(seeds, str):
        specs = [seeds]
    elif isinstance(seeds, range) and seeds.step == 1:
        if len(seeds) == 0:
            raise BatchUsageError("--seeds: empty range")
        specs = [f"{seeds.start}-{seeds.stop - 1}" if seeds.start >= 0 else str(seeds.start)]
    else:
        specs = []
        for item in seeds:
            if isinstance(item, bool) or not isinstance(item, (int, str)):
                raise BatchUsageError(f"seed {item!r}: must be an integer or text such as 1-5000")
            specs.append(str(item))
    return parse_seeds(specs, seeds_files)


# -- names and the selection ---------------------------------------------------------------------------

_INT_SPEC = re.compile(r"^0?\d{0,2}[dxXob]?$")


def name_function(template: str) -> Callable[[int], str]:
    """``seed -> name`` for a template such as ``"island_{seed}"`` or ``"reef_{seed:06d}"``.

    Only the field ``{seed}`` is allowed (at least once), with an integer format (width, zero fill,
    ``d``/``x``/``X``/``o``/``b``), so distinct seeds always get distinct names and nothing in the
    template is evaluated. ``{{`` and ``}}`` are literal braces.
    """
    if not isinstance(template, str):
        raise BatchUsageError(f"--name-template {template!r}: must be text containing {{seed}}")
    try:
        parts = list(string.Formatter().parse(template))
    except ValueError as exc:
        raise BatchUsageError(f"--name-template {template!r}: {exc} (write literal braces as {{{{ and }}}})") from None
    fields = [(field, spec, conv) for _, field, spec, conv in parts if field is not None]
    for field, spec, conv in fields:
        if field != "seed" or conv or not _INT_SPEC.match(spec or ""):
            shown = "{" + field + (f"!{conv}" if conv else "") + (f":{spec}" if spec else "") + "}"
            raise BatchUsageError(f"--name-template {template!r}: {shown} is not allowed; the only field is "
                                  f"{{seed}}, optionally with an integer format such as {{seed:06d}}")
    if not fields:
        raise BatchUsageError(f"--name-template {template!r}: must contain {{seed}} so every island gets its own name")
    return lambda seed: template.format(seed=seed)


def _check_names(out: Path, seeds: Seeds, name_of: Callable[[int], str], formats: list[str],
                 options: ExportOptions) -> None:
    """check_target for the generated names before any work.

    Up to :data:`_CHECK_EVERY_NAME_UP_TO` seeds every name is checked. Beyond that, the names of
    both ends of every seed interval: a name is the template's fixed text around the seed written
    with an integer format (digits and hex letters only, which no rule refuses), and its length
    never falls as the seed grows, so the shortest and the longest name of each interval decide
    for every name in it.
    """
    from .formats import check_target

    try:
        if len(seeds) <= _CHECK_EVERY_NAME_UP_TO:
            for seed in seeds:
                check_target(out, name_of(seed), formats, options)
        else:
            for lo, hi in seeds.intervals:
                check_target(out, name_of(lo), formats, options)
                check_target(out, name_of(hi), formats, options)
    except ExportOptionError as exc:
        raise BatchUsageError(f"--name-template / --out: {exc}") from None


@dataclass(frozen=True)
class Keep:
    """One ``--keep FIELD=LO:HI``: the island is published only if ``LO <= summary[FIELD] <= HI``."""

    field: str
    low: float | None
    high: float | None

    def admits(self, summary: dict) -> bool:
        value = summary.get(self.field)
        if value is None:
            return False
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def text(self) -> str:
        def fmt(v):
            return "" if v is None else f"{v:g}"

        return f"{self.field}={fmt(self.low)}:{fmt(self.high)}"


def parse_keep(items: Iterable[str]) -> tuple[Keep, ...]:
    """``["land_fraction=0.3:0.6", "cells_desert=:100"]`` -> :class:`Keep` rules. Fields are the
    flat numeric fields of :func:`islandkit.summary.summary`; either bound may be left out."""
    from .summary import summary_fields

    known = summary_fields()
    rules = []
    for item in items:
        field, sep, span = str(item).partition("=")
        field = field.strip()
        if not sep or not field:
            raise BatchUsageError(f"--keep {item!r}: expected FIELD=LO:HI (e.g. land_fraction=0.3:0.6); "
                                  f"fields: {', '.join(known)}")
        if field not in known:
            raise BatchUsageError(f"--keep {item!r}: unknown field {field!r}; fields: {', '.join(known)}")
        low_text, colon, high_text = span.partition(":")
        if not colon or (not low_text.strip() and not high_text.strip()):
            raise BatchUsageError(f"--keep {item!r}: expected a range LO:HI, LO: or :HI (e.g. {field}=0.3:0.6)")
        bounds = []
        for text in (low_text.strip(), high_text.strip()):
            if not text:
                bounds.append(None)
                continue
            try:
                value = float(text)
            except ValueError:
                raise BatchUsageError(f"--keep {item!r}: {text!r} is not a number") from None
            if not math.isfinite(value):
                raise BatchUsageError(f"--keep {item!r}: {text!r} must be a finite number")
            bounds.append(value)
        if bounds[0] is not None and bounds[1] is not None and bounds[0] > bounds[1]:
            raise BatchUsageError(f"--keep {item!r}: reversed range ({bounds[0]:g} > {bounds[1]:g})")
        rules.append(Keep(field, bounds[0], bounds[1]))
    return tuple(rules)


def _kept(summary: dict, keep: Sequence[Keep]) -> str | None:
    """None if ``summary`` passes every rule, else why not (one line)."""
    for rule in keep:
        if not rule.admits(summary):
            return f"{rule.field} = {summary.get(rule.field)!r} is outside --keep {rule.text()}"
    return None


# -- hashes and the manifest -----------------------------------------------------------------------------


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")


def config_hash(config: IslandConfig, options: ExportOptions, formats: Sequence[str]) -> str:
    """sha256 of the canonical JSON of the island config (with its seed), the export options, the
    formats and the islandkit version: what decides the bytes of an island's files."""
    return _hash_of(config.to_dict(), options.to_dict(), list(formats))


def _hash_of(config_dict: dict, options_dict: dict, formats: list[str]) -> str:
    return hashlib.sha256(_canonical({"config": config_dict, "options": options_dict, "formats": formats,
                                      "islandkit_version": __version__})).hexdigest()


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _file_record(out: Path, path: Path) -> dict:
    path = Path(path)
    return {"path": path.relative_to(out).as_posix(), "bytes": path.stat().st_size, "sha256": _sha256_file(path)}


def _files_intact(out: Path, files: list) -> bool:
    try:
        for entry in files:
            path = out / entry["path"]
            if path.stat().st_size != entry["bytes"] or _sha256_file(path) != entry["sha256"]:
                return False
    except (OSError, KeyError, TypeError):
        return False
    return bool(files)


def read_manifest(out: str | Path) -> dict[tuple[int, str], dict]:
    """``(seed, name) -> row`` from ``out/manifest.jsonl``: the last valid row of each island
    (lines that are not whole JSON objects, as a crash mid-append could leave, are ignored)."""
    rows, _ = _read_manifest(Path(out) / MANIFEST_NAME)
    return rows


def _read_manifest(path: Path) -> tuple[dict[tuple[int, str], dict], bytes]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return {}, b""
    rows: dict[tuple[int, str], dict] = {}
    for line in raw.split(b"\n"):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            key = (int(row["seed"]), str(row["name"]))
        except (ValueError, KeyError, TypeError):
            continue
        rows.pop(key, None)  # the last row wins, and takes the last place
        rows[key] = row
    return rows, raw


def _row_line(row: dict) -> bytes:
    return json.dumps(row, separators=(",", ":"), allow_nan=False, ensure_ascii=False).encode("utf-8") + b"\n"


def _manifest_bytes(rows: dict[tuple[int, str], dict]) -> bytes:
    return b"".join(_row_line(rows[key]) for key in sorted(rows))


def _write_atomic(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` through a temp file + fsync + rename, unless it already holds it."""
    try:
        if path.read_bytes() == data:
            return False
    except OSError:
        pass
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    _fsync_dir(path.parent)
    return True


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class _Manifest:
    """The manifest of one folder while a batch runs: compacted on open and close, appended as islands finish."""

    def __init__(self, out: Path) -> None:
        self.path = out / MANIFEST_NAME
        # Temp files of a batch killed mid-rewrite (we hold the folder's batch lock, so none is live).
        for stem in (MANIFEST_NAME, SUMMARY_NAME, CONTACT_SHEET_NAME):
            for stale in out.glob(f".{stem}.*.tmp"):
                stale.unlink(missing_ok=True)
        self.rows, raw = _read_manifest(self.path)
        self.compact()
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def compact(self) -> None:
        data = _manifest_bytes(self.rows)
        if data or self.path.exists():
            _write_atomic(self.path, data)

    def append(self, row: dict) -> None:
        line = _row_line(row)
        written = os.write(self._fd, line)  # one write of the whole line (O_APPEND)
        if written != len(line):  # a short write (disk full): the reader drops the broken line
            raise ExportError(f"cannot append to {str(self.path)!r}: short write")
        os.fsync(self._fd)
        key = (row["seed"], row["name"])
        self.rows.pop(key, None)
        self.rows[key] = row

    def close(self, compact: bool) -> None:
        os.close(self._fd)
        if compact:
            self.compact()


# -- the worker side -------------------------------------------------------------------------------------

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


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _thumbnail(island: Any, out: Path, name: str, formats: list[str], options: ExportOptions) -> bytes:
    """A THUMB_PX-wide PNG of the island's biome texture: from the published NAME.png when png is a
    format, else rendered through export_many(..., ["png"]) into a temporary folder."""
    from PIL import Image

    def shrink(path: Path) -> bytes:
        with Image.open(path) as image:
            small = image.convert("RGB").resize((THUMB_PX, THUMB_PX), Image.Resampling.LANCZOS)
        buf = io.BytesIO()
        small.save(buf, format="PNG")
        return buf.getvalue()

    if "png" in formats:
        return shrink(out / f"{name}.png")
    from .formats import export_many

    small = options.replace(texture_size=max(THUMB_PX, 16), heightmap_size=33)
    with tempfile.TemporaryDirectory(prefix="islandkit-thumb-") as tmp:
        export_many(island, ["png"], tmp, name, small)
        return shrink(Path(tmp) / f"{name}.png")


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
        from . import formats
        from .pipeline import generate
        from .summary import summary
        from .threads import limit_threads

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
                    result["thumbnail"] = _thumbnail(island, out, name, task["formats"], task["options"])
                result["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - the island fails, the batch goes on
        result.update(status="failed", error=_one_line(exc))
    except MemoryError as exc:
        result.update(status="failed", error=_one_line(exc))
    result["seconds"] = round(time.perf_counter() - start, 3)
    result["peak_rss_bytes"] = _peak_rss_bytes()
    result["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return result


# -- engines -------------------------------------------------------------------------------------------


class WorkerDied(Exception):
    """A worker process ended while running an island (os._exit, OOM kill, a signal)."""


class PoolBroken(Exception):
    """The local pool cannot take work: a worker died since the last look."""


class _LocalEngine:
    """A ProcessPoolExecutor, recreated when a worker dies."""

    def __init__(self, workers: int, start_method: str) -> None:
        import multiprocessing

        self.workers = workers
        self.capacity = workers
        # The workers share the cores: an island gets its share, one thread when they fill the machine.
        self.island_threads = max(1, (os.cpu_count() or 1) // workers)
        self.context = multiprocessing.get_context(start_method)
        self.executor = None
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
            executor.shutdown(wait=True, cancel_futures=True)

    def finish(self) -> None:
        for key, value in self._saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class _DaskEngine:
    """One task per island on a Dask cluster; the cluster reschedules the tasks of a lost worker."""

    def __init__(self, address: str, timeout: float) -> None:
        try:
            import distributed
        except ImportError:
            raise BatchUsageError('--scheduler needs Dask: pip install "islandkit[dask]"') from None
        self.distributed = distributed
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
            return []
        return list(done)

    def outcome(self, handle) -> dict:
        try:
            return handle.result()
        except Exception as exc:  # noqa: BLE001 - KilledWorker and friends
            if type(exc).__name__ == "KilledWorker":
                raise WorkerDied(f"the Dask workers running this island died ({_one_line(exc)})") from None
            raise WorkerDied(f"the Dask task failed: {_one_line(exc)}") from None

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


# -- the run ---------------------------------------------------------------------------------------------


@contextmanager
def _batch_lock(out: Path) -> Iterator[None]:
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BatchError(f"another islandkit batch is writing into {str(out)!r}; wait for it to finish") from None
        yield
    finally:
        os.close(fd)


class _Display:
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


def run(
    seeds: Any,
    formats: Sequence[str],
    out: str | Path,
    *,
    config: IslandConfig | None = None,
    options: ExportOptions | None = None,
    name_template: str = "island_{seed}",
    seeds_files: Iterable[str | Path] = (),
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
    keep: Iterable[str] = (),
    contact_sheet: bool = False,
    retries: int = 1,
    quiet: bool = True,
    verbose: bool = False,
    start_method: str = "spawn",
) -> list[dict]:
    """Generate and export one island per seed into ``out``; return the manifest rows of these
    islands, in seed order (see the module docstring for the folder, resume and failures).

    Parameters
    ----------
    seeds : ``"1-5000"``, ``"7,9,11"``, a list of such strings or of ints, a ``range``, or :class:`Seeds`
    formats : format names as ``islandkit export --format`` takes (``"all"`` too)
    out : the output folder (created if missing; with ``scheduler`` it must be the same path on
        every worker: a shared file system)
    config : the island settings; each island is ``config.replace(seed=seed)``
    options : the export options (default: every default)
    name_template : file stem of each island, with ``{seed}``
    seeds_files : files of seeds (tokens as in ``seeds``, by commas, spaces or lines; ``#`` comments)
    workers : local worker processes (default ``os.cpu_count()``); ignored with ``scheduler``
    scheduler : ``tcp://HOST:PORT`` of a Dask scheduler; one task per island on its cluster
    scheduler_timeout : seconds to wait for the scheduler before giving up
    keep : ``FIELD=LO:HI`` rules on the island summary; islands outside are recorded ``skipped``
    contact_sheet : also write ``contact_sheet.png``
    retries : further attempts for an island that fails or whose worker dies
    quiet, verbose : progress on stderr (a bar on a terminal, the closing line); per-island lines
    start_method : multiprocessing start method of the local pool (``spawn`` or ``forkserver``)

    Raises
    ------
    BatchUsageError (an ExportOptionError) or ConfigError
        Bad arguments, before anything is written.
    BatchError
        Unreachable scheduler or a folder another batch holds, before anything is written.
    KeyboardInterrupt
        Workers are stopped; the manifest holds every island finished so far.
    """
    from . import formats as formats_module

    config = config or IslandConfig()
    options = options or ExportOptions()
    names = formats_module.resolve_formats(formats)
    if not names:
        raise BatchUsageError("no format: give at least one --format")
    for fmt in names:
        formats_module.get_format(fmt).check_requirements()
    seed_set = _as_seeds(seeds, seeds_files)
    name_of = name_function(name_template)
    rules = parse_keep(keep)
    out = Path(out)
    _check_names(out, seed_set, name_of, names, options)
    try:
        formats_module.check_options(names, options)
    except ExportOptionError as exc:
        raise BatchUsageError(str(exc)) from None
    if scheduler is None:
        workers = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 1024:
            raise BatchUsageError(f"--workers {workers!r}: must be an integer from 1 to 1024")
    elif not isinstance(scheduler, str) or not scheduler.strip():
        raise BatchUsageError(f"--scheduler {scheduler!r}: expected an address such as tcp://HOST:8786")
    if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 100:
        raise BatchUsageError(f"--retries {retries!r}: must be an integer from 0 to 100")
    if start_method not in ("spawn", "forkserver"):
        raise BatchUsageError(f"start_method {start_method!r}: must be spawn or forkserver")

    # The scheduler is reached before anything is written: unreachable means nothing on disk.
    engine: Any = _DaskEngine(scheduler, scheduler_timeout) if scheduler is not None else None
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BatchError(f"cannot create output folder {str(out)!r}: {exc.strerror or exc}") from None
        out_abs = out.resolve()
        with _batch_lock(out_abs):
            manifest = _Manifest(out_abs)
            if engine is None:
                engine = _LocalEngine(workers, start_method)
            display = _Display(len(seed_set), quiet, verbose)
            finished = False
            try:
                _loop(engine, manifest, display, seed_set, name_of, config, options, names, rules, retries,
                      out_abs, bool(contact_sheet))
                finished = True
            finally:
                engine.close(kill=not finished)
                if not finished and isinstance(engine, _LocalEngine):
                    from .publish import _remove_orphaned_stages

                    _remove_orphaned_stages(out_abs)  # the staging folders of the workers just stopped
                manifest.close(compact=finished)
                display.close(finished)
            rows = [manifest.rows[(seed, name_of(seed))] for seed in seed_set
                    if (seed, name_of(seed)) in manifest.rows]
            _write_summary_csv(out_abs, manifest.rows)
            if contact_sheet:
                _write_contact_sheet(out_abs, rows, "png" in names)
            return rows
    finally:
        if engine is not None:
            engine.close(kill=True)
            engine.finish()


def _loop(engine, manifest: _Manifest, display: _Display, seeds: Seeds, name_of, config: IslandConfig,
          options: ExportOptions, formats: list[str], keep: tuple[Keep, ...], retries: int, out: Path,
          thumbs: bool) -> None:
    config_dict = config.to_dict()
    options_dict = options.to_dict()
    seed_iter = iter(seeds)
    retry_queue: deque = deque()  # (seed, attempt) to run again, normally
    suspects: deque = deque()     # (seed, attempt) in flight when a worker died: rerun one at a time
    inflight: dict[Any, tuple[int, int, bool]] = {}  # handle -> (seed, attempt, isolated)
    exhausted = False

    def hash_of(seed: int) -> str:
        return _hash_of({**config_dict, "seed": seed}, options_dict, formats)

    def task(seed: int, attempt: int) -> dict:
        return {"seed": seed, "name": name_of(seed), "config": config.replace(seed=seed), "formats": formats,
                "options": options, "out": str(out), "keep": keep, "attempt": attempt,
                "thumbnail": thumbs and "png" not in formats, "threads": engine.island_threads}

    def up_to_date(seed: int) -> dict | None:
        row = manifest.rows.get((seed, name_of(seed)))
        if row is None or row.get("config_hash") != hash_of(seed):
            return None
        if row.get("status") == "ok" and _files_intact(out, row.get("files") or []):
            if thumbs and "png" not in formats and not (out / THUMBS_DIR / f"{row['name']}.png").is_file():
                return None
            return row
        if row.get("status") == "skipped" and isinstance(row.get("summary"), dict) and _kept(row["summary"], keep):
            return row
        return None

    def finish(seed: int, attempt: int, result: dict) -> None:
        thumbnail = result.pop("thumbnail", None)
        if thumbnail is not None:
            folder = out / THUMBS_DIR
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
            "config_hash": hash_of(seed),
            "islandkit_version": __version__,
            "summary": result.get("summary"),
            "files": result.get("files") or [],
        }
        manifest.append(row)
        display.record(row, fresh=True)

    def failed(seed: int, attempt: int, error: str, seconds: float | None = None) -> dict:
        return {"seed": seed, "name": name_of(seed), "status": "failed", "error": error, "seconds": seconds,
                "summary": None, "files": []}

    while True:
        # Hand out work: suspects alone, one at a time; otherwise retries first, then seeds in order.
        try:
            if suspects:
                if not inflight:
                    seed, attempt = suspects.popleft()
                    try:
                        inflight[engine.submit(task(seed, attempt))] = (seed, attempt, True)
                    except PoolBroken:
                        suspects.appendleft((seed, attempt))
                        raise
            else:
                while len(inflight) < engine.capacity:
                    if retry_queue:
                        seed, attempt = retry_queue.popleft()
                    elif not exhausted:
                        seed = next(seed_iter, None)
                        if seed is None:
                            exhausted = True
                            continue
                        attempt = 1
                        row = up_to_date(seed)
                        if row is not None:
                            display.record(row, fresh=False)
                            continue
                    else:
                        break
                    try:
                        inflight[engine.submit(task(seed, attempt))] = (seed, attempt, False)
                    except PoolBroken:
                        retry_queue.appendleft((seed, attempt))  # not charged: it never ran
                        raise
        except PoolBroken:
            if not inflight:  # a worker died idle: nothing to blame, start a fresh pool
                engine.restart()
                continue
            # Otherwise the futures in flight report the death below, and the pool restarts there.
        if not inflight:
            if exhausted and not retry_queue and not suspects:
                return
            continue
        done = engine.wait(inflight, timeout=0.5)
        died = False  # a local worker died: the pool is broken
        for handle in done:
            seed, attempt, isolated = inflight.pop(handle)
            try:
                result = engine.outcome(handle)
            except WorkerDied as exc:
                local = isinstance(engine, _LocalEngine)
                died = died or local
                if local and not isolated:
                    # Which island killed the pool is not known: rerun each one in flight alone, uncharged.
                    suspects.append((seed, attempt))
                    continue
                result = failed(seed, attempt, str(exc))
            if result["status"] == "failed" and attempt <= retries:
                (suspects if died and isolated else retry_queue).append((seed, attempt + 1))
                continue
            finish(seed, attempt, result)
        if died:
            # Everything still in flight died with the pool, unless it finished just before.
            for handle in list(inflight):
                seed, attempt, isolated = inflight.pop(handle)
                try:
                    result = handle.result(timeout=0) if handle.done() else None
                except Exception:  # noqa: BLE001 - BrokenProcessPool
                    result = None
                if result is None:
                    suspects.append((seed, attempt))
                elif result["status"] == "failed" and attempt <= retries:
                    retry_queue.append((seed, attempt + 1))
                else:
                    finish(seed, attempt, result)
            engine.restart()


# -- summary.csv and the contact sheet ---------------------------------------------------------------------


def _write_summary_csv(out: Path, rows: dict[tuple[int, str], dict]) -> None:
    fields: dict[str, None] = {}
    for key in sorted(rows):
        for field in (rows[key].get("summary") or {}):
            fields.setdefault(field)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["seed", "name", "status", "error", "reason", "seconds", "peak_rss_bytes", "files", *fields])
    for key in sorted(rows):
        row = rows[key]
        summ = row.get("summary") or {}
        writer.writerow([row["seed"], row["name"], row["status"], row.get("error") or "", row.get("reason") or "",
                         "" if row.get("seconds") is None else row["seconds"],
                         "" if row.get("peak_rss_bytes") is None else row["peak_rss_bytes"],
                         len(row.get("files") or []), *("" if summ.get(f) is None else summ[f] for f in fields)])
    _write_atomic(out / SUMMARY_NAME, buf.getvalue().encode("utf-8"))


def _write_contact_sheet(out: Path, rows: list[dict], from_png: bool) -> None:
    from PIL import Image, ImageDraw

    chosen = [r for r in rows if r["status"] == "ok"][:CONTACT_SHEET_MAX]
    if not chosen:
        return
    label_h = 14
    columns = max(1, math.ceil(math.sqrt(len(chosen))))
    lines = math.ceil(len(chosen) / columns)
    cell_w, cell_h = THUMB_PX + 4, THUMB_PX + label_h + 4
    sheet = Image.new("RGB", (columns * cell_w, lines * cell_h), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for index, row in enumerate(chosen):
        source = out / f"{row['name']}.png" if from_png else out / THUMBS_DIR / f"{row['name']}.png"
        x, y = (index % columns) * cell_w + 2, (index // columns) * cell_h + 2
        try:
            with Image.open(source) as image:
                thumb = image.convert("RGB").resize((THUMB_PX, THUMB_PX), Image.Resampling.LANCZOS)
        except OSError:
            continue
        sheet.paste(thumb, (x, y))
        draw.text((x + 2, y + THUMB_PX + 1), f"seed {row['seed']}", fill=(0, 0, 0))
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    _write_atomic(out / CONTACT_SHEET_NAME, buf.getvalue())


# -- the command line -------------------------------------------------------------------------------------


def add_arguments(parser) -> None:
    """The batch-only flags of ``islandkit batch`` (the island and format flags are export's)."""
    g = parser.add_argument_group("batch")
    g.add_argument("--seeds", action="append", default=[], metavar="SPEC",
                   help="seeds: N, LO-HI or a comma list such as 1-5000,7,9 (repeatable; repeats are merged)")
    g.add_argument("--seeds-file", action="append", default=[], type=Path, metavar="FILE",
                   help="file of seeds, separated by commas, spaces or lines; '#' starts a comment (repeatable)")
    g.add_argument("--name-template", default="island_{seed}", metavar="TEMPLATE",
                   help="file stem of each island, with {seed} (or e.g. {seed:06d}) (default island_{seed})")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"local worker processes (default the number of CPUs, {os.cpu_count()})")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster: tcp://HOST:PORT of its scheduler (needs islandkit[dask]; "
                        "--out must be on a file system every worker sees)")
    g.add_argument("--scheduler-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the scheduler (default 10)")
    g.add_argument("--keep", action="append", default=[], metavar="FIELD=LO:HI",
                   help="publish only islands whose summary field lies in LO..HI (either may be left out, "
                        "e.g. --keep land_fraction=0.3:0.6 --keep cells_desert=:100); others are 'skipped'")
    g.add_argument("--contact-sheet", action="store_true", help=f"also write {CONTACT_SHEET_NAME}")
    g.add_argument("--retries", type=int, default=1, metavar="K",
                   help="further attempts for an island that fails or whose worker dies (default 1)")


def cli_run(args, config: IslandConfig, options: ExportOptions) -> int:
    """``islandkit batch``: returns 0 if every island is ok or skipped, 1 if any failed."""
    if getattr(args, "seed", None) is not None:
        raise BatchUsageError("--seed names one island; a batch takes --seeds (e.g. --seeds 1-5000)")
    if not args.seeds and not args.seeds_file:
        raise BatchUsageError("no seeds: give --seeds (e.g. --seeds 1-5000) or --seeds-file")
    if not (args.scheduler_timeout > 0 and math.isfinite(args.scheduler_timeout)):
        raise BatchUsageError(f"--scheduler-timeout {args.scheduler_timeout!r}: must be a positive number of seconds")
    rows = run(args.seeds, args.formats, args.out, config=config, options=options,
               name_template=args.name_template, seeds_files=args.seeds_file, workers=args.workers,
               scheduler=args.scheduler, scheduler_timeout=args.scheduler_timeout, keep=args.keep,
               contact_sheet=args.contact_sheet, retries=args.retries, quiet=args.quiet, verbose=args.verbose)
    return 1 if any(row["status"] == "failed" for row in rows) else 0
