"""Provenance: the one record of how a file was made (seed, full config, islandkit version) every format writes.

Every format records the same facts under the same keys: ``seed``, ``config`` (the full island
config, :meth:`IslandConfig.to_dict`) and ``islandkit_version``. JSON formats and glTF ``extras``
embed :func:`record`; USD puts it in ``customLayerData``; PNG text chunks hold :func:`text_chunks`.
"""
from __future__ import annotations

import json
from typing import Any

from ._version import __version__

__all__ = ["record", "text_chunks", "SOFTWARE"]

#: The generator string (glTF ``asset.generator``, PNG ``Software``).
SOFTWARE = f"islandkit {__version__}"


def record(island: Any) -> dict[str, Any]:
    """``{"seed": ..., "config": {...}, "islandkit_version": ...}`` for ``island``."""
    return {"seed": int(island.seed), "config": island.config.to_dict(), "islandkit_version": __version__}


def text_chunks(island: Any) -> dict[str, str]:
    """The record as PNG tEXt chunks: ``islandkit:seed``, ``islandkit:config`` (sorted-key compact
    JSON), ``islandkit:version``, and ``Software``."""
    return {
        "Software": SOFTWARE,
        "islandkit:version": __version__,
        "islandkit:seed": str(island.seed),
        "islandkit:config": json.dumps(island.config.to_dict(), sort_keys=True, separators=(",", ":")),
    }
