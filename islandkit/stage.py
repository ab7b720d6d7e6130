"""The declaration of a pipeline stage: a pure function, what it reads and writes, its settings and its random stream.

A stage module defines its function and one :class:`Stage` next to it; ``pipeline.STAGES`` lists
the declarations in order. The pipeline calls ``compute(*inputs, settings, rng)`` (geometry and
attributes first, in ``reads`` order, then the ``optional_reads`` in order, None for each one no
earlier stage made, then the config group, then the random stream, each only when declared) and stores the results under the ``writes`` names. A settings class named here
becomes a config group of :class:`islandkit.IslandConfig` and a ``[group]`` table in TOML, with
no edit in ``config.py``.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .attributes import Attribute

__all__ = ["Stage", "stream_key", "stage_rng"]


@dataclass(frozen=True)
class Stage:
    """One pipeline stage.

    Attributes
    ----------
    name : str, as reported to progress callbacks and in ``Island.stage_seconds``
    compute : the pure function
    reads : names of the values it takes, in argument order: geometry (``sites``, ``canvas_size``,
        ``cells`` (the :class:`islandkit.cells.CellTopology`), ``neighbor_offsets``, ...) or
        attributes of earlier stages
    optional_reads : names of values it takes after ``reads`` when an earlier stage made them, and
        None in their place when not (an optional stage switched off: hydrology reads ``rainfall``)
    writes : the :class:`Attribute` specs of its results (one array each, a tuple when several),
        or plain names: ``sites`` and ``cells`` are geometry, a name starting with ``_`` a value
        for later stages only (the Lloyd stage hands its triangulation to the cell stage as
        ``_triangulation``; the island does not keep it), any other name a product kept in
        ``Island.products`` (river polylines, lake records)
    group : config group name (``land``), or None
    settings : the frozen dataclass of that group (validated on construction)
    random : whether it takes a random stream (``numpy.random.Generator``) as its last argument
    stream : the stream's spawn key; None derives it from the name (:func:`stream_key`)
    progress : whether it takes ``progress=callable(done, total)`` and reports its own steps
    optional : whether it may return None (switched off by its settings): its attributes are then
        absent, and schemas list them as optional
    """

    name: str
    compute: Callable[..., Any]
    reads: tuple[str, ...] = ()
    optional_reads: tuple[str, ...] = ()
    writes: tuple[Attribute | str, ...] = ()
    group: str | None = None
    settings: type | None = None
    random: bool = False
    stream: int | None = None
    progress: bool = False
    optional: bool = False
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(w if isinstance(w, str) else w.name for w in self.writes)

    @property
    def attributes(self) -> tuple[Attribute, ...]:
        return tuple(w for w in self.writes if isinstance(w, Attribute))


def stream_key(stage: Stage) -> int:
    """The spawn key of a stage's random stream.

    Derived from the stage's name (CRC-32, offset past small integers), so adding, removing or
    reordering stages never reshuffles another stage's numbers. The seed report's three random
    stages keep the keys 0, 1 and 2 that ``SeedSequence(seed).spawn(3)`` gave them, so their
    islands stay bit-identical.
    """
    if stage.stream is not None:
        return stage.stream
    return (1 << 32) + zlib.crc32(stage.name.encode("utf-8"))


def stage_rng(seed: int, stage: Stage) -> np.random.Generator:
    """The random stream of ``stage`` for ``seed``: child ``stream_key(stage)`` of the seed's sequence."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(stream_key(stage),)))
