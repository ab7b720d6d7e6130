"""Crash-safe output: writers fill a hidden staging folder, finished files are renamed into place as one set.

What holds (the README and docs/robustness.md say the same):

- Nothing is written outside the output folder: below it no symbolic link is followed. Every
  folder on the way to a file is opened with ``O_NOFOLLOW | O_DIRECTORY`` and every move is a
  rename between directory descriptors, so a link where a folder (``out/NAME/``) should be is
  refused, and a link where a file should be is replaced, its target untouched.
- A set lands whole. Before the first rename every staged path is checked (inside the stage, a
  regular file), every target is checked (no folder in the way, no link on the way), and every
  staged file is fsynced. Then, under a lock on the output folder, a journal naming the files is
  written and fsynced inside the stage, and the files are renamed. A process killed after that
  point (``kill -9``, a power cut) leaves the journal: the next export or batch into the folder
  finishes the renames first (rolls the set forward), before it publishes anything of its own.
  Killed before the journal, nothing was renamed and the old files stay. Between the kill and the
  next run into the folder, a reader can see the old files of the set beside the new ones.
- A staging folder belongs to a live process while that process holds an ``flock`` on it; it
  records the host name, the boot id and the process id of its owner. Another process removes it
  only when the lock is free and the owner is known dead: made on this host in an earlier boot,
  or on this host and boot by a process id that no longer runs (PID namespaces share the lock,
  not the process ids), or on another host more than :data:`FOREIGN_STAGE_SECONDS` ago.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import socket
import stat
import sys
import tempfile
import time
import unicodedata
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["staging_dir", "publish", "check_name", "check_out_dir", "check_targets", "recover", "ExportError",
           "STAGING_PREFIX", "MAX_NAME_BYTES", "FOREIGN_STAGE_SECONDS"]



class ExportError(RuntimeError):
    """A failure while writing files (disk full, permissions, a missing package)."""


#: Prefix of the hidden staging folders (their names then carry the process id and a random part).
STAGING_PREFIX = ".islandkit-staging-"
#: Inside a staging folder: who owns it (host, boot id, pid), and the journal of a publish under way.
OWNER_FILE = ".owner.json"
JOURNAL_FILE = ".journal.json"
#: A staging folder of another host whose lock is free is removed only when it is older than this
#: (a file system whose locks do not cross hosts would otherwise show a live one as free).
FOREIGN_STAGE_SECONDS = 24 * 3600
#: A staging folder without an owner record (one being created, or left by an older islandkit)
#: is removed only when its lock is free and it is older than this.
UNOWNED_STAGE_SECONDS = 600

#: Test-only fault hook: the publish stops for a minute after this many renames (after printing a
#: line on stderr), so a test can kill -9 it in the publish window. Never set it in production.
_HOOK_PUBLISH_STALL = "ISLANDKIT_TEST_PUBLISH_STALL_AFTER"
# The same for the staging side: stall (60 s) once N formats are staged, so a signal test can catch a
# small, quick export mid-way instead of racing a big one.
_HOOK_STAGE_STALL = "ISLANDKIT_TEST_STAGE_STALL_AFTER"


#: Longest file name (one path component) Linux file systems take, in bytes.
MAX_NAME_BYTES = 255

#: Characters refused in names besides the control characters: line and paragraph separators
#: (``str.splitlines`` splits a printed path there) and the bidirectional controls (they make a
#: name display as another, "evil\u202egnp.exe").
_INVISIBLE = {"\u2028": "LINE SEPARATOR", "\u2029": "PARAGRAPH SEPARATOR", "\u200e": "LEFT-TO-RIGHT MARK",
              "\u200f": "RIGHT-TO-LEFT MARK", "\u061c": "ARABIC LETTER MARK",
              **{chr(c): unicodedata.name(chr(c)) for c in range(0x202A, 0x202F)},
              **{chr(c): unicodedata.name(chr(c)) for c in range(0x2066, 0x206A)}}


def _is_control(ch: str) -> bool:
    code = ord(ch)
    return code < 0x20 or 0x7F <= code <= 0x9F


def check_name(name: str, suffixes: tuple[str, ...] = (), what: str = "name") -> None:
    """Raise ValueError unless ``name`` is a plain file stem that every file named from it can carry.

    Refused: empty names, leading or trailing spaces, folders (``/``, ``\\``, ``.``, ``..``, a
    leading ``.``), NUL and every other control character (C0, DEL, C1: they break "one path a
    line" and terminals), the line and paragraph separators U+2028/U+2029 and the bidirectional
    controls (U+200E/F, U+202A-202E, U+2066-2069), text that is not valid Unicode (bytes of a
    non-UTF-8 command line, which Python carries as lone surrogates), and names whose longest file
    (``name`` + the longest of ``suffixes``; a suffix starting with ``/`` is a file inside a
    folder ``name``) would not fit :data:`MAX_NAME_BYTES` bytes of UTF-8. ``what`` names the
    name in the message (``--name``, ``--name-template``).
    """
    if not isinstance(name, str) or not name or name.strip() != name:
        raise ValueError(f"{what} {name!r}: must be a non-empty file stem without leading or trailing spaces")
    surrogate = next((ch for ch in name if 0xD800 <= ord(ch) <= 0xDFFF), None)
    if surrogate is not None:
        shown = name.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace") \
            if 0xDC80 <= ord(surrogate) <= 0xDCFF else name.encode("utf-8", "backslashreplace").decode()
        raise ValueError(f"{what} '{shown}': is not UTF-8 text (shown with \\x escapes); names must be valid UTF-8")
    if "/" in name or "\\" in name or "\0" in name or name in (".", "..") or name.startswith("."):
        raise ValueError(f"{what} {name!r}: must be a plain file stem without '/', '\\', NUL or a leading '.'")
    bad = next((ch for ch in name if _is_control(ch)), None)
    if bad is not None:
        raise ValueError(f"{what} {name!r}: must not contain control characters (found U+{ord(bad):04X})")
    bad = next((ch for ch in name if ch in _INVISIBLE), None)
    if bad is not None:
        raise ValueError(f"{what} {name!r}: must not contain line separators or bidirectional controls "
                         f"(found U+{ord(bad):04X} {_INVISIBLE[bad]})")
    longest = max([len(name.encode("utf-8"))] + [
        len(name.encode("utf-8")) + len(s.encode("utf-8")) for s in suffixes if not s.startswith("/")
    ] + [len(s[1:].encode("utf-8")) for s in suffixes if s.startswith("/")])
    if longest > MAX_NAME_BYTES:
        room = MAX_NAME_BYTES - max([0] + [len(s.encode("utf-8")) for s in suffixes if not s.startswith("/")])
        raise ValueError(f"{what} {name[:40]!r}... is {len(name.encode('utf-8'))} bytes of UTF-8: the files it names "
                         f"would be {longest} bytes, more than the {MAX_NAME_BYTES} a file name may have; "
                         f"use at most {room} bytes for these formats")


def check_out_dir(out_dir: Path) -> None:
    """Raise ValueError if ``out_dir`` cannot be a folder: it (or a folder above it) is a file, or a dangling link."""
    if out_dir.is_symlink() and not out_dir.exists():
        raise ValueError(f"output folder {str(out_dir)!r} is a dangling symlink (it points to "
                         f"{os.readlink(out_dir)!r}, which does not exist); remove it or create its target")
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"output folder {str(out_dir)!r} is a file; give a folder (it is created if missing)")
    for parent in out_dir.absolute().parents:  # out/f/sub with f a file: mkdir would fail after the work
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"output folder {str(out_dir)!r}: {str(parent)!r} is a file, so no folder "
                                 f"can be made below it; give a folder")
            break


def check_targets(out_dir: Path, name: str, suffixes: tuple[str, ...]) -> None:
    """Raise ValueError if a file ``name + suffix`` could not be published into ``out_dir``: a link
    where its folder should be (``NAME/`` of a ``/...`` suffix), or a folder where it should be."""
    for suffix in suffixes:
        parts = (name, *suffix[1:].split("/")) if suffix.startswith("/") else tuple((name + suffix).split("/"))
        here = out_dir
        for k, part in enumerate(parts):
            here = here / part
            try:
                st = os.lstat(here)
            except OSError:
                break
            last = k == len(parts) - 1
            if not last and stat.S_ISLNK(st.st_mode):
                raise ValueError(f"{str(here)!r} is a symbolic link; islandkit does not follow links inside "
                                 f"the output folder (so nothing is written elsewhere): remove it")
            if not last and not stat.S_ISDIR(st.st_mode):
                raise ValueError(f"{str(here)!r} is a file where the folder of {name + suffix!r} goes: remove it")
            if last and stat.S_ISDIR(st.st_mode):
                raise ValueError(f"{str(here)!r} is a folder where a file goes: remove it or choose another --name")


# -- owning a staging folder --------------------------------------------------------------------------


def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return ""


def _owner_record() -> dict:
    return {"host": socket.gethostname(), "boot_id": _boot_id(), "pid": os.getpid()}


def _lock_free(fd: int) -> bool:
    """Whether no process holds an flock on ``fd``'s file (takes and keeps it if so)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return False
        raise
    return True


def _owner_dead(stage_fd: int, age: float) -> bool:
    """With the stage's lock taken: whether its owner is known not to run any more."""
    try:
        fd = os.open(OWNER_FILE, os.O_RDONLY | os.O_NOFOLLOW, dir_fd=stage_fd)
        with os.fdopen(fd, "rb") as fh:
            owner = json.loads(fh.read(4096))
        host, boot, pid = owner["host"], owner["boot_id"], int(owner["pid"])
    except (OSError, ValueError, KeyError, TypeError):
        return age > UNOWNED_STAGE_SECONDS  # being created right now, or left by an older islandkit
    if host != socket.gethostname():
        return age > FOREIGN_STAGE_SECONDS
    if boot != _boot_id():
        return True
    return not _process_alive(pid)


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError as exc:
        return exc.errno == errno.EPERM
    return True


@contextmanager
def staging_dir(out_dir: Path) -> Iterator[Path]:
    """A fresh hidden folder inside ``out_dir`` (same file system, so renames are atomic), owned by
    this process while it exists: an flock held on it, and a record of host, boot id and pid.

    It is removed on the way out, whatever happens; files already published are kept. A publish
    left half done by a killed process (a journal in its stage) is finished first, and staging
    folders of dead owners are removed (see the module docstring for "dead").
    """
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        recover(out_dir)
        stage = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-", dir=out_dir)).resolve()
        stage_fd = os.open(stage, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError as exc:
        raise ExportError(f"cannot write to output folder {str(out_dir)!r}: {exc.strerror or exc}") from None
    keep = False
    try:
        fcntl.flock(stage_fd, fcntl.LOCK_EX)  # held until the folder is gone (or this process is)
        fd = os.open(OWNER_FILE, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644, dir_fd=stage_fd)
        with os.fdopen(fd, "w") as fh:
            json.dump(_owner_record(), fh)
        yield stage
    except _Committed:
        keep = True  # a journal is in it: the next run into the folder finishes the set
        raise
    finally:
        if not keep:
            shutil.rmtree(stage, ignore_errors=True)
        os.close(stage_fd)


def _remove_orphaned_stages(out_dir: Path) -> None:
    """Finish the publish of every dead owner's stage that has a journal, and remove dead owners' stages."""
    recover(out_dir)


def recover(out_dir: Path) -> None:
    """Roll forward the publishes that killed processes left half done in ``out_dir`` (a journal in
    their staging folder), and remove the staging folders of dead owners. Takes the folder's lock."""
    try:
        out_fd = os.open(out_dir, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        entries = [e for e in os.listdir(out_fd) if e.startswith(STAGING_PREFIX)]
        if not entries:
            return
        fcntl.flock(out_fd, fcntl.LOCK_EX)
        _recover_locked(out_fd, out_dir)
    finally:
        os.close(out_fd)


def _recover_locked(out_fd: int, out_dir: Path) -> None:
    """With the folder's lock held: roll forward dead stages' journals, then remove those stages."""
    now = time.time()
    for entry in sorted(os.listdir(out_fd)):
        if not entry.startswith(STAGING_PREFIX):
            continue
        try:
            stage_fd = os.open(entry, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=out_fd)
        except OSError:
            continue
        try:
            age = now - os.fstat(stage_fd).st_mtime
            if not _lock_free(stage_fd) or not _owner_dead(stage_fd, age):
                continue
            journal = _read_journal(stage_fd)
            if journal is not None:
                try:
                    _rename_all(out_fd, stage_fd, journal, out_dir, skip_missing=True)
                except ExportError as exc:
                    print(f"islandkit: warning: cannot finish the interrupted publish in {entry}: {exc}",
                          file=sys.stderr)
                    continue
            shutil.rmtree(out_dir / entry, ignore_errors=True)
        finally:
            os.close(stage_fd)


def _read_journal(stage_fd: int) -> list[str] | None:
    try:
        fd = os.open(JOURNAL_FILE, os.O_RDONLY | os.O_NOFOLLOW, dir_fd=stage_fd)
    except FileNotFoundError:
        return None
    with os.fdopen(fd, "rb") as fh:
        try:
            files = json.loads(fh.read())
        except ValueError:
            return None  # torn before its rename: cannot be (the journal is renamed into place whole)
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return files


# -- publishing -----------------------------------------------------------------------------------------


class _Committed(ExportError):
    """A failure after the journal was written: the stage is kept for the next run to finish."""


def _open_dir(parent_fd: int, part: str, create: bool, shown: Path) -> int:
    """``part`` below ``parent_fd`` opened as a folder without following a link (made if ``create``)."""
    flags = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW
    try:
        return os.open(part, flags, dir_fd=parent_fd)
    except FileNotFoundError:
        if not create:
            raise
        try:
            os.mkdir(part, 0o755, dir_fd=parent_fd)
        except FileExistsError:
            pass
        return os.open(part, flags, dir_fd=parent_fd)
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.ENOTDIR):
            try:
                is_link = stat.S_ISLNK(os.stat(part, dir_fd=parent_fd, follow_symlinks=False).st_mode)
            except OSError:
                is_link = False
            if is_link:
                raise ExportError(f"{str(shown)!r} is a symbolic link; islandkit does not follow links inside "
                                  f"the output folder (so nothing is written elsewhere): remove it") from None
            raise ExportError(f"{str(shown)!r} is a file where a folder goes: remove it") from None
        raise


def _relative_parts(stage: Path, staged: Path) -> tuple[str, ...]:
    """The path of ``staged`` inside ``stage`` as parts; ExportError if it is not inside it."""
    staged = Path(staged)
    if not staged.is_absolute():
        staged = Path.cwd() / staged
    try:
        parts = Path(os.path.normpath(staged)).relative_to(stage).parts
    except ValueError:
        raise ExportError(f"a format returned {str(staged)!r}, which is not in its staging folder; "
                          f"nothing was published") from None
    if not parts or any(p in ("..", ".") for p in parts) or parts[0] in (OWNER_FILE, JOURNAL_FILE):
        raise ExportError(f"a format returned {str(staged)!r}, not a file of its staging folder; nothing was published")
    return parts


def _check_staged(stage_fd: int, parts: tuple[str, ...], shown: Path) -> None:
    """Open every folder of a staged file without following links, check it is a regular file, fsync it."""
    fds = []
    try:
        here = stage_fd
        for part in parts[:-1]:
            here = _open_dir(here, part, False, shown)
            fds.append(here)
        fd = os.open(parts[-1], os.O_RDONLY | os.O_NOFOLLOW, dir_fd=here)
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise ExportError(f"a format staged {str(shown)!r}, which is not a regular file; nothing was published")
            os.fsync(fd)  # the bytes reach the disk before a name points at them
        finally:
            os.close(fd)
        if fds:
            os.fsync(fds[-1])
    except FileNotFoundError:
        raise ExportError(f"a format returned {str(shown)!r}, which it did not write; nothing was published") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ExportError(f"a format staged {str(shown)!r} as a symbolic link; nothing was published") from None
        raise ExportError(f"cannot read staged {str(shown)!r}: {exc.strerror or exc}") from None
    finally:
        for fd in fds:
            os.close(fd)


def _check_target(out_fd: int, parts: tuple[str, ...], out_dir: Path) -> None:
    """Every existing folder on the way to ``out_dir/parts`` is a folder and no link; the file's
    place holds no folder. Nothing is created."""
    fds = []
    try:
        here = out_fd
        shown = out_dir
        for part in parts[:-1]:
            shown = shown / part
            try:
                here = _open_dir(here, part, False, shown)
            except FileNotFoundError:
                return
            fds.append(here)
        try:
            st = os.stat(parts[-1], dir_fd=here, follow_symlinks=False)
        except FileNotFoundError:
            return
        if stat.S_ISDIR(st.st_mode):
            raise ExportError(f"cannot write {str(out_dir.joinpath(*parts))!r}: a folder is in the way "
                              f"(remove it); nothing was published")
    except OSError as exc:
        raise ExportError(f"cannot write {str(out_dir.joinpath(*parts))!r}: {exc.strerror or exc}") from None
    finally:
        for fd in fds:
            os.close(fd)


def stall_after_staging(formats_staged: int) -> None:
    """The :data:`_HOOK_STAGE_STALL` test hook: sleep a minute once ``formats_staged`` formats are staged."""
    stall = os.environ.get(_HOOK_STAGE_STALL, "")
    if stall.isdigit() and formats_staged == int(stall):
        print(f"islandkit: test hook {_HOOK_STAGE_STALL}: stalled after {formats_staged} formats", file=sys.stderr,
              flush=True)
        time.sleep(60)


def _rename_all(out_fd: int, stage_fd: int, files: list[str], out_dir: Path, skip_missing: bool = False) -> None:
    """Rename each staged file (a relative path) to the same place below ``out_fd``, by descriptors."""
    stall = os.environ.get(_HOOK_PUBLISH_STALL, "")
    moved = 0
    for relative in files:
        parts = tuple(relative.split("/"))
        target = out_dir.joinpath(*parts)
        opened = []
        try:
            src, dst = stage_fd, out_fd
            for k, part in enumerate(parts[:-1]):
                src = _open_dir(src, part, False, out_dir)
                opened.append(src)
                dst = _open_dir(dst, part, True, out_dir.joinpath(*parts[: k + 1]))
                opened.append(dst)
            try:
                os.rename(parts[-1], parts[-1], src_dir_fd=src, dst_dir_fd=dst)
            except FileNotFoundError:
                if not skip_missing:  # in a roll-forward: moved before the kill
                    raise
            os.fsync(dst)
        except ExportError:
            raise
        except OSError as exc:
            raise ExportError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
        finally:
            for fd in opened:
                os.close(fd)
        moved += 1
        if stall.isdigit() and moved == int(stall):
            print(f"islandkit: test hook {_HOOK_PUBLISH_STALL}: stalled after {moved} renames", file=sys.stderr,
                  flush=True)
            time.sleep(60)


def publish(stage: Path, staged_files: list[Path], out_dir: Path) -> list[Path]:
    """Move finished files from ``stage`` to the same relative place in ``out_dir``, as one set.

    Every staged path (inside ``stage``, a regular file, reached without links) and every target
    (no folder in the way, no link on the way) is checked and every staged file fsynced before
    anything moves; then, under a lock on ``out_dir``, a journal of the set is written into the
    stage and the files are renamed by directory descriptors. A reader sees the old complete
    file or the new complete file, never a mix within a file; a process killed during the renames
    leaves the journal, and the next export into ``out_dir`` finishes them before its own.
    """
    stage = Path(os.path.normpath(Path(stage).absolute()))
    out_dir = Path(out_dir)
    relative: list[tuple[str, ...]] = []
    for staged in staged_files:
        parts = _relative_parts(stage, staged)
        if parts not in relative:
            relative.append(parts)
    try:
        stage_fd = os.open(stage, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        out_fd = os.open(out_dir, os.O_RDONLY | os.O_DIRECTORY)
    except OSError as exc:
        raise ExportError(f"cannot write to output folder {str(out_dir)!r}: {exc.strerror or exc}") from None
    try:
        for parts in relative:
            _check_staged(stage_fd, parts, stage.joinpath(*parts))
        fcntl.flock(out_fd, fcntl.LOCK_EX)  # concurrent exports into one folder take turns
        _recover_locked(out_fd, out_dir)  # a dead export's set lands before this one, never after it
        for parts in relative:
            _check_target(out_fd, parts, out_dir)
        names = ["/".join(parts) for parts in relative]
        _write_journal(stage_fd, names)
        try:
            _rename_all(out_fd, stage_fd, names, out_dir)
        except ExportError as exc:
            raise _Committed(f"{exc}; the rest of the set stays in {str(stage)!r} and the next export into "
                             f"{str(out_dir)!r} puts it in place") from None
        os.unlink(JOURNAL_FILE, dir_fd=stage_fd)
    finally:
        os.close(out_fd)  # closing releases the lock
        os.close(stage_fd)
    return [out_dir.joinpath(*parts) for parts in relative]


def _write_journal(stage_fd: int, names: list[str]) -> None:
    tmp = JOURNAL_FILE + ".tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644, dir_fd=stage_fd)
    with os.fdopen(fd, "w") as fh:
        json.dump(names, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.rename(tmp, JOURNAL_FILE, src_dir_fd=stage_fd, dst_dir_fd=stage_fd)
    os.fsync(stage_fd)
