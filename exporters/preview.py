"""The ``preview`` format: ``NAME.preview.png``, a shaded map of the island a person reads at a glance.

What the map shows, from the bottom up (every layer is computed on the preview's own pixel grid,
pixel (0, 0) = canvas (0, 0), x right, y down, as the biome texture):

- the surface of the heightmap (:mod:`exporters.heightmap`: metres linear across the Delaunay
  triangles of the sites and their mirror images), sampled at every pixel centre;
- biome colours linear across the same triangles (mapgen4's look: each site carries its cell's
  colour, so colours run smoothly over cell borders instead of stopping at a polygon edge). Sea
  cells next to land carry the mean colour of their land neighbours for this, so the land does
  not fade into ocean blue before the coast;
- a hillshade of that surface (:func:`hillshade`, Lambertian, light from ``preview_light_azimuth``
  clockwise from north, default 315: the north-west, ``preview_light_altitude`` above the horizon),
  multiplying the land colours; flat land keeps its colour, slopes facing the light get brighter;
- the sea by depth: :data:`exporters.texture.SHALLOW_COLOR` at the coast to the ocean colour at a
  third of the deepest depth (a shallow-water tint);
- the coastline where the surface crosses 0 m, and lake shores where the cells' lake indicator,
  linear across the triangles, crosses one half: both anti-aliased by their signed distance in
  pixels (value over gradient), so they are smooth curves, not Voronoi edges;
- rivers (:func:`exporters.water.river_paths`) as tapered strokes, each segment a trapezoid from
  its upstream to its downstream width (at least one pixel wide), drawn with Pillow on a canvas
  :data:`SUPERSAMPLE` times finer and averaged down (anti-aliased);
- optional contour lines every ``preview_contours`` metres on land (off by default: the
  hillshade already shows the relief, and one interval does not suit islands from 50 m to 2 km);
- a scale bar in metres (bottom left) and a legend of the biomes present (top right), in Pillow's
  bundled default font, unless ``--no-preview-labels`` or the map is under :data:`LABEL_MIN_SIZE`.

The tEXt chunks record the provenance, the light, and where the scale bar and the legend's
swatches are (``islandkit:scale_bar``, ``islandkit:legend``, JSON), so a reader (or a test) can
find them. The bytes are deterministic: no timestamp, and Pillow's drawing and zlib are.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter

from islandkit import provenance
from islandkit.biomes import hex_to_rgb
from islandkit.formats import Format
from islandkit.options import OptionSpec, option

from . import pngfile
from .heightmap import surface_triangulation
from .heights import HeightOptions, UnitsOptions
from .texture import SHALLOW_COLOR, PaletteOptions, cell_colors, png_bytes
from .water import LAKE_COLOR, RIVER_COLOR, river_paths

__all__ = ["PreviewOptions", "write", "render_preview", "preview_png", "hillshade", "scale_bar_metres",
           "legend_biomes", "FORMAT", "LABEL_MIN_SIZE", "SUPERSAMPLE"]

#: Maps smaller than this (batch thumbnails) get no scale bar and no legend: the text would not be legible.
LABEL_MIN_SIZE = 256
#: Rivers are drawn this many times finer than the map, then averaged down.
SUPERSAMPLE = 3
#: The narrowest river line on a map of 1024 px or more, in map pixels (a thinner one would fade
#: to a faint tint); smaller maps scale it down with their size (to a quarter at most).
MIN_RIVER_PX = 1.25
#: Colours of the coastline, lake shores and contour lines (sRGB).
COAST_COLOR = (40, 52, 60)
SHORE_COLOR = (30, 70, 110)
CONTOUR_COLOR = (60, 45, 30)
#: How much of the hillshade's departure from flat ground the colours take.
SHADE_STRENGTH = 0.6
#: The deep sea's colour (the ocean biome's).
OCEAN_COLOR = (43, 95, 138)


@dataclass(frozen=True)
class PreviewOptions(OptionSpec):
    """The shaded map preview (``NAME.preview.png``)."""

    preview_size: int = option(1024, "side of NAME.preview.png in pixels", low=16, high=8192, metavar="PX")
    preview_light_azimuth: float = option(315.0, "preview: direction the light comes from, degrees clockwise "
                                          "from north (315: north-west)", low=0.0, high=360.0, unit="deg",
                                          metavar="DEG")
    preview_light_altitude: float = option(45.0, "preview: height of the light above the horizon",
                                           low=0.0, high=90.0, low_open=True, unit="deg", metavar="DEG")
    preview_contours: float = option(0.0, "preview: a contour line every this many metres on land; 0: none",
                                     low=0.0, high=1e6, unit="m", metavar="M")
    preview_labels: bool = option(True, "leave the scale bar and the biome legend off the preview",
                                  flag="--no-preview-labels")


def hillshade(height: np.ndarray, metres_per_pixel: float, azimuth: float = 315.0,
              altitude: float = 45.0) -> np.ndarray:
    """Lambertian shading of a height grid under a distant light, relative to flat ground.

    Parameters
    ----------
    height : (h, w) float64, metres; row = y (south, down), column = x (east, right)
    metres_per_pixel : ground distance between neighbouring pixels
    azimuth : degrees clockwise from north the light comes from (315: north-west)
    altitude : degrees above the horizon

    Returns
    -------
    shade : (h, w) float64, ``cos(angle between normal and light) / sin(altitude)``: 1 on flat
        ground, above 1 on slopes facing the light, 0 where the light grazes or is behind
    """
    gy, gx = np.gradient(np.asarray(height, dtype=np.float64), metres_per_pixel)
    az, alt = math.radians(azimuth), math.radians(altitude)
    # Light and normal in (east, north, up); north is -row, so dh/dnorth = -gy.
    lx, ly, lz = math.sin(az) * math.cos(alt), math.cos(az) * math.cos(alt), math.sin(alt)
    dot = (-gx * lx + gy * ly + lz) / np.sqrt(gx * gx + gy * gy + 1.0)
    return np.maximum(dot, 0.0) / lz


def scale_bar_metres(width_m: float) -> float:
    """The scale bar's length: the largest 1, 2 or 5 x 10^k metres not over a fifth of ``width_m``."""
    target = width_m / 5.0
    k = math.floor(math.log10(target))
    for step in (5.0, 2.0, 1.0):
        if step * 10.0**k <= target:
            return step * 10.0**k
    return 10.0**k


def legend_biomes(island) -> list[int]:
    """The ids of the biomes some cell of the island has, ascending: what the legend lists."""
    counts = np.bincount(np.asarray(island.biome, dtype=np.int64), minlength=len(island.biome_names))
    return np.flatnonzero(counts).tolist()


def _edge_alpha(field: np.ndarray, level: float, gradient: np.ndarray) -> np.ndarray:
    """How much of each pixel lies on the ``field > level`` side: the signed distance in pixels
    (value over gradient length) clipped to [-0.5, 0.5], plus a half."""
    return np.clip(0.5 + (field - level) / np.maximum(gradient, 1e-12), 0.0, 1.0)


def _line_alpha(field: np.ndarray, level, gradient: np.ndarray, width: float) -> np.ndarray:
    """Coverage of a ``width``-pixel line along ``field == level`` (anti-aliased by distance)."""
    distance = np.abs(field - level) / np.maximum(gradient, 1e-12)
    return np.clip(0.5 * width + 0.5 - distance, 0.0, 1.0)


def _soften(field: np.ndarray, sigma: float) -> np.ndarray:
    """``field`` (h, w) smoothed by a Gaussian of ``sigma`` pixels: (h, w) float64.

    A blur of several pixels loses nothing at half resolution: for sigma of 2 px or more (and an
    even side) the field is averaged over 2 x 2 blocks, blurred by sigma / 2 and interpolated back
    linearly (:func:`_upsample2`), a quarter of the work."""
    f = np.asarray(field, dtype=np.float32)
    h, w = f.shape
    if sigma < 2.0 or h % 2 or w % 2:
        return gaussian_filter(f, sigma=sigma, mode="nearest", truncate=2.5).astype(np.float64)
    small = f.reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
    small = gaussian_filter(small, sigma=sigma / 2.0, mode="nearest", truncate=2.5)
    return _upsample2(_upsample2(small, 0), 1).astype(np.float64)


def _upsample2(a: np.ndarray, axis: int) -> np.ndarray:
    """``a`` at twice the resolution along ``axis``, linear between pixel centres (edges held), as
    ``scipy.ndimage.zoom(a, 2, order=1, mode="nearest", grid_mode=True)`` but a third of its time:
    fine pixel 2i sits a quarter of a coarse pixel before coarse pixel i's centre, 2i + 1 a
    quarter after it, so they are 3/4 of pixel i and 1/4 of its neighbour on that side."""
    a = np.moveaxis(a, axis, 0)
    before = np.concatenate([a[:1], a[:-1]])
    after = np.concatenate([a[1:], a[-1:]])
    out = np.empty((2 * a.shape[0], *a.shape[1:]), dtype=a.dtype)
    out[0::2] = 0.75 * a + 0.25 * before
    out[1::2] = 0.75 * a + 0.25 * after
    return np.moveaxis(out, 0, axis)


def _grad_px(field: np.ndarray) -> np.ndarray:
    gy, gx = np.gradient(field)
    return np.hypot(gx, gy)


def _mix(rgb: np.ndarray, colour, alpha: np.ndarray) -> None:
    """``rgb`` (h, w, 3) float64 blended in place towards ``colour`` by ``alpha`` (h, w)."""
    at = np.nonzero(alpha > 0.0)  # lines, rivers and lakes cover a few per cent of the map
    a = alpha[at][:, None]
    rgb[at] += (np.asarray(colour, dtype=np.float64) - rgb[at]) * a


def _land_colours(island, show_freshwater: bool) -> np.ndarray:
    """(n, 3) float64: every cell's colour; sea and lake cells next to dry land take the mean of
    those neighbours' colours (the water is painted over them; their own blue would bleed onto
    the shore across the triangles)."""
    colours = cell_colors(island, show_freshwater).astype(np.float64)
    land = np.asarray(island.is_land, dtype=bool)
    if "lake" in island.cell_data:
        land = land & (np.asarray(island.cell_data["lake"]) < 0)
    offsets, nbrs = np.asarray(island.neighbor_offsets), np.asarray(island.neighbor_cells)
    owner = np.repeat(np.arange(island.n_cells), np.diff(offsets))
    keep = (nbrs >= 0) & ~land[owner]
    keep[keep] &= land[nbrs[keep]]
    count = np.bincount(owner[keep], minlength=island.n_cells)
    out = colours.copy()
    near = count > 0
    for c in range(3):
        total = np.bincount(owner[keep], weights=colours[nbrs[keep], c], minlength=island.n_cells)
        out[near, c] = total[near] / count[near]
    return out


def _river_coverage(island, size: int, metres_per_px: float, canvas: float) -> np.ndarray:
    """(size, size) float64 in [0, 1]: how much of each pixel the rivers cover (tapered strokes)."""
    from PIL import Image, ImageDraw

    rivers = river_paths(island)
    if not rivers:
        return np.zeros((size, size))
    fine = size * SUPERSAMPLE
    scale = fine / canvas  # fine pixels per canvas unit
    mpu = metres_per_px * size / canvas  # metres per canvas unit
    # Only the map pixels the rivers span are drawn (whole map pixels, so the reduction lines up).
    allpts = np.concatenate([np.asarray(r.points, dtype=np.float64) for r in rivers]) * (size / canvas)
    reach = max(float(np.max(r.width)) for r in rivers) / mpu * (size / canvas) + 3.0
    lo = np.clip(np.floor(allpts.min(axis=0) - reach), 0, size).astype(int)
    hi = np.clip(np.ceil(allpts.max(axis=0) + reach), 0, size).astype(int)
    coverage = np.zeros((size, size))
    if np.any(hi <= lo):
        return coverage
    origin = lo * SUPERSAMPLE
    # MIN_RIVER_PX on maps of 1024 px and more; thinner (fainter, once anti-aliased) on smaller
    # ones, where a whole-pixel line for every stream would paint a thumbnail blue.
    narrowest = MIN_RIVER_PX * min(1.0, max(size / 1024.0, 0.25))
    w, h = (hi - lo) * SUPERSAMPLE
    image = Image.new("L", (int(w), int(h)), 0)
    draw = ImageDraw.Draw(image)
    for river in rivers:
        pts = np.asarray(river.points, dtype=np.float64) * scale - 0.5 - origin
        # Half-width in fine pixels; at least the narrowest line, so every river shows.
        half = np.maximum(0.5 * np.asarray(river.width, dtype=np.float64) / mpu * scale, 0.5 * narrowest * SUPERSAMPLE)
        if len(pts) < 2:
            (x, y), r = pts[0].tolist(), float(half[0])
            draw.ellipse([x - r, y - r, x + r, y + r], fill=255)
            continue
        # Each segment at the mean width of its ends, in whole fine pixels (steps of a third of a
        # map pixel): a run of segments of one width is one polyline with round joints, and runs
        # meet at round caps, so a tapered river costs a few Pillow calls, not two per point.
        width = np.maximum(np.rint(half[:-1] + half[1:]), 1).astype(int)
        cuts = np.concatenate([[0], np.flatnonzero(np.diff(width)) + 1, [len(width)]])
        for first, last in zip(cuts[:-1].tolist(), cuts[1:].tolist()):
            w = int(width[first])
            run = [tuple(p) for p in pts[first:last + 1].tolist()]
            draw.line(run, fill=255, width=w, joint="curve")
            r = 0.5 * w
            for x, y in (run[0], run[-1]):
                draw.ellipse([x - r, y - r, x + r, y + r], fill=255)
    coverage[lo[1]:hi[1], lo[0]:hi[0]] = np.asarray(image.reduce(SUPERSAMPLE), dtype=np.float64) / 255.0
    return coverage


def render_preview(island, options) -> tuple[np.ndarray, dict[str, str]]:
    """The preview map and its descriptive tEXt chunks.

    Returns
    -------
    rgb : (size, size, 3) uint8, size = ``options.preview_size``
    text : dict of str, the chunks beyond the provenance (light, scale bar, legend)
    """
    spec = options.spec(PreviewOptions)
    size = spec.preview_size
    canvas = float(island.canvas_size)
    mpu = options.spec(UnitsOptions).meters_per_unit
    metres_per_px = canvas * mpu / size
    axis = (np.arange(size) + 0.5) * (canvas / size)
    surface = surface_triangulation(island, options)
    weights = surface.weights(axis, axis)
    height = weights.interpolate(surface.values)
    point_cell = surface.point_cell

    colours = _land_colours(island, options.spec(PaletteOptions).show_freshwater)
    rgb = np.stack([weights.interpolate(colours[point_cell, c]) for c in range(3)], axis=-1)
    # The surface is flat on every triangle: shading it as is shows the triangles. A Gaussian of a
    # third of the cell spacing rounds the facets off (mapgen4 smooths its normals for the same reason).
    spacing_px = size / math.sqrt(max(island.n_cells, 1))
    soften = max(spacing_px / 3.0, 0.5)
    smooth = _soften(height, soften)
    shade = hillshade(smooth, metres_per_px, spec.preview_light_azimuth, spec.preview_light_altitude)
    # Half strength, clipped: steep slopes away from the light stay readable instead of going black.
    rgb *= np.clip(1.0 + SHADE_STRENGTH * (shade - 1.0), 0.35, 1.4)[..., None]

    # The sea: shallow tint at the coast to the ocean's colour at a third of the deepest depth.
    deepest = max(-float(surface.values.min()), 1e-9)
    depth = np.clip(-height / (deepest / 3.0), 0.0, 1.0) ** 0.75
    sea = (np.asarray(SHALLOW_COLOR, dtype=np.float64) * (1.0 - depth[..., None])
           + np.asarray(OCEAN_COLOR, dtype=np.float64) * depth[..., None])
    # The coast is where the cells' land indicator, linear across the triangles, crosses one half:
    # the island's own land and sea (river beds carved below 0 m stay land), as a smooth curve.
    # Smoothed like the shading, so the coast is a curve rather than a polyline along the triangles.
    land_field = _soften(weights.interpolate(np.asarray(island.is_land, dtype=np.float64)[point_cell]), soften)
    land_grad = _grad_px(land_field)
    land = _edge_alpha(land_field, 0.5, land_grad)
    rgb = sea + (rgb - sea) * land[..., None]

    line = max(1.0, size / 700.0)  # line width in pixels
    if spec.preview_contours > 0:
        step = spec.preview_contours
        height_grad = _grad_px(height)
        nearest = np.rint(height / step) * step
        on = nearest > 0
        _mix(rgb, CONTOUR_COLOR, 0.45 * on * _line_alpha(height, nearest, height_grad, 0.7 * line))
    if "lake" in island.cell_data:
        lake = (np.asarray(island.cell_data["lake"]) >= 0).astype(np.float64)
        if lake.any():
            field = _soften(weights.interpolate(lake[point_cell]), soften)
            grad = _grad_px(field)
            _mix(rgb, hex_to_rgb(LAKE_COLOR), _edge_alpha(field, 0.5, grad))
            _mix(rgb, SHORE_COLOR, 0.8 * _line_alpha(field, 0.5, grad, line))
    rivers = _river_coverage(island, size, metres_per_px, canvas)
    _mix(rgb, hex_to_rgb(RIVER_COLOR), rivers * land)
    _mix(rgb, COAST_COLOR, 0.85 * _line_alpha(land_field, 0.5, land_grad, line))
    out = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)

    text = {"islandkit:image": "shaded map preview; pixel (0, 0) = canvas (0, 0), x right, y down",
            "islandkit:light": f"azimuth {spec.preview_light_azimuth:g} deg, altitude {spec.preview_light_altitude:g} deg",
            "islandkit:metres_per_pixel": repr(metres_per_px)}
    if spec.preview_contours > 0:
        text["islandkit:contours_m"] = f"{spec.preview_contours:g}"
    if spec.preview_labels and size >= LABEL_MIN_SIZE:
        out, labels = _draw_labels(island, out, metres_per_px)
        text.update(labels)
    return out, text


def _font(px: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=px)  # Pillow's bundled font (FreeType), at any size
    except TypeError:  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def _draw_labels(island, rgb: np.ndarray, metres_per_px: float) -> tuple[np.ndarray, dict[str, str]]:
    """The scale bar (bottom left) and the legend (top right) drawn on ``rgb``; their chunks."""
    from PIL import Image, ImageDraw

    size = rgb.shape[0]
    image = Image.fromarray(rgb)
    draw = ImageDraw.Draw(image)
    unit = size / 1024.0
    font = _font(max(9, round(14 * unit)))
    pad = max(4, round(8 * unit))

    # Scale bar: a black bar of exactly round(metres / metres_per_px) pixels on a white box.
    metres = scale_bar_metres(size * metres_per_px)
    length = int(round(metres / metres_per_px))
    label = f"{metres:g} m"
    bar_h = max(3, round(5 * unit))
    text_w = draw.textlength(label, font=font)
    x0, y1 = pad * 2, size - pad * 2
    y0 = y1 - bar_h
    box = [x0 - pad, y0 - pad - font.size - pad // 2, x0 + max(length, text_w) + pad, y1 + pad]
    draw.rectangle(box, fill=(255, 255, 255))
    draw.rectangle([x0, y0, x0 + length - 1, y1 - 1], fill=(0, 0, 0))
    draw.text((x0, y0 - pad // 2 - font.size), label, fill=(0, 0, 0), font=font)
    bar = {"metres": metres, "pixels": length, "x0": x0, "x1": x0 + length, "y0": y0, "y1": y1,
           "metres_per_pixel": metres_per_px}

    # Legend: one row per biome present, a swatch in its colour and its name.
    ids = legend_biomes(island)
    names = [island.biome_names[i] for i in ids]
    colours = [island.biome_colors[i] for i in ids]
    row = font.size + max(3, round(5 * unit))
    swatch = font.size
    width = swatch + pad + max((draw.textlength(n, font=font) for n in names), default=0)
    lx1 = size - pad * 2
    lx0 = int(lx1 - width - 2 * pad)
    ly0 = pad * 2
    draw.rectangle([lx0, ly0, lx1, ly0 + 2 * pad + row * len(names) - (row - swatch)], fill=(255, 255, 255))
    entries = []
    for k, (name, colour) in enumerate(zip(names, colours)):
        sx, sy = lx0 + pad, ly0 + pad + k * row
        draw.rectangle([sx, sy, sx + swatch - 1, sy + swatch - 1], fill=hex_to_rgb(colour), outline=(0, 0, 0))
        draw.text((sx + swatch + pad, sy), name, fill=(0, 0, 0), font=font)
        entries.append({"biome": name, "color": colour, "swatch": [sx, sy, sx + swatch, sy + swatch]})
    text = {"islandkit:scale_bar": json.dumps(bar, sort_keys=True),
            "islandkit:legend": json.dumps(entries, sort_keys=True)}
    return np.asarray(image), text


def preview_png(island, options) -> bytes:
    """``NAME.preview.png``'s bytes: :func:`render_preview` with the provenance chunks."""
    rgb, text = render_preview(island, options)
    # zlib level 1: a fifth of level 6's time on a 1024 px map (0.06 s against 0.33 s), files a third larger.
    return png_bytes(rgb, {**provenance.text_chunks(island), **text}, level=1, strategy=pngfile.DEFAULT)


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.preview.png`` into ``folder``; return its path."""
    path = Path(folder) / f"{name}.preview.png"
    path.write_bytes(preview_png(island, options))
    return [path.resolve()]


FORMAT = Format(
    "preview", (".preview.png",),
    "shaded map preview: smooth biome colours, hillshade, rivers, lakes, coast, scale bar and legend", write,
    options=(PreviewOptions, HeightOptions, UnitsOptions, PaletteOptions),
    uses=(),  # it shares no product with the other formats
    order=15,
)
