"""The heightmap: height in metres on a (2^k + 1)-square grid over the canvas, and its mapping to 16-bit values.

Unity style: the corner pixels sit on the canvas corners, so pixel (row i, column j) samples canvas
``(j * S / (N - 1), i * S / (N - 1))`` (row 0 is canvas y = 0, as in the texture). Heights are the
cells' metres (:func:`exporters.heights.elevation_to_metres`) interpolated linearly across the
Delaunay triangles of the cell sites; the 16-bit mapping puts the deepest cell at 0 and the highest
at 65535. Shared by the png format (which writes it) and the region list (which records the mapping).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

from islandkit.cells import covering_points
from islandkit.formats import shared
from islandkit.options import OptionSpec, option

from .heights import HeightOptions, elevation_to_metres
from .trigrid import linear_on_delaunay, linear_on_triangles

__all__ = ["HeightmapOptions", "HEIGHTMAP_SIZES", "surface_elevation", "heightmap_points", "surface_triangulation",
           "SurfaceTriangulation", "heightmap_axis", "heightmap_metres", "shared_heightmap_metres", "heightmap",
           "heightmap_mapping", "heightmap_values", "heightmap_formats", "heightmap_file_suffixes", "exr_kind",
           "EXR_KINDS", "HEIGHTMAP_FORMATS", "UNITY_HEIGHTMAP_SIZES",
           "UNREAL_HEIGHTMAP_SIZES", "MAX_VALUE"]

#: Heightmap sides Unity terrain accepts: 2**k + 1 from 33 to 4097.
UNITY_HEIGHTMAP_SIZES = tuple(2**k + 1 for k in range(5, 13))
#: Unreal Engine's recommended landscape sizes (the "Recommended Landscape Sizes" table of its
#: Landscape Technical Guide: the largest of each components x sections x quads layout), which
#: import without padding or cropping.
UNREAL_HEIGHTMAP_SIZES = (505, 1009, 2017, 4033, 8129)
#: Every heightmap side some engine takes as is: Unity's 2**k + 1 and Unreal's recommended sizes.
HEIGHTMAP_SIZES = tuple(sorted(UNITY_HEIGHTMAP_SIZES + UNREAL_HEIGHTMAP_SIZES))
#: What ``heightmap_format`` takes: png16 (NAME.height.png), r16 (NAME.height.r16 + NAME.height.json),
#: exr (NAME.height.exr, 32-bit float metres), exr16 (NAME.height.exr, 16-bit half float metres);
#: both EXR kinds need the OpenEXR package and write the same file, so only one of them at a time.
HEIGHTMAP_FORMATS = ("png16", "r16", "exr", "exr16")
#: The heightmap kinds written as EXR, and the EXR pixel type of each.
EXR_KINDS = {"exr": "float", "exr16": "half"}
MAX_VALUE = 65535


@dataclass(frozen=True)
class HeightmapOptions(OptionSpec):
    """The heightmap grid and the files it is written to."""

    heightmap_size: int = option(1025, "heightmap side in pixels", choices=HEIGHTMAP_SIZES,
                                 allowed_text="2^k + 1 from 33 to 4097 (Unity) or 505, 1009, 2017, 4033, 8129 "
                                              "(Unreal's recommended sizes), one of "
                                              + ", ".join(map(str, HEIGHTMAP_SIZES)),
                                 metavar="PX")
    heightmap_format: str = option("png16", "png: heightmap files, png16 (NAME.height.png), r16 (NAME.height.r16 "
                                   "raw + NAME.height.json), exr (NAME.height.exr, float metres), exr16 (NAME.height.exr, half "
                                   "float metres); several as a comma list",
                                   metavar="FMT", repeatable=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "heightmap_format", ",".join(heightmap_formats(self.heightmap_format)))

    def file_suffixes(self, options, declared: tuple[str, ...]) -> tuple[str, ...]:
        """The r16 / exr files (and their ``.height.json``) beside a format's ``.height.png``."""
        if ".height.png" not in declared:
            return ()
        return heightmap_file_suffixes(heightmap_formats(self.heightmap_format))


def heightmap_file_suffixes(formats: tuple[str, ...]) -> tuple[str, ...]:
    """What follows NAME in the heightmap files of ``formats`` (png16, r16, exr, exr16) beyond
    ``.height.png``: ``.height.r16``, ``.height.exr`` and their sidecar ``.height.json``."""
    out = [".height.exr" if kind in EXR_KINDS else f".height.{kind}" for kind in formats if kind != "png16"]
    return tuple(out + [".height.json"]) if out else ()


def heightmap_formats(text: str) -> tuple[str, ...]:
    """The heightmap formats a ``heightmap_format`` value names, each once, in the order given.

    Raises
    ------
    ExportOptionError
        When it is empty, names something other than png16, r16, exr, exr16, or both exr and
        exr16 (they write the same NAME.height.exr).
    """
    from islandkit.options import ExportOptionError

    names = [part.strip().lower() for part in str(text).split(",")]
    if not names or any(n not in HEIGHTMAP_FORMATS for n in names):
        raise ExportOptionError(f"heightmap_format = {text!r}: must be a comma list of "
                                + ", ".join(HEIGHTMAP_FORMATS))
    if set(EXR_KINDS) <= set(names):
        raise ExportOptionError(f"heightmap_format = {text!r}: exr (32-bit float) and exr16 (16-bit half float) "
                                "both write NAME.height.exr; choose one")
    return tuple(dict.fromkeys(names))


def exr_kind(formats: tuple[str, ...]) -> str | None:
    """The EXR kind among ``formats`` (``"exr"`` or ``"exr16"``), or None when no EXR is asked for."""
    return next((kind for kind in formats if kind in EXR_KINDS), None)


def surface_elevation(island) -> np.ndarray:
    """The elevation the heightmap shows: ``carved_elevation`` (river beds carved, lakes at their
    surface) when the island has hydrology, else ``elevation``: (n,) float64."""
    return island.cell_data.get("carved_elevation", island.elevation)


def heightmap_points(island, options) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The points the heightmap interpolates between: the sites and their mirror images.

    Sites near the canvas border are mirrored across it (and across both edges near a corner,
    :func:`islandkit.cells.mirror_sources`), so the triangulation covers the whole canvas and the
    surface meets the border flat instead of being cut by the convex hull. The mirror band is at
    least three cell spacings and always reaches the site nearest each canvas corner, which makes
    the corners (and so the canvas) lie inside the hull of sites and mirrors.

    Returns
    -------
    points : (p, 2) float64, the n sites first
    values : (p,) float64, metres at each point
    metres : (n,) float64, metres of the cells (:func:`exporters.heights.elevation_to_metres`)
    canvas : float, the canvas side S
    """
    sites = np.asarray(island.sites, dtype=np.float64)
    metres = elevation_to_metres(surface_elevation(island), options.spec(HeightOptions))
    canvas = float(island.canvas_size)
    points, source = covering_points(sites, canvas)
    return points, np.concatenate([metres, metres[source]]), metres, canvas


@dataclass(frozen=True, eq=False)
class SurfaceTriangulation:
    """The heightmap's surface as triangles: what :func:`heightmap_metres` interpolates over.

    Attributes
    ----------
    points : (p, 2) float64, the n sites first, then their mirror images
    values : (p,) float64, metres at each point
    point_cell : (p,) int64, the cell each point is (a mirror image: its site's cell)
    simplices : (t, 3) int, triangles over ``points``
    """

    points: np.ndarray
    values: np.ndarray
    point_cell: np.ndarray
    simplices: np.ndarray

    def weights(self, xs: np.ndarray, ys: np.ndarray, only: np.ndarray | None = None):
        """The triangle and barycentric weights of every grid point (:func:`exporters.trigrid.triangle_weights`);
        a point outside every triangle (rounding on the canvas edge) takes its nearest point's value.
        With ``only`` (ascending flat indices into the grid), those points alone, as (len(only),) arrays."""
        from .trigrid import triangle_weights

        w = triangle_weights(self.points, self.simplices, xs, ys, only)
        if not w.inside.all():
            from scipy.spatial import cKDTree

            # Each such pixel gets a degenerate triangle (its nearest point three times), appended.
            if only is None:
                rows, cols = np.nonzero(~w.inside)
                where = (rows, cols)
            else:
                (where,) = np.nonzero(~w.inside)
                rows, cols = np.divmod(np.asarray(only)[where], len(xs))
            _, idx = cKDTree(self.points).query(np.column_stack([xs[cols], ys[rows]]))
            w.which[where] = len(w.triangles) + np.arange(len(idx))
            w.triangles = np.concatenate([w.triangles, np.repeat(idx[:, None], 3, axis=1)])
            w.l1[where] = w.l2[where] = 0.0
        return w


def surface_triangulation(island, options=None) -> SurfaceTriangulation:
    """The sites and mirror images of :func:`heightmap_points`, their cells and their Delaunay
    triangles (the cell stage's own when it triangulated these very points); ``values`` are the
    metres when ``options`` are given, else zeros (for colours and other per-cell values)."""
    sites = np.asarray(island.sites, dtype=np.float64)
    canvas = float(island.canvas_size)
    points, source = covering_points(sites, canvas)
    point_cell = np.concatenate([np.arange(island.n_cells), np.asarray(source, dtype=np.int64)])
    if options is not None:
        values = elevation_to_metres(surface_elevation(island), options.spec(HeightOptions))[point_cell]
    else:
        values = np.zeros(len(points))
    cells = island.cells
    known = getattr(cells, "triangulation_points", None)
    if known is not None and known.shape == points.shape and np.array_equal(known, points):
        simplices = cells.triangulation_simplices
    else:
        simplices = Delaunay(points).simplices
    return SurfaceTriangulation(points, values, point_cell, simplices)


def heightmap_axis(canvas: float, size: int) -> np.ndarray:
    """Pixel coordinates along either heightmap axis: (size,) float64, ``j * S / (size - 1)``, the last exactly S."""
    axis = np.arange(size) * (float(canvas) / (size - 1))
    axis[-1] = canvas  # exactly on the corner, not a rounding error inside or outside it
    return axis


def heightmap_metres(island, size: int, options) -> np.ndarray:
    """Height in metres at every heightmap pixel, linear across the Delaunay triangles of the sites
    and their mirror images (:func:`heightmap_points`).

    The triangles are rasterised with barycentric weights in numpy (:mod:`exporters.trigrid`):
    the same surface scipy's ``LinearNDInterpolator`` gives (to 1e-13 m; the uint16 values are
    identical), without its LAPACK call per triangle, whose BLAS threads spin-wait between calls
    and made the heightmap 10-100x slower whenever another process was busy.

    Returns
    -------
    metres : (size, size) float64; row i, column j is canvas (j * S / (size - 1), i * S / (size - 1))
    """
    points, values, metres, canvas = heightmap_points(island, options)
    axis = heightmap_axis(canvas, size)
    # The cell stage triangulated these very points (islandkit.cells.covering_points): reuse it.
    cells = island.cells
    known = getattr(cells, "triangulation_points", None)
    if known is not None and known.shape == points.shape and np.array_equal(known, points):
        grid = linear_on_triangles(points, values, cells.triangulation_simplices, axis, axis)
    else:
        grid = linear_on_delaunay(Delaunay(points), values, axis, axis)
    # The hull contains the canvas, so no NaN should remain; if rounding leaves one on the edge,
    # the nearest cell's height is the honest value there.
    missing = np.isnan(grid)
    if missing.any():
        from scipy.spatial import cKDTree

        rows, cols = np.nonzero(missing)
        _, idx = cKDTree(np.asarray(island.sites, dtype=np.float64)).query(np.column_stack([axis[cols], axis[rows]]))
        grid[missing] = metres[idx]
    # A linear interpolant stays within its data; clipping only removes rounding (-37.50000000000001).
    return np.clip(grid, metres.min(), metres.max(), out=grid)


def shared_heightmap_metres(island, options) -> np.ndarray:
    """:func:`heightmap_metres` at ``options.heightmap_size``, computed once per export for the
    heightmap files and the normal map: (N, N) float64, read-only (copy it to change it)."""
    def compute(island, view) -> np.ndarray:
        grid = heightmap_metres(island, view.spec(HeightmapOptions).heightmap_size, view)
        grid.flags.writeable = False
        return grid

    return shared(island, "heightmap_metres", compute, options, (HeightmapOptions, HeightOptions))


def heightmap(island, options) -> tuple[np.ndarray, dict]:
    """The 16-bit heightmap and its mapping to metres (:func:`heightmap_mapping`).

    Returns
    -------
    values : (N, N) uint16, N = ``options.heightmap_size``
    mapping : dict, as :func:`heightmap_mapping`
    """
    mapping = heightmap_mapping(island, options)
    grid = heightmap_metres(island, options.heightmap_size, options)
    return heightmap_values(grid, mapping), mapping


def heightmap_values(grid: np.ndarray, mapping: dict) -> np.ndarray:
    """The 16-bit values of a grid of metres under ``mapping`` (:func:`heightmap_mapping`);
    ``grid`` is overwritten (in place: 134 MB at 4097)."""
    size = grid.shape[0]
    if mapping["metres_per_value"] > 0.0:
        scaled = np.subtract(grid, mapping["height_min_m"], out=grid)  # in place: 134 MB at 4097
        scaled /= mapping["metres_per_value"]
        values = np.clip(np.rint(scaled, out=scaled), 0, MAX_VALUE, out=scaled).astype(np.uint16)
    else:
        values = np.zeros((size, size), dtype=np.uint16)
    return values


def heightmap_mapping(island, options) -> dict:
    """How the heightmap's 16-bit values map to metres, as recorded in its tEXt chunks.

    Value 0 is the deepest sea floor and 65535 the highest peak of the island's cells (the heights
    the 3D mesh uses too); the heightmap interpolates linearly between cell sites, so its pixels
    stay within that range. The mapping depends on the cells only, not on the heightmap's size.

    Keys: ``size``, ``bit_depth``, ``height_min_m`` (value 0), ``height_max_m`` (value 65535),
    ``metres_per_value``, ``sea_level_value`` (the value of 0 m, rounded; it lies outside 0..65535
    when the island has no sea or no land, and is None for a flat map not at sea level),
    ``pixel_spacing`` (canvas units between pixel centres) and two descriptive strings.
    A flat island (an all-sea map on the flat -1 sea floor) has ``metres_per_value`` 0 and all pixels 0.
    """
    metres = elevation_to_metres(surface_elevation(island), options.spec(HeightOptions))
    lo, hi = float(metres.min()), float(metres.max())
    span = hi - lo
    if span > 0.0:
        sea_level = int(round(-lo * MAX_VALUE / span))
    else:
        sea_level = 0 if lo == 0.0 else None
    size = options.heightmap_size
    return {
        "file_suffix": ".height.png",
        "size": size,
        "bit_depth": 16,
        "height_min_m": lo,
        "height_max_m": hi,
        "metres_per_value": span / MAX_VALUE,
        "sea_level_value": sea_level,
        "pixel_spacing": float(island.canvas_size) / (size - 1),
        "pixel_to_canvas": "row i, column j samples canvas (j * S / (N - 1), i * S / (N - 1)); "
                           "corner pixels are the canvas corners",
        "metres": "value * metres_per_value + height_min_m",
    }
