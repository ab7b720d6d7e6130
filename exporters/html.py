"""The ``html`` format: ``NAME.html``, one offline page that shows the island in 3D in a WebGL2 browser.

The page (:file:`exporters/viewer/`: ``page.html``, ``viewer.js``, ``viewer.css``, MIT, islandkit's
own code) draws the island's glb with orbit controls, switches between layers (the biome texture,
and per-cell colours of height, rainfall, temperature, moisture, watershed and flow when the island
has them), shows rivers, lakes and the sea, and lists a clicked cell's id and values. It loads
nothing from the network.

What it draws:

- the mesh is the glTF format's own glb (found through the format registry, so this module
  imports no other format), written with ``gltf_quantize`` (KHR_mesh_quantization: about half
  the bytes), without ``COLOR_0``, with ``_CELL_ID``, one tile, no collision mesh; the mesh style,
  heights, texture and palette are this export's options;
- the cell values: one little-endian float32 column per cell attribute (ids, flags and labels
  are exact in float32 up to 2**24 cells) and ``height`` in metres, as the mesh has it.

Small islands (glb and values together at most ``html_embed_limit`` MiB) are embedded in the page
as base64, so ``NAME.html`` is the only file and opens from disk. Larger ones go beside it as
``NAME.viewer.glb`` and ``NAME.viewer.bin``, which the page fetches: a browser does not let a page
opened from ``file://`` read its neighbours (Chromium refuses), so such a page is opened through
``islandkit view`` (:mod:`islandkit.view`), and says so when opened from disk.

Why a small WebGL2 viewer of our own rather than three.js: the page needs one textured,
quantized mesh, a per-cell colour lookup, a sea plane, orbiting and id picking, about 600 lines;
three.js with its glTF loader and OrbitControls is about 1 MB minified, inlined into every page
(a batch of a thousand islands would carry a gigabyte of copies), and its loader would still need
our own code for the cell ids. The output is deterministic: the same island and options give the
same bytes.
"""
from __future__ import annotations

import base64
import html
import json
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from urllib.parse import quote

import numpy as np

from islandkit import provenance
from islandkit.biomes import ALL_BIOMES
from islandkit.formats import Format, export_options, get_format
from islandkit.options import OptionSpec, option

from .heights import HeightOptions, UnitsOptions, elevation_to_metres
from .mesh.terrain import MeshOptions
from .texture import PaletteOptions, TextureOptions
from .water import WaterOptions

__all__ = ["HtmlOptions", "LAYERS", "VIEWER_GLTF", "write", "viewer_data", "page_text", "FORMAT"]


@dataclass(frozen=True)
class HtmlOptions(OptionSpec):
    """How the viewer page holds the island."""

    html_embed_limit: int = option(
        16, "html: embed the mesh and cell values in NAME.html up to this many MiB; above it they go beside "
        "the page as NAME.viewer.glb and NAME.viewer.bin (open such a page with islandkit view)",
        low=0, high=4096, unit="MiB", metavar="MIB")


#: The layers the page offers, in its order: (key, button title, cell column, colour scheme). Only
#: those whose column the island has are offered; ``biome`` is the biome texture itself.
LAYERS = (
    ("biome", "Biome", None, "texture"),
    ("height", "Height", "height", "height"),
    ("rainfall", "Rainfall", "rainfall", "wet"),
    ("temperature", "Temperature", "temperature", "temperature"),
    ("moisture", "Moisture", "moisture", "wet"),
    ("watershed", "Watershed", "watershed", "categorical"),
    ("flow", "Flow", "flow", "flow"),
)

#: The glTF options of the viewer's glb, over this export's mesh, height, texture and palette options.
VIEWER_GLTF = {"gltf_quantize": True, "vertex_colors": False, "cell_id": True, "gltf_separate": False,
               "tiles": 1, "collision": False, "sea": False}

_MIB = 1 << 20


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.html`` (and, above ``html_embed_limit``, ``NAME.viewer.glb`` and
    ``NAME.viewer.bin``) into ``folder``; return the paths written."""
    folder = Path(folder)
    glb = _viewer_glb(island, folder, name, options)
    cells, meta = viewer_data(island, options)
    embed = len(glb) + len(cells) <= options.html_embed_limit * _MIB
    paths = []
    if embed:
        meta["source"] = {"embedded": True}
        data = {"island-glb": glb, "island-cells": cells}
    else:
        glb_name, bin_name = f"{name}.viewer.glb", f"{name}.viewer.bin"
        (folder / glb_name).write_bytes(glb)
        (folder / bin_name).write_bytes(cells)
        paths += [(folder / glb_name).resolve(), (folder / bin_name).resolve()]
        # Relative URI references (RFC 3986): the file names percent-encoded.
        meta["source"] = {"embedded": False, "glb": quote(glb_name, safe=""), "cells": quote(bin_name, safe="")}
        data = {}
    path = folder / f"{name}.html"
    path.write_text(page_text(name, meta, data), encoding="utf-8")
    return [path.resolve(), *paths]


def _viewer_glb(island, folder: Path, name: str, options) -> bytes:
    """The glTF format's glb of ``island`` with :data:`VIEWER_GLTF` over this export's options."""
    gltf = get_format("gltf")
    known = {info.name for spec in gltf.options for info in spec.infos()}
    values = {k: v for k, v in options.to_dict().items() if k in known}
    viewer_options = export_options(["gltf"], **{**values, **VIEWER_GLTF})
    with tempfile.TemporaryDirectory(dir=folder, prefix=".html-glb-") as tmp:
        written = gltf.write(island, Path(tmp), name, viewer_options)
        glb = [p for p in map(Path, written) if p.suffix == ".glb"]
        if len(glb) != 1:
            raise RuntimeError(f"the gltf format wrote {[p.name for p in map(Path, written)]}, not one .glb")
        return glb[0].read_bytes()


def viewer_data(island, options) -> tuple[bytes, dict]:
    """The cell values the page reads and the page's description of the island.

    Returns
    -------
    cells : bytes, ``len(columns)`` little-endian float32 columns of ``n_cells`` values each
    meta : dict, JSON-ready: name-independent island facts, ``columns`` (name, kind, unit,
        description, labels, decimals of each column), ``layers`` and the ``biomes`` present
    """
    data = island.cell_data
    n = int(island.n_cells)
    heights = options.spec(HeightOptions)
    columns: list[tuple[dict, np.ndarray]] = []
    if "elevation" in data:
        columns.append(({"name": "height", "kind": "float", "unit": "m", "decimals": 2,
                         "description": "height of the cell's top in metres, as the mesh draws it"},
                        elevation_to_metres(island.elevation, heights)))
    for spec in data.specs:
        entry = {"name": spec.name, "kind": spec.kind, "unit": spec.unit, "description": spec.description,
                 "decimals": spec.decimals}
        if spec.labels:
            entry["labels"] = list(spec.labels)
        columns.append((entry, np.asarray(data[spec.name])))
    cells = b"".join(np.ascontiguousarray(values, dtype="<f4").tobytes() for _, values in columns)
    names = {entry["name"] for entry, _ in columns}
    descriptions = {entry["name"]: entry["description"] for entry, _ in columns}
    layers = [{"key": key, "title": title, "column": column, "scheme": scheme,
               "unit": next((e["unit"] for e, _ in columns if e["name"] == column), ""),
               "description": "the biome texture" if column is None else descriptions[column]}
              for key, title, column, scheme in LAYERS if column is None or column in names]
    present = np.flatnonzero(np.bincount(np.asarray(island.biome, dtype=np.int64), minlength=len(ALL_BIOMES)))
    biomes = [{"id": int(b), "name": ALL_BIOMES[b].name, "color": ALL_BIOMES[b].color} for b in present.tolist()]
    units = options.spec(UnitsOptions)
    meta = {
        "seed": island.seed,
        "islandkit_version": provenance.record(island)["islandkit_version"],
        "n_cells": n,
        "size_m": float(island.canvas_size) * units.meters_per_unit,
        "columns": [entry for entry, _ in columns],
        "layers": layers,
        "biomes": biomes,
    }
    return cells, meta


def _asset(file_name: str) -> str:
    return resources.files("exporters").joinpath("viewer", file_name).read_text(encoding="utf-8")


def page_text(name: str, meta: dict, data: dict[str, bytes]) -> str:
    """The page: the template with the style, the script, ``meta`` (plus ``name``) as JSON and each
    ``data`` block (element id -> bytes) as base64."""
    meta = {"name": name, **meta}
    # In a <script> element only "</" can end it early: written as "<\/", which JSON reads the same.
    meta_json = json.dumps(meta, ensure_ascii=False, sort_keys=True, allow_nan=False).replace("</", "<\\/")
    blocks = "\n".join(f'<script id="{key}" type="application/octet-stream">{base64.b64encode(value).decode("ascii")}'
                       "</script>" for key, value in data.items())
    text = _asset("page.html")
    # One pass over the placeholders, so nothing substituted is substituted again.
    parts = {"@@GENERATOR@@": html.escape(provenance.SOFTWARE), "@@TITLE@@": html.escape(f"{name} (islandkit)"),
             "@@STYLE@@": _asset("viewer.css"), "@@META@@": meta_json, "@@DATA@@": blocks,
             "@@SCRIPT@@": _asset("viewer.js").replace("</", "<\\/")}
    out, rest = [], text
    while "@@" in rest:
        head, _, tail = rest.partition("@@")
        key, _, after = tail.partition("@@")
        token = f"@@{key}@@"
        if token not in parts:
            raise ValueError(f"viewer template: unknown placeholder {token}")
        out += [head, parts[token]]
        rest = after
    out.append(rest)
    return "".join(out)


FORMAT = Format(
    "html", (".html", ".viewer.glb", ".viewer.bin"),
    "an offline page showing the island in 3D: orbit, layers, water, a clicked cell's values", write,
    options=(MeshOptions, HeightOptions, UnitsOptions, TextureOptions, PaletteOptions, WaterOptions, HtmlOptions),
    order=95,
)
