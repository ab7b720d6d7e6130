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

__all__ = ["Stage", "stream_key", "stage_rng", "check_stage_list", "describe", "TOPOLOGY_VALUES"]

#: What the ``cells`` value (the :class:`islandkit.cells.CellTopology`) offers to the stages after
#: it, by name.
TOPOLOGY_VALUES = ("sites", "area", "corners", "polygon_offsets", "polygon_corners", "neighbor_offsets",
                   "neighbor_cells", "edge_corners", "edge_cells", "is_border")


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
    updates : the names among ``writes`` that an earlier stage wrote and this one refines (the
        relief stage updates ``elevation``); any other write must be a new name. Checked when the
        stage list is imported (:func:`check_stage_list`), so the list says which ``elevation`` a
        stage reads: the last one written before it.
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
    updates: tuple[str, ...] = ()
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


def check_stage_list(stages: tuple[Stage, ...]) -> None:
    """Raise TypeError unless every read of every stage is written by an earlier stage (or is the
    ``canvas_size``), every optional read by an earlier stage that may be switched off, and every
    name a stage writes again is declared in its ``updates`` (and only such names)."""
    written: dict[str, str] = {"canvas_size": "the config"}
    for stage in stages:
        missing = [name for name in stage.reads if name not in written]
        if missing:
            raise TypeError(f"stage {stage.name!r} reads {missing[0]!r}, which no earlier stage writes")
        for name in stage.optional_reads:
            if name not in written and not any(name in s.output_names for s in stages):
                raise TypeError(f"stage {stage.name!r} optionally reads {name!r}, which no stage writes")
        for name in stage.output_names:
            if name in written and name not in stage.updates:
                raise TypeError(f"stage {stage.name!r} writes {name!r} again (first by {written[name]!r}) "
                                f"without declaring it in updates")
        for name in stage.updates:
            if name not in written:
                raise TypeError(f"stage {stage.name!r} updates {name!r}, which no earlier stage writes")
            if name not in stage.output_names:
                raise TypeError(f"stage {stage.name!r} updates {name!r} but does not write it")
        for name in stage.output_names:
            written.setdefault(name, stage.name)
            if name == "cells":
                for value in TOPOLOGY_VALUES:
                    written.setdefault(value, stage.name)


def describe(stage: Stage) -> str:
    """``name: reads -> writes [group]``, as ``islandkit stages`` prints it; an updated name is
    marked ``~name``, an optional read ``name?``, a value for later stages only ``_name``."""
    reads = [*stage.reads, *(f"{n}?" for n in stage.optional_reads)]
    writes = [f"~{n}" if n in stage.updates else n for n in stage.output_names]
    group = f" [{stage.group}]" if stage.group else ""
    return f"{stage.name}: {', '.join(reads) or '-'} -> {', '.join(writes)}{group}"
