"""Reading a file a user names (``--config``, ``--seeds-file``): a regular file, at most a byte cap, never a FIFO or a device.

A FIFO would block the open (or the read) forever and ``/dev/zero`` would be read until memory
runs out, so the file is opened without blocking, checked to be a regular file through its own
descriptor (no window between a check and the open), and read in blocks that stop at the cap.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Iterator

__all__ = ["UserFileError", "open_regular", "read_capped", "iter_blocks"]

#: Bytes read at a time by :func:`iter_blocks`.
BLOCK_BYTES = 1 << 20


class UserFileError(ValueError):
    """The named file cannot be read as asked; the message is one line naming the file."""


def open_regular(path: str | Path, what: str) -> int:
    """A descriptor of ``path`` opened for reading, or :class:`UserFileError` unless it is a regular file."""
    shown = f"{what} {str(path)!r}"
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except IsADirectoryError:
        raise UserFileError(f"{shown}: is a folder, expected a file") from None
    except OSError as exc:
        raise UserFileError(f"{shown}: cannot read it ({exc.strerror or exc})") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise UserFileError(f"{shown}: is a folder, expected a file")
        if not stat.S_ISREG(mode):
            kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a character device" if stat.S_ISCHR(mode)
                    else "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode)
                    else "not a regular file")
            raise UserFileError(f"{shown}: is {kind}; give a regular file")
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def iter_blocks(path: str | Path, cap: int, what: str) -> Iterator[bytes]:
    """The bytes of the regular file ``path`` in blocks; :class:`UserFileError` once more than ``cap`` were read."""
    fd = open_regular(path, what)
    try:
        total = 0
        while True:
            try:
                block = os.read(fd, BLOCK_BYTES)
            except OSError as exc:
                raise UserFileError(f"{what} {str(path)!r}: cannot read it ({exc.strerror or exc})") from None
            if not block:
                return
            total += len(block)
            if total > cap:
                raise UserFileError(f"{what} {str(path)!r}: larger than {cap:,} bytes, the most read from such a file")
            yield block
    finally:
        os.close(fd)


def read_capped(path: str | Path, cap: int, what: str) -> bytes:
    """All bytes of the regular file ``path``, or :class:`UserFileError` if it holds more than ``cap``."""
    return b"".join(iter_blocks(path, cap, what))
