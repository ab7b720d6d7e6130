"""The water layer over the cells, in 2D: rivers as anti-aliased strokes and lakes as cell fills, at texture size.

Shared by the formats that paint water (the biome texture, ``NAME.water.png``). Rivers come from
the island's ``rivers`` product (polylines in canvas units with a width in metres per point),
lakes from its ``lake`` cell attribute; an island without hydrology has neither and gets no water.

Rivers are drawn with Pillow on a canvas ``SUPERSAMPLE`` times finer than the texture, one
round-capped stroke per segment at the segment's mean width, then averaged down: anti-aliased
edges, at least one texture pixel wide however narrow the river. Lakes are exactly the pixels whose
cell is a lake cell (:func:`exporters.texture.texture_cells`), so they line up with the biome
cells around them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.formats import shared
from islandkit.options import OptionSpec, option

from .heights import UnitsOptions
from .raster import TextureOptions, texture_cells

__all__ = ["WaterOptions", "RiverPath", "river_paths", "water_coverage", "river_coverage", "paint_water", "lake_colors", "RIVER_COLOR", "LAKE_COLOR",
           "SUPERSAMPLE"]

#: sRGB colours of rivers and lakes on the texture (one each, whatever the biome beneath).
RIVER_COLOR = "#3a8fd1"
LAKE_COLOR = "#2f7fc4"
#: Rivers are drawn this many times finer than the texture, then averaged down.
SUPERSAMPLE = 4


@dataclass(frozen=True)
class WaterOptions(OptionSpec):
    """Whether the 2D formats paint the water layer."""

    rivers: bool = option(True, "leave rivers and lakes off the texture (NAME.water.png still has them)",
                          flag="--no-rivers")


@dataclass(frozen=True, eq=False)
class RiverPath:
    """A river as the formats draw it: its polyline carried on to the shore it flows into.

    Attributes
    ----------
    points : (k, 2) float64, canvas units; a main stem's last point is the midpoint of the edge
        between its last cell and the sea or lake cell it runs into (so it meets the water)
    width : (k,) float64, metres
    cells : (c,) int64, the river's cells, source to mouth (one per point, c = k, for polylines
        through the cells; metre polylines, ``meander_amplitude > 0``, have more points than cells);
        the shore point belongs to the last river cell
    flow : (k,) float64, the river's ``flow`` per point (rain x canvas units², as the ``flow``
        cell attribute), rising downstream
    river : int, the id of the island's ``rivers`` record it was made from
    """

    points: np.ndarray
    width: np.ndarray
    cells: np.ndarray
    flow: np.ndarray | None = None
    river: int = -1


def river_paths(island) -> list[RiverPath]:
    """Every river of the island (its ``rivers`` product) as a :class:`RiverPath`."""
    rivers = island.products.get("rivers", ())
    if not rivers:
        return []
    edges = np.sort(np.asarray(island.edge_cells), axis=1)
    key = edges[:, 0] * (island.n_cells + 1) + edges[:, 1]
    order = np.argsort(key)
    corners = np.asarray(island.corners)
    paths = []
    for river in rivers:
        points = np.asarray(river.points, dtype=np.float64)
        width = np.asarray(river.width, dtype=np.float64)
        cells = np.asarray(river.cells, dtype=np.int64)
        flow = np.asarray(river.flow, dtype=np.float64)
        if river.joins < 0 and river.mouth_cell >= 0:
            a, b = sorted((int(cells[-1]), int(river.mouth_cell)))
            at = np.searchsorted(key, a * (island.n_cells + 1) + b, sorter=order)
            if at < len(order) and key[order[at]] == a * (island.n_cells + 1) + b:
                shore = corners[island.edge_corners[order[at]]].mean(axis=0)
            else:
                shore = None
            # Metre polylines (meander_amplitude > 0) end on the shore already.
            if shore is not None and not np.allclose(points[-1], shore, rtol=0, atol=1e-9):
                points = np.vstack([points, shore])
                width = np.append(width, width[-1])
                flow = np.append(flow, flow[-1])
                if len(cells) == len(points) - 1:
                    cells = np.append(cells, cells[-1])
        paths.append(RiverPath(points, width, cells, flow, int(river.id)))
    return paths


def water_coverage(island, options) -> tuple[np.ndarray, np.ndarray]:
    """River and lake coverage at texture size, computed once per export.

    Returns
    -------
    rivers : (size, size) uint8, 0..255, how much of each pixel a river covers
    lakes : (size, size) bool, pixels whose cell is a lake cell
    """
    return shared(island, "water", _coverage, options, (TextureOptions, UnitsOptions))


def _coverage(island, options) -> tuple[np.ndarray, np.ndarray]:
    texture = options.spec(TextureOptions)
    size = texture.texture_size
    cells = texture_cells(island, texture)
    lake = island.cell_data["lake"] if "lake" in island.cell_data else None
    lakes = (lake[cells] >= 0) if lake is not None else np.zeros((size, size), dtype=bool)
    lakes.flags.writeable = False
    return river_coverage(island, options), lakes


def river_coverage(island, options) -> np.ndarray:
    """How much of each texture pixel a river covers, computed once per export: (size, size) uint8,
    0..255, read-only. It needs no cell raster, so the png format draws it while the raster is made."""
    return shared(island, "river_coverage", _rivers, options, (TextureOptions, UnitsOptions))


def _rivers(island, options) -> np.ndarray:
    units = options.spec(UnitsOptions)
    rivers = _river_strokes(river_paths(island), options.spec(TextureOptions).texture_size,
                            float(island.canvas_size), units.meters_per_unit)
    rivers.flags.writeable = False
    return rivers


def _river_strokes(rivers, size: int, canvas: float, meters_per_unit: float) -> np.ndarray:
    if not rivers:
        return np.zeros((size, size), dtype=np.uint8)
    from PIL import Image, ImageDraw

    # Draw only the part of the canvas the rivers span (whole texture pixels), SUPERSAMPLE times
    # finer, and average it down with Pillow's box reduction.
    px = size / canvas
    allpts = np.concatenate([np.asarray(r.points, dtype=np.float64) for r in rivers])
    reach = max(float(np.max(r.width)) for r in rivers) / meters_per_unit * px + 2.0
    lo = np.clip(np.floor(allpts.min(axis=0) * px - reach), 0, size).astype(int)
    hi = np.clip(np.ceil(allpts.max(axis=0) * px + reach), 0, size).astype(int)
    coverage = np.zeros((size, size), dtype=np.uint8)
    if np.any(hi <= lo):
        return coverage
    w, h = (hi - lo) * SUPERSAMPLE
    scale = px * SUPERSAMPLE  # fine pixels per canvas unit
    image = Image.new("L", (int(w), int(h)), 0)
    # ImageDraw's ellipse() and line() parse their colour on every call, half the drawing time
    # for the ten thousand strokes of an island; their own core calls, with the ink parsed once,
    # draw the same pixels (ellipse(fill=255) is draw_ellipse(xy, ink, 1), line() draw_lines).
    core = ImageDraw.Draw(image).draw
    ink = core.draw_ink(255)
    origin = lo * SUPERSAMPLE
    for river in rivers:
        # Pixel centres sit at (k + 0.5) / size of the canvas, so canvas x maps to x * scale - 0.5.
        points = np.asarray(river.points, dtype=np.float64) * scale - 0.5 - origin
        at_points = np.maximum(np.asarray(river.width, dtype=np.float64) / meters_per_unit * scale, SUPERSAMPLE)
        # Round caps at every point, so consecutive strokes meet without notches (and a one-point
        # river is a dot); segments take the mean width of their ends; at least one texture pixel.
        radius = 0.5 * np.maximum(1, np.round(at_points)).astype(np.int64)
        for x0, y0, x1, y1 in np.column_stack([points - radius[:, None], points + radius[:, None]]).tolist():
            core.draw_ellipse((x0, y0, x1, y1), ink, 1)
        widths = np.maximum(1, np.round(0.5 * (at_points[:-1] + at_points[1:]))).astype(np.int64)
        for x0, y0, x1, y1, wd in zip(*points[:-1].T.tolist(), *points[1:].T.tolist(), widths.tolist()):
            core.draw_lines(((x0, y0), (x1, y1)), ink, wd)
    coverage[lo[1]:hi[1], lo[0]:hi[0]] = np.asarray(image.reduce(SUPERSAMPLE), dtype=np.uint8)
    return coverage


def lake_colors(island, colors: np.ndarray, options) -> np.ndarray:
    """``colors`` ((n, 3) uint8 per cell) with lake cells in :data:`LAKE_COLOR` (unless
    ``options.rivers`` is off): a new array, or ``colors`` itself when there is no lake to paint."""
    from islandkit.biomes import hex_to_rgb

    if not options.spec(WaterOptions).rivers or "lake" not in island.cell_data:
        return colors
    lake = np.asarray(island.cell_data["lake"]) >= 0
    if not lake.any():
        return colors
    out = colors.copy()
    out[lake] = hex_to_rgb(LAKE_COLOR)
    return out


def paint_water(rgb: np.ndarray, island, options, *, lakes: bool = True) -> np.ndarray:
    """The texture with lakes filled in :data:`LAKE_COLOR` (unless ``lakes`` is False: a blended
    texture has them among its cell colours, :func:`lake_colors`) and rivers blended in
    :data:`RIVER_COLOR` by their coverage (unless ``options.rivers`` is off): (size, size, 3)
    uint8, a new array, or ``rgb`` itself when nothing is painted (so callers can tell)."""
    from islandkit.biomes import hex_to_rgb

    if not options.spec(WaterOptions).rivers:
        return rgb
    rivers, lake_px = water_coverage(island, options)
    if not lakes:
        lake_px = np.zeros_like(lake_px)
    if not lake_px.any() and not rivers.any():
        return rgb
    out = rgb.copy()
    out[lake_px] = hex_to_rgb(LAKE_COLOR)
    wet = np.nonzero(rivers)  # blend only where a river is: a few per cent of the pixels
    alpha = rivers[wet].astype(np.uint32)[:, None]
    river = np.array(hex_to_rgb(RIVER_COLOR), dtype=np.uint32)
    out[wet] = ((out[wet].astype(np.uint32) * (255 - alpha) + river * alpha + 127) // 255).astype(np.uint8)
    return out
