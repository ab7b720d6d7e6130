"""The batch's record on disk: config hashes, file hashes, and ``manifest.jsonl`` read, appended and compacted.

``manifest.jsonl`` holds one JSON object a line, one line per island; the last line of a seed and
name is the one that counts. Lines that are not a whole manifest row (a crash mid-append, a hand
edit, numbers JSON cannot hold such as ``NaN`` or ``1e999``) are ignored when it is read, and
dropped when it is compacted. Also the atomic rewrite every batch output goes through and the
lock that keeps two batches out of one folder.
"""
from __future__ import annotations

import fcntl
import hashlib
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Sequence

from .._version import __version__
from ..publish import ExportError
from .errors import (CONTACT_SHEET_NAME, INDEX_NAME, LOCK_NAME, MANIFEST_NAME, SUMMARY_NAME, THUMBS_DIR, BatchError,
                     BatchUsageError)

if TYPE_CHECKING:
    from ..config import IslandConfig
    from ..options import ExportOptions

__all__ = ["config_hash", "read_manifest"]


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


class _NotFinite(ValueError):
    """A number JSON cannot hold (``NaN``, ``Infinity``, ``1e999``): the line is broken."""


def _finite_float(text: str) -> float:
    value = float(text)
    if value != value or value in (float("inf"), float("-inf")):
        raise _NotFinite(text)
    return value


def _no_constant(name: str) -> Any:
    raise _NotFinite(name)


def _parse_row(line: bytes) -> tuple[tuple[int, str], dict] | None:
    """``(key, row)`` of one manifest line, or None for a line that is not a whole manifest row: a JSON
    object with an integer ``seed``, a text ``name`` and ``status``, a list of ``files`` and an object
    (or null) ``summary`` when present, and no non-finite number anywhere (it could not be written back)."""
    try:
        row = json.loads(line, parse_float=_finite_float, parse_constant=_no_constant)
    except (ValueError, RecursionError):  # not JSON, not UTF-8, a non-finite number, nested too deep
        return None
    if not isinstance(row, dict):
        return None
    seed, name = row.get("seed"), row.get("name")
    if isinstance(seed, bool) or not isinstance(seed, int) or not isinstance(name, str):
        return None
    if not isinstance(row.get("status"), str):
        return None
    if not isinstance(row.get("files", []), list) or not isinstance(row.get("summary"), (dict, type(None))):
        return None
    return (seed, name), row


def _read_manifest(path: Path) -> tuple[dict[tuple[int, str], dict], bytes]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return {}, b""
    rows: dict[tuple[int, str], dict] = {}
    for line in raw.split(b"\n"):
        if not line.strip():
            continue
        parsed = _parse_row(line)
        if parsed is None:
            continue
        key, row = parsed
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
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o644)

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


def _refuse_links(out: Path) -> None:
    """``BatchUsageError`` if a file the batch itself writes in ``out`` is a symbolic link: its
    rows would go wherever the link points (nothing below ``--out`` is written through a link)."""
    for name in (LOCK_NAME, MANIFEST_NAME, SUMMARY_NAME, CONTACT_SHEET_NAME, INDEX_NAME, THUMBS_DIR):
        if (out / name).is_symlink():
            raise BatchUsageError(f"{str(out / name)!r} is a symbolic link; islandkit batch writes its own files "
                                  f"only inside --out, never through a link: remove it")


@contextmanager
def _batch_lock(out: Path) -> Iterator[None]:
    """Hold ``out``'s batch lock (``BatchError`` if another batch holds it)."""
    _refuse_links(out)
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BatchError(f"another islandkit batch is writing into {str(out)!r}; wait for it to finish") from None
        yield
    finally:
        os.close(fd)
