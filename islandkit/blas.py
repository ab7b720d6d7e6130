"""One BLAS thread around islandkit's work: no stage or format gains from BLAS threads, and on a busy machine they cost 10-100x.

islandkit's linear algebra is many small calls (per triangle, per cell), never one large product.
OpenBLAS threads spin-wait between such calls, and when another process holds the other cores
that spinning is what the wall time is made of (a heightmap measured 0.1 s alone and up to 98 s
beside a busy process). ``generate`` and ``export_many`` therefore run inside
:func:`single_blas_thread`, and batch workers do the same for their whole life.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

__all__ = ["single_blas_thread"]


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Limit every loaded BLAS library (OpenBLAS, MKL, BLIS) to one thread inside the block."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
