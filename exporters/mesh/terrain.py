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
``BASE_MARGIN * height_scale`` below the deepest possible sea floor, closed by a bottom cap.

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
    if print_base > 0.0:
        return memoized(island, ("mesh", *specs, float(print_base)),
                        lambda: _build_mesh(island, *specs, print_base=print_base))
    return memoized(island, ("mesh", *specs), lambda: _build_mesh(island, *specs))


def _build_mesh(island, mesh: MeshOptions, heights: HeightOptions, units: UnitsOptions,
                colours: PaletteOptions, print_base: float = 0.0) -> IslandMesh:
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
    parts.append(_bottom_cap(island, base))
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


def _bottom_cap(island, base: float) -> _Part:
    """The square base: a fan from the canvas centre to the border corners, facing down."""
    s = island.canvas_size
    ring = np.unique(island.edge_corners[island.edge_cells[:, 1] < 0])
    xy = island.corners[ring]
    # Every border corner lies exactly on the canvas border, so the angle about the centre orders
    # them along it, and consecutive ones are the ends of one border edge.
    angle = np.arctan2(xy[:, 1] - s / 2, xy[:, 0] - s / 2)
    xy = np.concatenate([xy[np.argsort(angle, kind="stable")], [[s / 2, s / 2]]])
    r = len(xy) - 1
    i = np.arange(r)
    # Increasing angle in (x, y) is counter-clockwise there, i.e. faces +Y; this order faces -Y.
    faces = np.column_stack([np.full(r, r), i, (i + 1) % r])
    down = np.array([0.0, -1.0, 0.0])
    return _Part(
        xy=xy,
        y=np.full(r + 1, base),
        faces=faces,
        face_normals=np.tile(down, (r, 1)),
        vertex_normals=np.tile(down, (r + 1, 1)),
        cell_of_vertex=np.full(r + 1, -1, dtype=np.int64),
        cell_of_face=np.full(r, -1, dtype=np.int64),
        kind=BASE,
        uv_xy=xy,
    )


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)
