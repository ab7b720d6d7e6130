"""Work shared between the formats of one export: computed once, dropped when the export ends.

``--format all`` asks for the biome texture four times (png, gltf, usd, usdz) and for the mesh three
times. :func:`export_many` opens a :func:`shared_work` scope; inside it :func:`memoized` computes each
key once. Outside a scope nothing is kept, so a long-lived Island never pins large arrays.
"""
from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any, Callable, Hashable, Iterator, TypeVar

__all__ = ["shared_work", "memoized"]

T = TypeVar("T")
_scope: ContextVar[dict | None] = ContextVar("islandkit_export_scope", default=None)


@contextmanager
def shared_work() -> Iterator[None]:
    token = _scope.set({})
    try:
        yield
    finally:
        _scope.reset(token)


def memoized(island: Any, key: Hashable, compute: Callable[[], T]) -> T:
    """``compute()``, or its earlier result for the same island and key within this scope.

    Results are shared, so callers must not modify them (arrays come back read-only where it matters).
    """
    scope = _scope.get()
    if scope is None:
        return compute()
    full_key = (id(island), key)
    if full_key not in scope:
        # Keep the island itself in the entry so its id cannot be reused while the scope lives.
        scope[full_key] = (island, compute())
    return scope[full_key][1]
