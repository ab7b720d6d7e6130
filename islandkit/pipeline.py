"""generate(config) -> Island: the declared stages run in order, each with its own named random stream.

A stage is a module with a pure function and a :class:`islandkit.stage.Stage` declaration;
:data:`islandkit.stages.STAGES` lists them. Adding a stage is one module and one entry there: its config group
joins :class:`islandkit.IslandConfig` and TOML, its attributes join ``Island.cell_data`` and
every format that writes all attributes.
"""
from __future__ import annotations

import time
from typing import Any, Callable

from .attributes import AttributeTable
from .blas import single_blas_thread
from .config import IslandConfig
from .island import Island
from .stage import TOPOLOGY_VALUES, Stage, stage_rng
from . import stages

__all__ = ["generate", "STAGES", "STAGE_NAMES", "ProgressCallback", "declared_attributes", "optional_attributes"]

#: Stage names in order, as reported to progress callbacks and in ``Island.stage_seconds``.
STAGE_NAMES = tuple(s.name for s in stages.STAGES)
#: The stage list (:data:`islandkit.stages.STAGES`), under its old name.
STAGES = stages.STAGES

#: ``progress(stage, done, total)``: ``done`` of ``total`` units of ``stage`` are finished.
ProgressCallback = Callable[[str, int, int], None]

# Plain-name outputs that are geometry; any other plain name is a product (Island.products).
_GEOMETRY = ("sites", "cells")



def generate(config: IslandConfig | None = None, *, progress: ProgressCallback | None = None, **overrides: Any) -> Island:
    """Generate the island a config describes.

    Parameters
    ----------
    config : IslandConfig, optional
        Defaults to ``IslandConfig()`` (the seed report's settings).
    progress : callable(stage, done, total), optional
        Called as stages advance (Lloyd once per iteration); for progress bars.
    **overrides
        Plain field names replacing config values, e.g. ``generate(seed=7, cells=2000)``.

    Returns
    -------
    Island

    Raises
    ------
    islandkit.ConfigError
        If a config value or override is not allowed.
    """
    config = config or IslandConfig()
    if overrides:
        config = config.replace(**overrides)
    with single_blas_thread():
        return _run_stages(config, progress)


def _run_stages(config: IslandConfig, progress: ProgressCallback | None) -> Island:
    report = progress or (lambda stage, done, total: None)
    values: dict[str, Any] = {"canvas_size": config.canvas.size}
    produced: list[tuple[Any, Any]] = []
    products: dict[str, Any] = {}
    seconds: dict[str, float] = {}
    # A transient value (``_name``) goes once the last stage reading it has run.
    last_read = {name: k for k, stage in enumerate(stages.STAGES) for name in (*stage.reads, *stage.optional_reads)
                 if name.startswith("_")}
    for k, stage in enumerate(stages.STAGES):
        args = [values[name] for name in stage.reads]
        args += [values.get(name) for name in stage.optional_reads]  # None: no stage made it
        for name in [n for n, last in last_read.items() if last == k]:
            values.pop(name, None)
        if stage.settings is not None:
            args.append(config.groups[stage.group])
        if stage.random:
            args.append(stage_rng(config.seed, stage))
        finished = []
        kwargs = {}
        if stage.progress:
            def step(done: int, total: int, _name: str = stage.name) -> None:
                report(_name, done, total)
                if done >= total:
                    finished.append(True)
            kwargs["progress"] = step
        start = time.perf_counter()
        result = stage.compute(*args, **kwargs)
        seconds[stage.name] = time.perf_counter() - start
        if result is None and stage.optional:
            results = ()  # switched off: it adds nothing
        else:
            results = result if len(stage.writes) > 1 else (result,)
        for spec, value in zip(stage.writes, results):
            name = spec if isinstance(spec, str) else spec.name
            values[name] = value
            if name == "cells":
                values.update({k: getattr(value, k) for k in TOPOLOGY_VALUES})
            elif name.startswith("_"):
                pass  # a value for later stages only (the Lloyd stage's triangulation), not kept
            elif not isinstance(spec, str):
                produced.append((spec, value))
            elif name not in _GEOMETRY:
                products[name] = value
        if not finished:
            report(stage.name, 1, 1)
    topology = values["cells"]
    cell_data = AttributeTable("cell", topology.n_cells)
    for spec, value in produced:
        cell_data.add(spec, value)
    return Island(config, topology, cell_data, products=products, stage_seconds=seconds)


def optional_attributes(element: str = "cell") -> frozenset[str]:
    """Names of the attributes of stages that can be switched off (absent from some islands); an
    attribute a stage that always runs makes too (``moisture``, ``biome``, refined by the climate
    stages) is never absent."""
    always = {spec.name for stage in stages.STAGES if not stage.optional for spec in stage.attributes}
    return frozenset(spec.name for stage in stages.STAGES if stage.optional for spec in stage.attributes
                     if spec.element == element and spec.name not in always)


def declared_attributes(element: str = "cell", *, record_order: bool = False) -> tuple:
    """The :class:`~islandkit.attributes.Attribute` declarations of every stage for ``element``,
    in pipeline order (or, with ``record_order``, in the order text formats write them)."""
    table = AttributeTable(element, 0)
    for stage in stages.STAGES:
        for spec in stage.attributes:
            if spec.element == element:
                table.add(spec, [])
    return table.for_records() if record_order else table.specs
