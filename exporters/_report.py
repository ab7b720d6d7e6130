"""Progress from inside the writers: ``report(stage, done, total)`` reaches the export's callback.

Writers keep their plain ``write(island, folder, name, options)`` signature; :func:`export_many`
sets the callback for the duration of one export, and writers that stream (the region list, the
GeoJSON) report how many cells they have written.
"""
from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar
from typing import Callable, Iterator

__all__ = ["reporting", "report"]

_callback: ContextVar[Callable[[str, int, int], None] | None] = ContextVar("islandkit_export_progress",
                                                                        default=None)


@contextmanager
def reporting(callback: Callable[[str, int, int], None] | None) -> Iterator[None]:
    token = _callback.set(callback)
    try:
        yield
    finally:
        _callback.reset(token)


def report(stage: str, done: int, total: int) -> None:
    callback = _callback.get()
    if callback is not None:
        callback(stage, done, total)
