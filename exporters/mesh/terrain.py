"""The island as a closed 3D solid in metres (+Y up), shared by the 3D formats (glTF, USD, OBJ/STL/PLY).

Two styles, both closed, consistently wound solids standing on a flat square base:

- ``terraced``: every cell a flat-topped prism at its height. A vertical wall stands on each cell
  edge whose two cells differ in height (each edge once, facing the lower cell); cells of equal
  height share their edge directly. Where three cells meet at different heights, the wall between
  the highest and the lowest gets a vertex at the middle height on that corner's vertical line, so
  no vertex lies on another face's edge (no T-junctions: the walls meet edge to edge).
- ``smooth``: one surface through the Voronoi corners, each corner at the mean height of the cells
  around it and each cell's site at the cell's own height (a fan of triangles from the site), so a
  cell's colour and id stay at its centre and its summit is its real height.

Around the canvas border a skirt wall runs from the surface down to the base, a plane
``BASE_MARGIN * height_scale`` below the deepest possible sea floor, closed by a bottom cap (one
fan, or with ``tiles`` K > 1 one piece per tile, so a tile's cap stays inside its square).

Vertices are never shared between cells (each cell's top and each wall has its own copies), so
per-vertex colour, cell id and flat normals are exact; :func:`weld` merges coincident positions
to show the solid is watertight. (:mod:`exporters.mesh.shared` builds the terraced solid with the
vertices of each cell shared, for files that leave the flat normals to their reader.) Everything
is built with whole-array numpy operations over CSR polygon lists, no per-cell Python loop.

Frame: ``X = (x - size / 2) * meters_per_unit``, ``Y`` = height in metres,
``Z = (y - size / 2) * meters_per_unit``. Seen from above (looking down -Y) X points right and Z
down the screen, so the island appears exactly as on the PNG texture, not mirrored; this frame is
right-handed and front faces are counter-clockwise seen from outside (glTF's rules).

The pieces: tops and the bottom cap here, walls and skirts in :mod:`exporters.mesh.walls`, all put
together by :mod:`exporters.mesh.assembly` into an :class:`~exporters.mesh.islandmesh.IslandMesh`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.biomes import palette
from islandkit.formats import memoized
from islandkit.options import OptionSpec, option
from islandkit.progress import report

from ..heights import HeightOptions, UnitsOptions, elevation_to_metres
from ..texture import PaletteOptions
from .assembly import _assemble, _Part
from .islandmesh import BASE, TOP, IslandMesh
from .walls import _terraced_walls, _walls

__all__ = ["MeshOptions", "PrintOptions", "MESH_STYLES", "build_mesh", "BASE_MARGIN"]

#: The surface styles (see the module docstring).
MESH_STYLES = ("terraced", "smooth")


@dataclass(frozen=True)
class MeshOptions(OptionSpec):
    """The elevation mesh the 3D formats write."""

    mesh_style: str = option("smooth", "3D surface: smooth (a surface through the cell corners, smooth "
                             "normals) or terraced (a flat prism per cell)", choices=MESH_STYLES, metavar="STYLE")
    sea: bool = option(False, "add a flat sea-level surface mesh")


@dataclass(frozen=True)
class PrintOptions(OptionSpec):
    """The STL as a solid for 3D printing."""

    print_base: float = option(0.0, "stl: a flat base this thick under the lowest point of the surface, for 3D "
                               "printing (in the file's units, metres, which slicers read as millimetres; 0: the "
                               "usual base below the deepest possible sea floor)", low=0.0, high=1e6, metavar="MM")


#: The base lies this fraction of ``height_scale`` below the deepest possible sea floor
#: (elevation -1), so even the deepest border cell keeps a visible skirt.
BASE_MARGIN = 0.02

# -- building ---------------------------------------------------------------------------------------


def build_mesh(island, options, *, print_base: float = 0.0) -> IslandMesh:
    """The island solid in ``options.mesh_style`` (``terraced`` or ``smooth``).

    Parameters
    ----------
    island : islandkit.Island
    options : ExportOptions (reads :class:`MeshOptions`, :class:`~exporters.heights.HeightOptions`,
        :class:`~exporters.heights.UnitsOptions` and :class:`~exporters.texture.PaletteOptions`)
    print_base : metres, > 0: the flat base (skirt and bottom cap) lies this far below the lowest
        point of the surface, instead of :data:`BASE_MARGIN` below the deepest possible sea floor:
        the STL's ``print_base`` (:class:`PrintOptions`), a solid of known base thickness to print

    Within one export the mesh is built once, keyed by those frozen option groups, and shared by
    the formats that need it.
    """
    specs = tuple(options.spec(cls) for cls in (MeshOptions, HeightOptions, UnitsOptions, PaletteOptions))
    # The tile count shapes the bottom cap (one piece per tile, :func:`_bottom_cap`), nothing else.
    tiles = int(getattr(options, "tiles", 1))
    if print_base > 0.0:
        return memoized(island, ("mesh", *specs, tiles, float(print_base)),
                        lambda: _build_mesh(island, *specs, tiles, print_base=print_base))
    return memoized(island, ("mesh", *specs, tiles), lambda: _build_mesh(island, *specs, tiles))


def _build_mesh(island, mesh: MeshOptions, heights: HeightOptions, units: UnitsOptions,
                colours: PaletteOptions, tiles: int = 1, print_base: float = 0.0) -> IslandMesh:
    height = elevation_to_metres(island.elevation, heights)
    if print_base > 0.0:
        # Every surface vertex is a cell's height or a mean of them: none lies below the lowest cell.
        base = float(height.min()) - print_base
    else:
        base = -(heights.depth_scale + BASE_MARGIN) * heights.height_scale
    colors = _cell_colors(island, colours.show_freshwater)
    # Progress as its own stage: the mesh is built by whichever 3D format comes first.
    report("mesh", 0, 4)
    if mesh.mesh_style == "terraced":
        parts = [_terraced_tops(island, height)]
        report("mesh", 1, 4)
        parts.append(_terraced_walls(island, height, base))
    elif mesh.mesh_style == "smooth":
        parts = [*_smooth_top_and_skirt(island, height, base)]
        report("mesh", 1, 4)
    else:
        raise ValueError(f"unknown mesh_style {mesh.mesh_style!r}")
    report("mesh", 2, 4)
    parts.append(_bottom_cap(island, base, tiles))
    report("mesh", 3, 4)
    result = _assemble(island, units.meters_per_unit, parts, colors)
    report("mesh", 4, 4)
    return result

def _cell_colors(island, show_freshwater: bool) -> np.ndarray:
    """(n, 3) float64 sRGB in [0, 1] per cell, the same colours the biome texture paints."""
    return palette(island.biome, island.is_freshwater, show_freshwater=show_freshwater) / 255.0


def _cell_of_corner_slot(island) -> np.ndarray:
    """(k,) int64: the cell each entry of ``polygon_corners`` belongs to."""
    return np.repeat(np.arange(island.n_cells), island.polygon_sizes)


def _next_slot(island) -> np.ndarray:
    """(k,) int64: for each entry of ``polygon_corners``, the index of the next corner of its cell."""
    offsets = island.polygon_offsets
    slot = np.arange(offsets[-1])
    nxt = slot + 1
    last = offsets[1:] - 1
    nxt[last] = offsets[:-1]
    return nxt


def _terraced_tops(island, height: np.ndarray) -> _Part:
    """Every cell's polygon at its height, fan-triangulated from its first corner."""
    offsets, sizes = island.polygon_offsets, island.polygon_sizes
    cell = _cell_of_corner_slot(island)
    xy = island.corners[island.polygon_corners]
    # Cells are convex, so the fan (0, j, j + 1) from the first corner covers each exactly.
    n_tri = sizes - 2
    tri_cell = np.repeat(np.arange(island.n_cells), n_tri)
    first = offsets[tri_cell]
    j = np.arange(len(tri_cell)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    # Counter-clockwise in (x, y) (positive shoelace) is clockwise seen from +Y once y becomes Z,
    # so each triangle is listed backwards to face up.
    faces = np.empty((len(tri_cell), 3), dtype=np.int64)
    faces[:, 0] = first
    np.add(first, j, out=faces[:, 2])
    np.add(faces[:, 2], 1, out=faces[:, 1])
    del first, j
    up = np.array([0.0, 1.0, 0.0])
    return _Part(
        xy=xy,
        y=height[cell],
        faces=faces,
        face_normals=up,
        vertex_normals=up,
        cell_of_vertex=cell,
        cell_of_face=tri_cell,
        kind=TOP,
    )

def _smooth_top_and_skirt(island, height: np.ndarray, base: float) -> tuple[_Part, _Part]:
    """The smooth surface (site fans to corners at their mean cell height) and its border skirt."""
    n = island.n_cells
    k = len(island.polygon_corners)
    cell = _cell_of_corner_slot(island)
    pc = island.polygon_corners
    m = len(island.corners)
    corner_height = np.bincount(pc, weights=height[cell], minlength=m) / np.maximum(
        np.bincount(pc, minlength=m), 1
    )
    # Vertices: the k corner copies (cell by cell), then the n sites.
    xy = np.concatenate([island.corners[pc], island.sites])
    y = np.concatenate([corner_height[pc], height])
    slot = np.arange(k)
    faces = np.column_stack([k + cell, _next_slot(island), slot])  # backwards: faces +Y
    pos = np.column_stack([xy[:, 0], y, xy[:, 1]])
    tri = pos[faces]
    area_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face_normals = _unit(area_normal)
    # Smooth shading: every copy of a corner gets the area-weighted mean normal of all triangles
    # around that corner, so the surface shades as one piece across cell borders.
    key = np.concatenate([pc, m + np.arange(n)])  # one id per distinct surface point
    touched = key[faces].ravel()
    acc = np.column_stack(
        [np.bincount(touched, weights=np.repeat(area_normal[:, c], 3), minlength=m + n) for c in range(3)]
    )
    vertex_normals = _unit(acc[key])
    top = _Part(
        xy=xy,
        y=y,
        faces=faces,
        face_normals=face_normals,
        vertex_normals=vertex_normals,
        cell_of_vertex=np.concatenate([cell, np.arange(n)]),
        cell_of_face=cell,
        kind=TOP,
        uv_xy=xy,
    )
    # Skirt: each border edge a quad from the surface down to the base (two levels per side).
    border = island.edge_cells[:, 1] < 0
    ec = island.edge_corners[border]
    owner = island.edge_cells[border, 0]
    nb = len(ec)
    levels = np.empty(4 * nb)
    levels[0::4], levels[1::4] = base, corner_height[ec[:, 0]]
    levels[2::4], levels[3::4] = base, corner_height[ec[:, 1]]
    start0 = 4 * np.arange(nb)
    chains = [(start0, start0 + 2), (start0 + 2, start0 + 4)]
    return top, _walls(island, ec, owner, chains, levels)


def _bottom_cap(island, base: float, tiles: int = 1) -> _Part:
    """The square base, facing down: a fan from the canvas centre to the border corners, or with
    ``tiles`` K > 1 one piece per tile (:func:`_tile_cap`), so each tile's cap lies in its square."""
    s = island.canvas_size
    ring = np.unique(island.edge_corners[island.edge_cells[:, 1] < 0])
    xy = island.corners[ring]
    # Every border corner lies exactly on the canvas border, so the angle about the centre orders
    # them along it, and consecutive ones are the ends of one border edge.
    angle = np.arctan2(xy[:, 1] - s / 2, xy[:, 0] - s / 2)
    xy = xy[np.argsort(angle, kind="stable")]
    piece = _tile_cap(xy, s, tiles) if tiles > 1 else None
    if piece is None:
        xy = np.concatenate([xy, [[s / 2, s / 2]]])
        r = len(xy) - 1
        i = np.arange(r)
        # Increasing angle in (x, y) is counter-clockwise there, i.e. faces +Y; this order faces -Y.
        faces = np.column_stack([np.full(r, r), i, (i + 1) % r])
    else:
        xy, faces = piece
    down = np.array([0.0, -1.0, 0.0])
    nv, nf = len(xy), len(faces)
    return _Part(
        xy=xy,
        y=np.full(nv, base),
        faces=faces,
        face_normals=np.tile(down, (nf, 1)),
        vertex_normals=np.tile(down, (nv, 1)),
        cell_of_vertex=np.full(nv, -1, dtype=np.int64),
        cell_of_face=np.full(nf, -1, dtype=np.int64),
        kind=BASE,
        uv_xy=xy,
    )


def _tile_cap(ring: np.ndarray, s: float, k: int):
    """The bottom cap cut into K x K pieces, each inside its tile's square, or None where the cells
    are too coarse for that (a tile side with no border edge): then the one fan serves.

    Each border edge (consecutive ``ring`` corners, in angle order about the canvas centre) goes to
    the tile its midpoint lies in; a tile's piece is a fan from the tile's centre over its border
    edges and the inner tile-grid points ``(a s / K, b s / K)`` at its corners, so neighbouring
    pieces meet edge to edge (the corner where the border edges change tile, or two grid points)
    and the skirt's bottom edges stay the cap's edges: the solid is as closed as before.

    Returns
    -------
    xy : (v, 2) float64, the ring corners, then the inner grid points, then the tile centres
    faces : (f, 3) int64, tile by tile (row by row), each facing -Y
    """
    r = len(ring)
    step = s / k
    mid = (ring + np.roll(ring, -1, axis=0)) / 2.0  # edge e runs from ring[e] to ring[e + 1]
    col = np.clip(np.floor(mid / step), 0, k - 1).astype(np.int64)
    edge_tile = col[:, 1] * k + col[:, 0]
    on_border = np.zeros((k, k), dtype=bool)
    on_border[[0, -1], :] = on_border[:, [0, -1]] = True
    if len(np.unique(edge_tile)) != int(on_border.sum()):
        return None
    grid = np.array([(a * step, b * step) for b in range(1, k) for a in range(1, k)]).reshape(-1, 2)
    centres = (np.array([(i, j) for j in range(k) for i in range(k)], dtype=np.float64) + 0.5) * step
    xy = np.concatenate([ring, grid, centres])
    faces = []
    for t in range(k * k):
        i, j = t % k, t // k
        edges = np.flatnonzero(edge_tile == t)
        points = np.unique(np.concatenate([edges, (edges + 1) % r]))
        inner = [r + (b - 1) * (k - 1) + (a - 1) for a in (i, i + 1) for b in (j, j + 1) if 0 < a < k and 0 < b < k]
        points = np.concatenate([points, np.asarray(inner, dtype=np.int64)])
        c = centres[t]
        # Around the tile centre in increasing angle, the fan faces -Y as the single cap's does.
        order = np.argsort(np.arctan2(xy[points, 1] - c[1], xy[points, 0] - c[0]), kind="stable")
        p = points[order]
        fan = np.column_stack([np.full(len(p), r + len(grid) + t), p, np.roll(p, -1)])
        lo = np.array([i, j]) * step
        if (np.abs(xy[points] - (lo + step / 2)) > step).any():  # a chain reaching past the next tile
            return None
        faces.append(fan)
    faces = np.concatenate(faces)
    a, b, c = xy[faces[:, 0]], xy[faces[:, 1]], xy[faces[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    if not (cross > 0).all():  # a piece not star-shaped about its centre: keep the one fan
        return None
    return xy, faces


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)
