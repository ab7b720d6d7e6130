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
to show the solid is watertight. (:mod:`exporters.sharedmesh` builds the terraced solid with the
vertices of each cell shared, for files that leave the flat normals to their reader.) Everything is built with whole-array numpy operations over CSR
polygon lists, no per-cell Python loop.

Frame: ``X = (x - size / 2) * meters_per_unit``, ``Y`` = height in metres,
``Z = (y - size / 2) * meters_per_unit``. Seen from above (looking down -Y) X points right and Z
down the screen, so the island appears exactly as on the PNG texture, not mirrored; this frame is
right-handed and front faces are counter-clockwise seen from outside (glTF's rules).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from islandkit.biomes import hex_to_rgb, palette
from islandkit.formats import memoized
from islandkit.options import OptionSpec, option
from islandkit.progress import report

from .heights import HeightOptions, UnitsOptions, elevation_to_metres
from .texture import PaletteOptions

__all__ = [
    "MeshOptions",
    "MESH_STYLES",
    "IslandMesh",
    "build_mesh",
    "build_sea_surface",
    "island_scene",
    "weld",
    "srgb_to_linear",
    "TOP",
    "WALL",
    "BASE",
    "BASE_MARGIN",
    "BASE_COLOR",
    "SEA_COLOR",
    "WALL_UV_INSET",
]

#: The surface styles (see the module docstring).
MESH_STYLES = ("terraced", "smooth")


@dataclass(frozen=True)
class MeshOptions(OptionSpec):
    """The elevation mesh the 3D formats write."""

    mesh_style: str = option("terraced", "3D surface: terraced (a flat prism per cell) or smooth (a surface "
                             "through the cell corners)", choices=MESH_STYLES, metavar="STYLE")
    sea: bool = option(False, "add a flat sea-level surface mesh")


#: ``face_kind`` values.
TOP, WALL, BASE = 0, 1, 2
#: The base lies this fraction of ``height_scale`` below the deepest possible sea floor
#: (elevation -1), so even the deepest border cell keeps a visible skirt.
BASE_MARGIN = 0.02
#: sRGB colour of the bottom cap (never seen from above; neutral dark soil).
BASE_COLOR = "#4a4036"
#: sRGB colour of the sea-level surface (its alpha is ``SEA_ALPHA``).
SEA_COLOR = "#3d7fb5"
SEA_ALPHA = 0.6
#: Wall UVs are the wall's corners moved this fraction of the way towards the owning cell's site,
#: so a wall samples its own cell's colour from the texture and never the neighbour's across the edge.
WALL_UV_INSET = 0.25


@dataclass(frozen=True, eq=False)
class IslandMesh:
    """A triangle mesh with per-vertex attributes and per-face cell ids.

    Attributes
    ----------
    vertices : (v, 3) float64, metres, +Y up (see the module docstring for the frame)
    faces : (f, 3) int64, counter-clockwise seen from outside (normals point out of the solid)
    face_normals : (f, 3) float64, unit
    vertex_normals : (v, 3) float64, unit; flat (the face normal) on terraces, walls and the base,
        smoothed across cells on the ``smooth`` surface
    vertex_colors : (v, 4) float32, **sRGB** in [0, 1] (the biome colours as written in the
        biome table); use :attr:`vertex_colors_linear` where a format wants linear colour
        (glTF ``COLOR_0``, USD ``displayColor``)
    uv : (v, 2) float64, ``u = x / size``, ``v = y / size``: texture space with the origin at the
        top-left of the biome PNG (glTF convention; USD wants ``1 - v``)
    cell_of_face : (f,) int64, the cell a face belongs to: tops and walls belong to the cell whose
        prism they bound (a wall to the higher cell, a border skirt to its border cell);
        ``-1`` for the bottom cap and the sea surface
    cell_of_vertex : (v,) int64, the same per vertex (vertices are never shared between cells)
    face_kind : (f,) int8, ``TOP``, ``WALL`` or ``BASE``

    The normals and colours of a :func:`build_mesh` mesh are kept compactly (an index into a
    table of the distinct normals, the colour table of the cells) and handed out as full arrays
    each time they are read, so a million-cell island's mesh holds about 1.4 GB, not 2.4 GB.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray
    vertex_normals: np.ndarray
    vertex_colors: np.ndarray
    uv: np.ndarray
    cell_of_face: np.ndarray
    cell_of_vertex: np.ndarray
    face_kind: np.ndarray

    def __post_init__(self) -> None:
        # One mesh serves several formats in an export (see build_mesh): nobody may change it.
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

    def __getattribute__(self, name: str):
        value = object.__getattribute__(self, name)
        if value.__class__ is _Gathered:
            return value.array()
        return value

    @property
    def vertex_colors_linear(self) -> np.ndarray:
        """(v, 4) float32: RGB converted from sRGB to linear, alpha unchanged."""
        return _linear_colors(self.vertex_colors)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64: min and max corner of the axis-aligned box around the vertices."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def to_trimesh(self):
        """The mesh as a ``trimesh.Trimesh`` (``process=False``: vertices stay split per cell),
        with the normals, 8-bit sRGB vertex colours, the texture UVs and the cell of every vertex
        (``vertex_attributes["cell_id"]``) attached."""
        import trimesh

        colors = np.round(self.vertex_colors * 255.0).astype(np.uint8)
        mesh = trimesh.Trimesh(
            vertices=self.vertices,
            faces=self.faces,
            face_normals=self.face_normals,
            vertex_normals=self.vertex_normals,
            vertex_colors=colors,
            process=False,
            validate=False,
        )
        # int32: PLY's "int" (trimesh would write numpy's int64 as "int64", which no PLY reader knows).
        mesh.vertex_attributes["cell_id"] = self.cell_of_vertex.astype(np.int32)
        mesh.metadata["uv"] = self.uv
        return mesh


class _Gathered:
    """A mesh array kept as ``table[index]`` (a few distinct rows, an int32 index per element)
    and gathered each time it is read: read-only, the same values as the stored array."""

    __slots__ = ("table", "index")

    def __init__(self, table: np.ndarray, index: np.ndarray) -> None:
        self.table, self.index = table, index

    def __len__(self) -> int:
        return len(self.index)

    @property
    def shape(self) -> tuple:
        return (len(self.index), *self.table.shape[1:])

    @property
    def dtype(self) -> np.dtype:
        return self.table.dtype

    def __getitem__(self, rows: slice) -> np.ndarray:
        """Some rows, gathered (what a format converting a chunk at a time reads)."""
        return np.take(self.table, self.index[rows], axis=0, mode="clip")

    def array(self) -> np.ndarray:
        out = np.take(self.table, self.index, axis=0, mode="clip")
        out.flags.writeable = False
        return out


def _stored(mesh, name: str):
    """``mesh.<name>`` as it is stored: an array, or for a compact field an object with ``len``,
    ``shape``, ``dtype`` and row slicing (``stored[lo:hi]``) that never builds the whole array."""
    if isinstance(mesh, IslandMesh):
        return object.__getattribute__(mesh, name)
    return getattr(mesh, name)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function inverted (IEC 61966-2-1), elementwise on values in [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


#: The float32 values ``k / 255`` (k = 0..255) and their linear counterparts: the vertex colours
#: are 8-bit biome colours over 255, so the transfer function is looked up, not evaluated per vertex.
_BYTE_LEVELS = (np.arange(256) / 255.0).astype(np.float32)
_BYTE_LEVELS_LINEAR = srgb_to_linear(_BYTE_LEVELS)
_COLOR_CHUNK = 1 << 20


def _linear_colors(srgb: np.ndarray) -> np.ndarray:
    """``srgb`` (v, 4) float32 with RGB made linear, in row chunks: a 256-entry table lookup where
    a value is exactly ``k / 255`` in float32 (always, for the biome colours), else the formula.
    Both give the same float32 bits, since :func:`srgb_to_linear` works value by value."""
    out = np.array(srgb, dtype=np.float32, copy=True)
    for lo in range(0, len(out), _COLOR_CHUNK):
        rgb = out[lo : lo + _COLOR_CHUNK, :3]
        code = np.rint(rgb * np.float32(255.0))
        np.clip(code, 0, 255, out=code)
        code = code.astype(np.uint8)
        if np.array_equal(_BYTE_LEVELS[code], rgb):
            rgb[...] = _BYTE_LEVELS_LINEAR[code]
        else:
            rgb[...] = srgb_to_linear(rgb)
    return out


def _sorted_unique(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)`` for a 1-D array, by sorting: numpy 2.3+'s hash-based ``unique`` of
    integers is over 100 times slower than a sort on millions of values."""
    s = np.sort(values, kind="stable")
    if len(s) < 2:
        return s
    keep = np.empty(len(s), dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def weld(mesh: IslandMesh):
    """The mesh with exactly coincident vertices merged, as a ``trimesh.Trimesh``.

    Split vertices are what make per-cell colours and flat shading exact, but they hide the
    topology; welding them (exact equality: shared corners are copies of the same numbers) gives
    the solid whose ``is_watertight``, ``is_winding_consistent`` and ``is_volume`` can be asked.
    """
    import trimesh

    unique, inverse = np.unique(mesh.vertices, axis=0, return_inverse=True)
    return trimesh.Trimesh(unique, inverse.reshape(-1)[mesh.faces], process=False, validate=False)


# -- building ---------------------------------------------------------------------------------------


def build_mesh(island, options) -> IslandMesh:
    """The island solid in ``options.mesh_style`` (``terraced`` or ``smooth``).

    Parameters
    ----------
    island : islandkit.Island
    options : ExportOptions (reads :class:`MeshOptions`, :class:`~exporters.heights.HeightOptions`,
        :class:`~exporters.heights.UnitsOptions` and :class:`~exporters.texture.PaletteOptions`)

    Within one export the mesh is built once, keyed by those frozen option groups, and shared by
    the formats that need it.
    """
    specs = tuple(options.spec(cls) for cls in (MeshOptions, HeightOptions, UnitsOptions, PaletteOptions))
    return memoized(island, ("mesh", *specs), lambda: _build_mesh(island, *specs))


def _build_mesh(island, mesh: MeshOptions, heights: HeightOptions, units: UnitsOptions,
                colours: PaletteOptions) -> IslandMesh:
    height = elevation_to_metres(island.elevation, heights)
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


def island_scene(island, options):
    """The island as a ``trimesh.Scene``: node ``Island`` (the solid, with its vertex colours and
    the biome texture's UVs) and, with ``options.sea``, node ``Sea``; metres, +Y up.

    The object to hand to trimesh's own exporters (OBJ, STL, PLY, ...) or to inspect from Python.
    """
    import trimesh

    scene = trimesh.Scene()
    scene.add_geometry(build_mesh(island, options).to_trimesh(), node_name="Island", geom_name="Island")
    if options.sea:
        scene.add_geometry(build_sea_surface(island, options).to_trimesh(), node_name="Sea", geom_name="Sea")
    return scene


def build_sea_surface(island, options) -> IslandMesh:
    """A flat square at sea level (0 m) over the whole canvas: 4 vertices, 2 triangles, facing up.

    Its ``vertex_colors`` are ``SEA_COLOR`` with alpha ``SEA_ALPHA``; its faces belong to no cell.
    """
    s = island.canvas_size
    xy = np.array([[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]])
    part = _Part(
        xy=xy,
        y=np.zeros(4),
        # Corners 0-1-2-3 run counter-clockwise in (x, y); reversed they face +Y (see _terraced_tops).
        faces=np.array([[0, 2, 1], [0, 3, 2]], dtype=np.int64),
        face_normals=np.array([0.0, 1.0, 0.0]),
        vertex_normals=np.array([0.0, 1.0, 0.0]),
        cell_of_vertex=np.full(4, -1, dtype=np.int64),
        cell_of_face=np.full(2, -1, dtype=np.int64),
        kind=TOP,
    )
    sea = np.array([*hex_to_rgb(SEA_COLOR)], dtype=np.float64) / 255.0
    mesh = _assemble(island, options.meters_per_unit, [part], np.empty((0, 3)))
    colors = np.tile(np.append(sea, SEA_ALPHA), (4, 1)).astype(np.float32)
    return IslandMesh(**{**mesh.__dict__, "vertex_colors": colors})


@dataclass
class _Part:
    """One piece of the mesh in canvas (x, y) plus height, before the pieces are concatenated.

    Normals may be given compactly: a (3,) row shared by every element, or ``(table, index)``
    meaning ``table[index]`` (one row per wall, gathered straight into the assembled mesh), so
    no part holds a (v, 3) copy of what is one vector per wall.
    """

    xy: np.ndarray  # (v, 2) canvas units
    y: np.ndarray  # (v,) metres
    faces: np.ndarray  # (f, 3) local vertex indices
    face_normals: object  # (f, 3) in the output frame (X, Y, Z), a (3,) row, or (table, index)
    vertex_normals: object  # (v, 3), a (3,) row, or (table, index)
    cell_of_vertex: np.ndarray  # (v,)
    cell_of_face: np.ndarray  # (f,)
    kind: int
    uv_xy: np.ndarray | None = None  # (v, 2) canvas point whose texture colour the vertex shows; None: xy


def _put(out: np.ndarray, value) -> None:
    """Write a compact :class:`_Part` normal (array, (3,) row or (table, index)) into ``out``."""
    if isinstance(value, tuple):
        table, index = value
        np.take(table, index, axis=0, out=out, mode="clip")
    else:
        out[...] = value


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


def _corner_levels(island, height: np.ndarray, base: float):
    """The distinct heights met at each corner's vertical line, as a sorted searchable list.

    Heights are replaced by their rank among all distinct heights, so ``(corner, height)`` pairs
    become exact integer keys that ``np.searchsorted`` can find.

    Returns
    -------
    keys : (L,) int64, ascending ``corner * n_ranks + rank``
    levels : (L,) float64, the height of each key
    n_ranks : int
    cell_rank : (n,) int64, the rank of every cell's height
    base_rank : int, the rank of the base height (0: it is the lowest)
    """
    border = _sorted_unique(island.edge_corners[island.edge_cells[:, 1] < 0].ravel())
    values, inverse = np.unique(np.append(height, base), return_inverse=True)
    cell_rank, base_rank = inverse[:-1], inverse[-1]
    n_ranks = len(values)
    keys = np.empty(len(island.polygon_corners) + len(border), dtype=np.int64)
    k = len(island.polygon_corners)
    np.multiply(island.polygon_corners, n_ranks, out=keys[:k])
    keys[:k] += np.repeat(cell_rank, island.polygon_sizes)
    np.multiply(border, n_ranks, out=keys[k:])
    keys[k:] += base_rank
    keys = _sorted_unique(keys)
    return keys, values[keys % n_ranks], n_ranks, cell_rank, base_rank


def _terraced_walls(island, height: np.ndarray, base: float) -> _Part:
    """Walls on every edge between cells of different height, and skirts on the canvas border."""
    corner_levels = _corner_levels(island, height, base)
    ec, owner, chains = _wall_chains(island, height, base, corner_levels)
    levels = corner_levels[1]
    del corner_levels
    return _walls(island, ec, owner, chains, levels)


def _wall_chains(island, height: np.ndarray, base: float, corner_levels):
    """The terraced walls: every edge between cells of different height, and the canvas border.

    Parameters
    ----------
    corner_levels : what :func:`_corner_levels` returns for these heights

    Returns
    -------
    ec : (w, 2) int64, the corners of each wall's edge
    owner : (w,) int64, the higher cell (on the border, the border cell: the base is lowest)
    chains : ``[(start0, stop0), (start1, stop1)]``, each (w,) int64: the levels (indices into
        ``corner_levels``'s ``levels``, bottom to top) on the wall's side at corner ``ec[:, 0]`` and
        at ``ec[:, 1]``; every chain ends at the owner's own height at that corner
    """
    a, b = island.edge_cells[:, 0], island.edge_cells[:, 1]
    on_border = b < 0
    hb = np.where(on_border, base, height[np.maximum(b, 0)])
    ha = height[a]
    keep = np.flatnonzero(ha != hb)
    ec, a, b, ha, hb = island.edge_corners[keep], a[keep], b[keep], ha[keep], hb[keep]
    del keep, on_border
    owner = np.where(ha > hb, a, b)  # the higher cell; on the border always a (base is lowest)
    del ha, hb

    keys, _, n_ranks, cell_rank, base_rank = corner_levels
    rank_a = cell_rank[a]
    rank_b = np.where(b < 0, base_rank, cell_rank[np.maximum(b, 0)])
    rank_lo, rank_hi = np.minimum(rank_a, rank_b), np.maximum(rank_a, rank_b)
    del rank_a, rank_b, a, b
    # Both cells of an edge touch both its corners, so both heights are levels of both corners.
    chains = []
    for c in (ec[:, 0], ec[:, 1]):
        at = c * n_ranks
        start = np.searchsorted(keys, at + rank_lo)
        stop = np.searchsorted(keys, at + rank_hi)
        stop += 1
        chains.append((start, stop))
    return ec, owner, chains


def _walls(island, ec: np.ndarray, owner: np.ndarray, chains, levels: np.ndarray) -> _Part:
    """Vertical walls, one per edge ``ec[w] = (c0, c1)``, owned by cell ``owner[w]``, with their
    own vertices (:func:`_wall_triangles`), outward normals and UVs inset towards the owner's site."""
    walls = _wall_triangles(island, ec, owner, chains)
    vwall = walls.vertex_wall
    y = levels[walls.level]
    walls.level = None  # dropped as soon as used: 112 MB each at a million cells
    xy = island.corners[walls.corner]
    walls.corner = None
    owner_v = owner[vwall]
    uv_xy = island.sites[owner_v]
    uv_xy -= xy
    uv_xy *= WALL_UV_INSET
    uv_xy += xy
    return _Part(
        xy=xy,
        y=y,
        faces=walls.faces,
        face_normals=(walls.outward, walls.face_wall),
        vertex_normals=(walls.outward, vwall),
        cell_of_vertex=owner_v,
        cell_of_face=owner[walls.face_wall],
        kind=WALL,
        uv_xy=uv_xy,
    )


@dataclass(eq=False)
class _WallTriangles:
    """The vertices and triangles of the walls, before any geometry is attached (fields may be
    set to None once used, to free them early).

    Attributes
    ----------
    vertex_wall : (v,) int64, the wall of every wall vertex (vertices wall by wall)
    level : (v,) int64, its level (index into the corner levels: a corner and a height)
    corner : (v,) int64, its Voronoi corner
    faces : (f, 3) int64, triangles over the wall vertices, facing out of the owner's prism
    face_wall : (f,) int64, the wall of every triangle
    outward : (w, 3) float64, every wall's unit outward normal in the output frame
    """

    vertex_wall: np.ndarray
    level: np.ndarray
    corner: np.ndarray
    faces: np.ndarray
    face_wall: np.ndarray
    outward: np.ndarray


def _wall_triangles(island, ec: np.ndarray, owner: np.ndarray, chains) -> _WallTriangles:
    """The vertices and triangles of vertical walls, one per edge ``ec[w] = (c0, c1)``, owned by
    cell ``owner[w]``.

    Each wall's side at corner ``c0`` carries the levels ``start0 .. stop0 - 1`` (ascending,
    bottom to top), its side at ``c1`` the levels ``start1 .. stop1 - 1``. The wall is the convex
    polygon of both sides; it is triangulated without slivers of zero area as two fans: every
    segment of side 0 to the bottom vertex of side 1, every segment of side 1 to the top of side 0
    (the diagonal bottom-1 / top-0 splits the rectangle into those two triangles).

    The wall's vertices are side 0 bottom to top, then side 1 bottom to top. Seen along the
    wall's horizontal direction ``d = c1 - c0`` (abscissa) and up (ordinate), every side-0 triangle
    runs clockwise and every side-1 triangle counter-clockwise, so which of them must be reversed
    to face outward follows from the wall alone, with no per-triangle cross product.
    """
    (s0, e0), (s1, e1) = chains
    n0, n1 = e0 - s0, e1 - s1
    del e0, e1
    per_wall = n0 + n1
    w_first = np.cumsum(per_wall) - per_wall
    n_walls = len(ec)
    n_v = int(per_wall.sum())

    # Per vertex: its wall, its place j in the wall, whether it is on side 0, its level and corner.
    vwall = np.repeat(np.arange(n_walls), per_wall)
    j = np.arange(n_v)
    j -= w_first[vwall]
    n0_v = n0[vwall]
    side0 = j < n0_v
    level = np.where(side0, s0[vwall] + j, s1[vwall] + (j - n0_v))
    corner = np.where(side0, ec[vwall, 0], ec[vwall, 1])
    # Lower vertex of each segment: side 0 below its top, side 1 below its top (the wall's last).
    seg0 = np.flatnonzero(side0 & (j < n0_v - 1))
    seg1 = np.flatnonzero(~side0 & (j < per_wall[vwall] - 1))
    del j, n0_v, side0
    wall_of_seg0, wall_of_seg1 = vwall[seg0], vwall[seg1]

    # Outward = horizontal, perpendicular to the edge, away from the owner's site. In the output
    # frame (X, Y, Z) = (x, h, y) the perpendicular of d = (dx, dy) is (dy, 0, -dx).
    p0, p1 = island.corners[ec[:, 0]], island.corners[ec[:, 1]]
    d = p1 - p0
    perp = np.column_stack([d[:, 1], -d[:, 0]])
    towards_site = np.einsum("ij,ij->i", perp, island.sites[owner] - p0)
    flip = towards_site > 0
    perp *= np.where(flip, -1.0, 1.0)[:, None] / np.linalg.norm(d, axis=1)[:, None]
    outward = np.column_stack([perp[:, 0], np.zeros(n_walls), perp[:, 1]])
    del p0, p1, d, perp, towards_site

    # Side-0 triangle (seg, seg + 1, bottom of side 1): its normal is +(dy, 0, -dx) * rise, so it
    # faces outward unless the outward normal was flipped; side-1 triangles (seg, seg + 1, top of
    # side 0) the other way round. A reversed triangle is (c, b, a).
    n_f0 = len(seg0)
    faces = np.empty((n_f0 + len(seg1), 3), dtype=np.int64)
    for rows, seg, wall, tip_shift, backwards in (
        (slice(0, n_f0), seg0, wall_of_seg0, 0, flip[wall_of_seg0]),
        (slice(n_f0, None), seg1, wall_of_seg1, -1, ~flip[wall_of_seg1]),
    ):
        tip = w_first[wall] + n0[wall]
        if tip_shift:
            tip += tip_shift
        out = faces[rows]
        out[:, 0] = np.where(backwards, tip, seg)
        np.add(seg, 1, out=out[:, 1])
        out[:, 2] = np.where(backwards, seg, tip)
        del tip, backwards
    face_wall = np.concatenate([wall_of_seg0, wall_of_seg1])
    return _WallTriangles(vwall, level, corner, faces, face_wall, outward)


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


def _compact_normals(values: list, rows: list[slice], total: int):
    """The normals of all parts as one :class:`_Gathered` (when every part gives them compactly:
    a (3,) row or ``(table, index)``), else as one (total, 3) float64 array."""
    if total >= 2**31 or any(isinstance(v, np.ndarray) and v.ndim == 2 for v in values):
        out = np.empty((total, 3))
        for value, r in zip(values, rows):
            _put(out[r], value)
        return out
    tables, index = [], np.empty(total, dtype=np.int32)
    at = 0
    for value, r in zip(values, rows):
        if isinstance(value, tuple):
            table, local = value
            np.add(local, at, out=index[r], casting="unsafe")
        else:
            table = np.asarray(value, dtype=np.float64).reshape(1, 3)
            index[r] = at
        tables.append(np.asarray(table, dtype=np.float64))
        at += len(table)
    return _Gathered(np.concatenate(tables), index)


def _color_table(cell_colors: np.ndarray) -> np.ndarray:
    """(n + 1, 4) float32 sRGBA: every cell's colour, then the bottom cap's (``BASE_COLOR``) in
    the last row, so ``table[cell]`` colours a vertex and ``table[-1]`` one of no cell."""
    base_rgb = np.array(hex_to_rgb(BASE_COLOR)) / 255.0
    table = np.ones((len(cell_colors) + 1, 4), dtype=np.float32)
    table[:-1, :3] = np.asarray(cell_colors, dtype=np.float64).reshape(-1, 3)
    table[-1, :3] = base_rgb
    return table


def _assemble(island, mpu: float, parts: list[_Part], cell_colors: np.ndarray) -> IslandMesh:
    """Concatenate the parts, move them into the output frame and attach colours and UVs.

    Each output array is allocated once and filled part by part, and each part's arrays are
    dropped as soon as they are copied, so the build never holds two copies of the mesh.
    """
    s = island.canvas_size
    counts = [len(p.y) for p in parts]
    face_counts = [len(p.faces) for p in parts]
    nv, nf = sum(counts), sum(face_counts)
    v_at = np.cumsum([0, *counts])
    f_at = np.cumsum([0, *face_counts])
    rows = [slice(int(v_at[i]), int(v_at[i + 1])) for i in range(len(parts))]
    face_rows = [slice(int(f_at[i]), int(f_at[i + 1])) for i in range(len(parts))]

    vertices = np.empty((nv, 3))
    uv = np.empty((nv, 2))
    for p, r in zip(parts, rows):
        for out_col, in_col in ((0, 0), (2, 1)):
            np.subtract(p.xy[:, in_col], s / 2, out=vertices[r, out_col])
            vertices[r, out_col] *= mpu
        vertices[r, 1] = p.y
        np.divide(p.xy if p.uv_xy is None else p.uv_xy, s, out=uv[r])
        p.xy = p.y = p.uv_xy = None
    faces = np.empty((nf, 3), dtype=np.int64)
    for p, r, fr in zip(parts, rows, face_rows):
        np.add(p.faces, r.start, out=faces[fr])
        p.faces = None
    face_normals = _compact_normals([p.face_normals for p in parts], face_rows, nf)
    vertex_normals = _compact_normals([p.vertex_normals for p in parts], rows, nv)
    for p in parts:
        p.face_normals = p.vertex_normals = None
    cell_of_face = np.empty(nf, dtype=np.int64)
    face_kind = np.empty(nf, dtype=np.int8)
    for p, fr in zip(parts, face_rows):
        cell_of_face[fr] = p.cell_of_face
        face_kind[fr] = p.kind
        p.cell_of_face = None
    cell_of_vertex = np.empty(nv, dtype=np.int64)
    for p, r in zip(parts, rows):
        cell_of_vertex[r] = p.cell_of_vertex
        p.cell_of_vertex = None
    table = _color_table(cell_colors)
    if len(cell_colors) and nv < 2**31:
        index = cell_of_vertex.astype(np.int32)
        index[index < 0] = len(table) - 1
        colors = _Gathered(table, index)
    else:
        colors = np.ones((nv, 4), dtype=np.float32)
        if len(cell_colors):
            np.take(table, np.where(cell_of_vertex >= 0, cell_of_vertex, len(table) - 1), axis=0, out=colors,
                    mode="clip")
    return IslandMesh(
        vertices=vertices,
        faces=faces,
        face_normals=face_normals,
        vertex_normals=vertex_normals,
        vertex_colors=colors,
        uv=uv,
        cell_of_face=cell_of_face,
        cell_of_vertex=cell_of_vertex,
        face_kind=face_kind,
    )
