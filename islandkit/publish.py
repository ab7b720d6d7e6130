"""Crash-safe output: writers fill a hidden staging folder, finished files are renamed into place."""
from __future__ import annotations

import errno
import fcntl
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["staging_dir", "publish", "check_name", "check_out_dir", "ExportError", "STAGING_PREFIX", "MAX_NAME_BYTES"]



class ExportError(RuntimeError):
    """A failure while writing files (disk full, permissions, a missing package)."""


#: Prefix of the hidden staging folders (their names then carry the process id and a random part).
STAGING_PREFIX = ".islandkit-staging-"


#: Longest file name (one path component) Linux file systems take, in bytes.
MAX_NAME_BYTES = 255


def _is_control(ch: str) -> bool:
    code = ord(ch)
    return code < 0x20 or 0x7F <= code <= 0x9F


def check_name(name: str, suffixes: tuple[str, ...] = ()) -> None:
    """Raise ValueError unless ``name`` is a plain file stem that every file named from it can carry.

    Refused: empty names, leading or trailing spaces, folders (``/``, ``\\``, ``.``, ``..``, a
    leading ``.``), NUL and every other control character (C0, DEL, C1: they break "one path a
    line" and terminals), and names whose longest file (``name`` + the longest of ``suffixes``; a
    suffix starting with ``/`` is a file inside a folder ``name``) would not fit
    :data:`MAX_NAME_BYTES` bytes of UTF-8.
    """
    if not isinstance(name, str) or not name or name.strip() != name:
        raise ValueError(f"name {name!r}: must be a non-empty file stem without leading or trailing spaces")
    if "/" in name or "\\" in name or "\0" in name or name in (".", "..") or name.startswith("."):
        raise ValueError(f"name {name!r}: must be a plain file stem without '/', '\\', NUL or a leading '.'")
    bad = next((ch for ch in name if _is_control(ch)), None)
    if bad is not None:
        raise ValueError(f"name {name!r}: must not contain control characters (found U+{ord(bad):04X})")
    longest = max([len(name.encode("utf-8"))] + [
        len(name.encode("utf-8")) + len(s.encode("utf-8")) for s in suffixes if not s.startswith("/")
    ] + [len(s[1:].encode("utf-8")) for s in suffixes if s.startswith("/")])
    if longest > MAX_NAME_BYTES:
        room = MAX_NAME_BYTES - max([0] + [len(s.encode("utf-8")) for s in suffixes if not s.startswith("/")])
        raise ValueError(f"name {name[:40]!r}... is {len(name.encode('utf-8'))} bytes of UTF-8: the files it names "
                         f"would be {longest} bytes, more than the {MAX_NAME_BYTES} a file name may have; "
                         f"use at most {room} bytes for these formats")


def check_out_dir(out_dir: Path) -> None:
    """Raise ValueError if ``out_dir`` exists but is not a folder (nothing could be written there)."""
    if out_dir.is_symlink() and not out_dir.exists():
        raise ValueError(f"output folder {str(out_dir)!r} is a dangling symlink (it points to "
                         f"{os.readlink(out_dir)!r}, which does not exist); remove it or create its target")
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"output folder {str(out_dir)!r} is a file; give a folder (it is created if missing)")


@contextmanager
def staging_dir(out_dir: Path) -> Iterator[Path]:
    """A fresh hidden folder inside ``out_dir`` (same file system, so renames are atomic).

    It is removed on the way out, whatever happens; files already published are kept. Its name
    carries the process id, so staging folders of processes that were killed (SIGKILL leaves no
    chance to clean up) are recognised and removed by the next export into the same folder.
    """
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        _remove_orphaned_stages(out_dir)
        stage = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-", dir=out_dir)).resolve()
    except OSError as exc:
        raise ExportError(f"cannot write to output folder {str(out_dir)!r}: {exc.strerror or exc}") from None
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _remove_orphaned_stages(out_dir: Path) -> None:
    for entry in out_dir.glob(f"{STAGING_PREFIX}*"):
        pid_text = entry.name[len(STAGING_PREFIX):].split("-", 1)[0]
        if pid_text.isdigit() and not _process_alive(int(pid_text)):
            shutil.rmtree(entry, ignore_errors=True)


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError as exc:
        return exc.errno == errno.EPERM
    return True


@contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on the folder itself (flock on its descriptor), so two exports that
    publish into one folder take turns: each set of files lands whole, never interleaved."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def publish(stage: Path, staged_files: list[Path], out_dir: Path) -> list[Path]:
    """Move finished files from ``stage`` to the same relative place in ``out_dir``.

    Each move is one ``os.replace``: a reader sees the old complete file or the new complete file,
    never a mix, and an existing file is only replaced by a finished successor. The moves of one
    export happen under a lock on ``out_dir``, so concurrent exports of one name do not mix.
    """
    with _folder_lock(out_dir):
        return _move_all(stage, staged_files, out_dir)


def _move_all(stage: Path, staged_files: list[Path], out_dir: Path) -> list[Path]:
    final: list[Path] = []
    for staged in staged_files:
        relative = Path(staged).resolve().relative_to(stage.resolve())
        target = out_dir / relative
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(staged, "rb+") as fh:  # the bytes reach the disk before the name points at them
                os.fsync(fh.fileno())
            os.replace(staged, target)
        except OSError as exc:
            raise ExportError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
        final.append(target)
    return final
