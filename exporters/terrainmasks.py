"""The ``masks`` format: terrain and water masks at heightmap size (flow, wetness, slope, erosion, deposition, river distance, lake).

Files, for ``name`` (``heightmap_format`` png16 or r16: 16-bit grayscale PNG; exr: one FLOAT
channel ``Y``; exr16: one HALF channel; png16 and exr together write both):

- ``NAME.mask.<mask>.png`` / ``.exr`` for each mask of :data:`MASKS`;
- ``NAME.masks.json``: the sidecar, for every mask its unit, range and how a 16-bit value decodes
  (``value * scale + offset``), the files of every tile, and the pixel grid.

Every mask has the heightmap's grid (:mod:`exporters.heightmap`): ``heightmap_size`` square, pixel
(row i, column j) samples canvas ``(j * S / (N - 1), i * S / (N - 1))``, corner pixels on the
canvas corners, so mask pixel (i, j) is heightmap pixel (i, j). Per-cell quantities are
interpolated linearly over the heightmap's own triangles (the sites and their mirror images,
:func:`exporters.heightmap.surface_triangulation`): a mask equals its cell's value at every cell
site and is linear in between, so a river (a chain of neighbouring cells, each joined to the next
by a Delaunay edge) is a continuous line in ``flow``. The quantities, per cell unless said:

- ``flow``: log10 of the drainage area in m², the area of the cell and of every cell draining into
  it along ``downslope`` (the region list's attributes; ``flow`` there weights the same area by
  rainfall). Sea cells hold their own area plus what the land drains into them.
- ``wetness``: the topographic wetness index ``ln(a / tan b)`` (Beven & Kirkby 1979), ``a`` the
  specific catchment area (drainage area over the cell's width ``sqrt(area)``, m), ``tan b`` the
  slope to the ``downslope`` cell on the heightmap's surface (``carved_elevation`` in metres over
  the distance between the sites), at least :data:`MIN_TAN_SLOPE`; cells without a downslope
  (the sea, land draining off the map) take that least slope (wet).
- ``slope``: degrees, of the heightmap surface itself at every pixel (central differences of the
  heightmap's metres over its pixel spacing, one-sided on the border): a plane of angle ``t``
  gives ``t`` everywhere away from the canvas border (where the mirrored sites flatten the surface).
- ``erosion``: metres of rock the terrain model removed from the cell: the river bed the
  hydrology stage carved (``elevation - carved_elevation`` on river cells) plus, with
  ``erosion_passes > 0``, the depth the erosion stage's incision and talus took off (the island's
  ``erosion_depth`` product). The landscape model (``landscape = "uplift"``) is a steady state in
  which erosion balances uplift everywhere, which leaves no depth to record, so it adds nothing.
- ``deposition``: metres of sediment laid on the cell: the small closed depressions the hydrology
  stage fills (``carved_elevation - elevation`` outside lakes, with ``monotone_beds``). Lakes are
  water, not sediment: they are in ``lake``.
- ``river_distance``: metres from the pixel to the nearest river centre line (the rivers'
  polylines carried on to the shore, :func:`exporters.water.river_paths`), by a Euclidean distance
  transform from the heightmap pixels those lines pass through (within 0.71 pixel of the exact
  distance); with no rivers, every pixel holds the canvas diagonal.
- ``lake``: 1 at the sites of lake cells, 0 at dry ones, linear between (0.5 lies about on the
  shore): a soft lake mask.

16-bit encoding: ``slope`` maps 0..90 degrees and ``lake`` 0..1 onto 0..65535 on every island;
the others map the island's own range (``erosion`` and ``deposition`` from 0) and the sidecar and
each PNG's tEXt chunks (``islandkit:offset``, ``islandkit:scale``, ``islandkit:unit``) give it:
``quantity = value * scale + offset``. The EXR files hold the quantities themselves.

With ``tiles`` K > 1 every tile (column i, row j) also gets ``NAME_x{i}_y{j}.mask.<mask>.png``
(and ``.exr``), cut like the heightmap's tiles ((N - 1) / K + 1 square, neighbours sharing their
border row and column, so tiles meet without a seam) and encoded with the untiled mapping.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from islandkit import provenance
from islandkit.formats import ExportOptionError, Format
from islandkit.progress import report
from islandkit.publish import check_name
from islandkit.threads import island_executor

from . import heightfiles
from .heightmap import HeightmapOptions, exr_kind, heightmap_axis, heightmap_formats, surface_elevation, surface_triangulation
from .heights import HeightOptions, UnitsOptions, elevation_to_metres
from .tiles import TileOptions, check_heightmap_tiles, heightmap_ranges, tile_indices, tile_suffix

__all__ = ["MASKS", "MaskInfo", "MIN_TAN_SLOPE", "cell_drainage_area", "cell_wetness", "cell_erosion",
           "cell_deposition", "slope_degrees", "mask_grids", "mask_grid", "mask_mapping", "encode16", "write", "FORMAT"]

#: The least ``tan(slope)`` the wetness index divides by (0.057 degrees): flats and lakes are
#: wet, not infinitely so.
MIN_TAN_SLOPE = 1e-3
_MAX = 65535


@dataclass(frozen=True)
class MaskInfo:
    """One mask: its name (the file's ``.mask.<name>``), unit, description and fixed 16-bit range
    (None: the island's own range, from ``low`` when that is given)."""

    name: str
    unit: str
    description: str
    fixed: tuple[float, float] | None = None
    low: float | None = None


#: The masks, in file order.
MASKS = (
    MaskInfo("flow", "log10 m2", "log10 of the drainage area (the cell and everything upstream along downslope), m2"),
    MaskInfo("wetness", "", "topographic wetness index ln(a / tan slope), a = drainage area / sqrt(cell area) in m"),
    MaskInfo("slope", "deg", "slope of the heightmap surface", fixed=(0.0, 90.0)),
    MaskInfo("erosion", "m", "depth of rock removed: carved river beds plus the erosion stage's incision and talus",
             low=0.0),
    MaskInfo("deposition", "m", "depth of sediment laid: the small closed depressions filled outside lakes", low=0.0),
    MaskInfo("river_distance", "m", "distance to the nearest river centre line", low=0.0),
    MaskInfo("lake", "", "1 at lake cells' sites, 0 at dry cells', linear between (0.5 about the shore)",
             fixed=(0.0, 1.0)),
)
_BY_NAME = {m.name: m for m in MASKS}


# -- per-cell quantities ---------------------------------------------------------------------------

def _receivers(island) -> np.ndarray:
    """(n,) int64: each cell's ``downslope`` cell, itself where it has none (or no hydrology)."""
    n = island.n_cells
    if "downslope" not in island.cell_data:
        return np.arange(n, dtype=np.int64)
    down = np.asarray(island.downslope, dtype=np.int64)
    return np.where(down >= 0, down, np.arange(n))


def cell_drainage_area(island, meters_per_unit: float = 1.0) -> np.ndarray:
    """The drainage area of every cell, m²: its own area plus that of every cell upstream of it
    along ``downslope`` ((n,) float64; its own area alone on an island without hydrology)."""
    from islandkit.streampower import accumulate, stack

    rec = _receivers(island)
    area = np.asarray(island.area, dtype=np.float64) * meters_per_unit ** 2
    return accumulate(area, rec, stack(rec))


def _surface_metres(island, heights) -> np.ndarray:
    return elevation_to_metres(surface_elevation(island), heights)


def cell_wetness(island, heights, meters_per_unit: float = 1.0) -> np.ndarray:
    """The topographic wetness index ``ln(a / tan b)`` of every cell ((n,) float64): ``a`` the
    drainage area over ``sqrt(area)`` (m), ``tan b`` the drop to the ``downslope`` cell on the
    heightmap surface over the distance between the sites, at least :data:`MIN_TAN_SLOPE`."""
    rec = _receivers(island)
    area = np.asarray(island.area, dtype=np.float64) * meters_per_unit ** 2
    a = cell_drainage_area(island, meters_per_unit) / np.sqrt(area)
    h = _surface_metres(island, heights)
    sites = np.asarray(island.sites, dtype=np.float64)
    run = np.hypot(*(sites - sites[rec]).T) * meters_per_unit
    has = rec != np.arange(len(rec))
    tan = np.full(len(rec), MIN_TAN_SLOPE)
    tan[has] = np.maximum((h[has] - h[rec[has]]) / run[has], MIN_TAN_SLOPE)
    return np.log(a / tan)


def _carving(island, heights) -> np.ndarray:
    """(n,) float64, m: the heightmap surface minus the model's elevation, 0 in lakes and at sea."""
    if "carved_elevation" not in island.cell_data:
        return np.zeros(island.n_cells)
    change = _surface_metres(island, heights) - elevation_to_metres(island.elevation, heights)
    dry = np.asarray(island.is_land, dtype=bool) & (np.asarray(island.lake) < 0)
    return np.where(dry, change, 0.0)


def cell_erosion(island, heights) -> np.ndarray:
    """Metres of rock removed from every cell ((n,) float64, >= 0): the carved river bed, plus the
    erosion stage's depth (its ``erosion_depth`` product, elevation units on land) when it ran."""
    out = np.maximum(-_carving(island, heights), 0.0)
    passes = island.products.get("erosion_depth")
    if passes is not None:
        out = out + np.maximum(np.asarray(passes, dtype=np.float64), 0.0) * heights.height_scale
    return out


def cell_deposition(island, heights) -> np.ndarray:
    """Metres of sediment laid on every cell ((n,) float64, >= 0): the filled small depressions."""
    return np.maximum(_carving(island, heights), 0.0)


# -- grids -----------------------------------------------------------------------------------------

def slope_degrees(metres: np.ndarray, spacing: float) -> np.ndarray:
    """Slope of a height grid in degrees ((h, w) float64), by central differences (one-sided on
    the border) over ``spacing`` metres between pixels: ``atan(|grad h|)``."""
    dy, dx = np.gradient(np.asarray(metres, dtype=np.float64), spacing)
    return np.degrees(np.arctan(np.hypot(dx, dy)))



def mask_grids(island, options) -> dict[str, np.ndarray]:
    """Every mask of :data:`MASKS` at heightmap size, in its own unit: ``{name: (N, N) float64}``
    (reads :class:`~exporters.heightmap.HeightmapOptions`, :class:`~exporters.heights.HeightOptions`
    and :class:`~exporters.heights.UnitsOptions`). The format itself makes one grid at a time
    (:func:`mask_grid`), so an 8129-pixel export holds one of them, not seven."""
    grid = _MaskGrid(island, options)
    return {info.name: grid(info.name) for info in MASKS}


def mask_grid(island, options, name: str) -> np.ndarray:
    """One mask of :data:`MASKS` at heightmap size, in its own unit: (N, N) float64."""
    return _MaskGrid(island, options)(name)


class _MaskGrid:
    """The heightmap grid's triangle weights, computed once, and each mask on demand."""

    def __init__(self, island, options) -> None:
        self.island = island
        self.size = options.spec(HeightmapOptions).heightmap_size
        self.heights = options.spec(HeightOptions)
        self.mpu = options.spec(UnitsOptions).meters_per_unit
        canvas = float(island.canvas_size)
        self.axis = heightmap_axis(canvas, self.size)
        self.spacing = canvas * self.mpu / (self.size - 1)
        self.surface = surface_triangulation(island, options)
        self.weights = self.surface.weights(self.axis, self.axis)

    def linear(self, per_cell: np.ndarray) -> np.ndarray:
        """Per-cell values linear over the heightmap's triangles: (N, N) float64."""
        per_cell = np.asarray(per_cell, dtype=np.float64)
        grid = self.weights.interpolate(per_cell[self.surface.point_cell])
        # A linear interpolant stays within its data: the clip removes rounding only.
        return np.clip(grid, float(per_cell.min()), float(per_cell.max()), out=grid)

    def __call__(self, name: str) -> np.ndarray:
        island, heights, mpu = self.island, self.heights, self.mpu
        if name == "flow":
            return self.linear(np.log10(cell_drainage_area(island, mpu)))
        if name == "wetness":
            return self.linear(cell_wetness(island, heights, mpu))
        if name == "slope":
            return slope_degrees(self.weights.interpolate(self.surface.values), self.spacing)
        if name == "erosion":
            return self.linear(cell_erosion(island, heights))
        if name == "deposition":
            return self.linear(cell_deposition(island, heights))
        if name == "river_distance":
            return _river_distance(island, self.axis, self.spacing)
        if name == "lake":
            lake = island.cell_data.get("lake")
            return self.linear(np.zeros(island.n_cells) if lake is None else (np.asarray(lake) >= 0).astype(np.float64))
        raise KeyError(f"no mask {name!r}; the masks are {', '.join(m.name for m in MASKS)}")


def _river_distance(island, axis: np.ndarray, spacing: float) -> np.ndarray:
    """Metres from every heightmap pixel to the nearest pixel a river centre line passes through."""
    from scipy.ndimage import distance_transform_edt

    from .water import river_paths

    size = len(axis)
    canvas = float(axis[-1])
    on_river = np.zeros((size, size), dtype=bool)
    for path in river_paths(island):
        p = np.asarray(path.points, dtype=np.float64) * ((size - 1) / canvas)  # in pixels
        if len(p) == 1:
            dense = p
        else:
            # Points every quarter pixel along each segment: every pixel the line passes within
            # half a pixel of is marked.
            seg = np.diff(p, axis=0)
            steps = np.maximum(np.ceil(np.hypot(*seg.T) * 4.0).astype(np.int64), 1)
            start = np.repeat(np.arange(len(seg)), steps)
            t = (np.arange(start.size) - np.repeat(np.cumsum(steps) - steps, steps)) / steps[start]
            dense = np.vstack([p[start] + seg[start] * t[:, None], p[-1:]])
        ij = np.clip(np.rint(dense).astype(np.int64), 0, size - 1)
        on_river[ij[:, 1], ij[:, 0]] = True
    if not on_river.any():
        return np.full((size, size), math.hypot(size - 1, size - 1) * spacing)
    return distance_transform_edt(~on_river) * spacing


# -- encoding and files ----------------------------------------------------------------------------

def mask_mapping(info: MaskInfo, grid: np.ndarray) -> tuple[float, float]:
    """``(offset, scale)`` of a mask's 16-bit values: ``quantity = value * scale + offset``."""
    if info.fixed is not None:
        lo, hi = info.fixed
    else:
        lo = float(grid.min()) if info.low is None else info.low
        hi = max(float(grid.max()), lo)
    return lo, (hi - lo) / _MAX


def encode16(grid: np.ndarray, offset: float, scale: float) -> np.ndarray:
    """A mask's (h, w) quantities as uint16 under ``(offset, scale)`` (all 0 when scale is 0)."""
    if scale <= 0.0:
        return np.zeros(grid.shape, dtype=np.uint16)
    return np.clip(np.rint((np.asarray(grid, dtype=np.float64) - offset) / scale), 0, _MAX).astype(np.uint16)


def _kinds(options) -> tuple[bool, str | None]:
    """Whether the masks go as PNG, and the EXR kind (exr, exr16) or None."""
    kinds = heightmap_formats(options.heightmap_format)
    return ("png16" in kinds or "r16" in kinds), exr_kind(kinds)


def _suffixes(png: bool, exr: str | None) -> list[tuple[str, str]]:
    """``(mask name, file suffix)`` of every mask file."""
    out = []
    for info in MASKS:
        if png:
            out.append((info.name, f".mask.{info.name}.png"))
        if exr is not None:
            out.append((info.name, f".mask.{info.name}.exr"))
    return out


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write every mask file and ``NAME.masks.json`` into ``folder``; return their paths."""
    from .texture import png_bytes

    check_heightmap_tiles(options)
    folder = Path(folder)
    k = options.tiles
    png, exr = _kinds(options)
    files = _suffixes(png, exr)
    if k > 1:
        try:
            check_name(name, tuple(tile_suffix(k - 1, k - 1) + s for _, s in files))
        except ValueError as exc:
            raise ExportOptionError(f"tiles = {k}: {exc}") from None
    grid_of = _MaskGrid(island, options)
    size = options.heightmap_size
    base = provenance.text_chunks(island)
    ranges = heightmap_ranges(size, k) if k > 1 else [(0, size)]
    cuts = [(None, (0, size), (0, size))] + ([((i, j), ranges[j], ranges[i]) for i, j in tile_indices(k)]
                                             if k > 1 else [])
    paths: list[Path] = []
    mappings, stats = {}, {}
    # zlib and OpenEXR's compression run outside the GIL: the files of one mask encode on two threads.
    with island_executor(max_workers=2) as pool:
        for step, info in enumerate(MASKS):
            grid = grid_of(info.name)  # one mask at a time: the others are not held meanwhile
            offset, scale = mappings[info.name] = mask_mapping(info, grid)
            stats[info.name] = (float(grid.min()), float(grid.max()))
            text = {**base, **_mask_text(info, offset, scale)}
            pending = []
            for tile, (r0, r1), (c0, c1) in cuts:
                stem = name if tile is None else f"{name}{tile_suffix(*tile)}"
                where = {} if tile is None else {
                    "islandkit:tile": f"x={tile[0]} y={tile[1]} of {k} x {k}",
                    "islandkit:tile_pixels": f"rows {r0}..{r1 - 1}, columns {c0}..{c1 - 1} of the untiled mask "
                                             "(neighbouring tiles share their border row and column)"}
                part = grid[r0:r1, c0:c1]
                for mask, suffix in files:
                    if mask != info.name:
                        continue
                    path = folder / f"{stem}{suffix}"
                    if suffix.endswith(".png"):
                        pending.append((path, pool.submit(png_bytes, encode16(part, offset, scale), {**text, **where})))
                    else:
                        pending.append((path, pool.submit(
                            heightfiles.write_channel_exr, path, part,
                            {**text, **where, "islandkit:units": info.unit or "1"}, half=exr == "exr16")))
            for path, job in pending:  # in order, so the returned paths are the same every run
                result = job.result()
                if isinstance(result, bytes):
                    path.write_bytes(result)
                paths.append(path.resolve())
            del grid, pending
            report("export masks", step + 1, len(MASKS))
    tiles_meta = []
    for tile, (r0, r1), (c0, c1) in cuts[1:]:
        stem = f"{name}{tile_suffix(*tile)}"
        tiles_meta.append({"x": tile[0], "y": tile[1], "rows": [r0, r1 - 1], "columns": [c0, c1 - 1],
                           "files": {m: f"{stem}{s}" for m, s in files if s.endswith(".png")},
                           "exr_files": {m: f"{stem}{s}" for m, s in files if s.endswith(".exr")}})
    meta = _sidecar(island, name, options, stats, mappings, files, png, exr, tiles_meta)
    sidecar = folder / f"{name}.masks.json"
    sidecar.write_bytes(heightfiles.sidecar_bytes(meta))
    paths.append(sidecar.resolve())
    return paths


def _mask_text(info: MaskInfo, offset: float, scale: float) -> dict[str, str]:
    return {"islandkit:image": f"16-bit {info.name} mask: {info.description}; quantity = value * scale + offset",
            "islandkit:mask": info.name, "islandkit:unit": info.unit, "islandkit:offset": repr(float(offset)),
            "islandkit:scale": repr(float(scale)),
            "islandkit:pixel_to_canvas": "as NAME.height.png: row i, column j samples canvas "
                                         "(j * S / (N - 1), i * S / (N - 1))"}


def _sidecar(island, name, options, stats, mappings, files, png, exr, tiles_meta) -> dict:
    size = options.heightmap_size
    mpp = float(island.canvas_size) * options.meters_per_unit / (size - 1)
    masks = {}
    for info in MASKS:
        offset, scale = mappings[info.name]
        masks[info.name] = {
            "unit": info.unit, "description": info.description,
            "min": stats[info.name][0], "max": stats[info.name][1],
            "png16": {"offset": offset, "scale": scale, "range": [offset, offset + scale * _MAX],
                      "decode": "quantity = value * scale + offset"} if png else None,
            "files": {kind: f"{name}{s}" for m, s in files if m == info.name
                      for kind in (("png16",) if s.endswith(".png") else (exr,))},
        }
    return {
        "format": "islandkit.masks",
        "format_version": 1,
        **provenance.record(island),
        "size": size,
        "metres_per_pixel": mpp,
        "pixel_to_canvas": "row i, column j samples canvas (j * S / (N - 1), i * S / (N - 1)), as NAME.height.png",
        "exr_layout": None if exr is None else ("one HALF (16-bit float) channel Y, the quantity itself" if exr == "exr16"
                                                else "one FLOAT channel Y, the quantity itself"),
        "masks": masks,
        "tile_count": options.tiles,
        "tile_layout": "rows and columns (inclusive) of the untiled mask; neighbouring tiles share their border row "
                       "and column; every tile uses the untiled mask's 16-bit mapping",
        "tiles": tiles_meta,
    }


FORMAT = Format(
    "masks", tuple(f".mask.{m.name}.png" for m in MASKS) + (".masks.json",),
    "terrain and water masks at heightmap size: flow, wetness, slope, erosion, deposition, river distance, lake",
    write, options=(HeightmapOptions, HeightOptions, UnitsOptions, TileOptions), check=check_heightmap_tiles,
    uses=(), order=91,
)
