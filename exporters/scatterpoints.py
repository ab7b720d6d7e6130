"""Scatter placements: seeded Poisson-disc points per species, thinned to per-biome densities, with z on the exported terrain surface.

A shared product (``"scatter"``), not a format: the ``scatter`` format (CSV, JSON, density masks,
an instanced glb) and the USD asset's ``PointInstancer`` (``--usd-scatter``) read the same
:class:`Placements`, so every file holds the same points.

How points are made, per species (each with its own random stream, derived from the island's seed
and the species' name, so adding a species or changing one's rules never moves another's):

1. **Poisson-disc dart throwing on a grid** (:func:`poisson_disc`): the plane is cut into square
   grid cells of side ``r / sqrt(2)``, so a cell holds at most one point; each round throws one
   dart into every empty active cell, in 9 phases (cells ``(i mod 3, j mod 3)``) so that the darts
   of one phase are at least ``r`` apart and only need checking against points already placed in
   the 5 x 5 cells around them. All of it whole-array numpy, no Python loop over points. ``r`` is
   the species' ``spacing``, or larger where its densities are low (a sparser pattern is cheaper
   and still keeps every pair at least ``spacing`` apart).
2. **Thinning** to the configured density of the biome under each point (per hectare of land):
   a point is kept with probability ``density / base``, ``base`` the measured density of the
   Poisson-disc pattern; removing points keeps the minimum distance.
3. **Rules**, at the point: not in the sea, a lake or a river; height above sea level
   (``min_height``..``max_height``, m) and slope (``max_slope``, deg) of the terrain surface;
   distance to freshwater (rivers and lakes, ``min_water_distance``, m) and to the sea
   (``min_coast_distance``..``max_coast_distance``, m), on a raster of ``scatter_raster_size``
   pixels a side (distances are good to about one pixel, 1500 m / 1024 px = 1.5 m by default).

Heights: ``z`` is the height of the 3D formats' terrain surface at (x, y): on the ``smooth`` mesh
the triangle of the cell's fan (site and two corners) under the point, interpolated linearly,
exactly as the glTF and USD meshes draw it; on the ``terraced`` mesh the cell's terrace top. The
slope rule reads the slope of the smooth surface's triangle under the point in both styles
(terrace tops are flat by construction).

Frame: metres, right-handed, **+Z up**: ``x = (canvas x - S/2) * meters_per_unit`` (east),
``y = (S/2 - canvas y) * meters_per_unit`` (north; canvas y runs down), ``z`` the height above sea
level; origin at the canvas centre at sea level. This is the frame Blender shows the glb in; the
glTF mesh's own (+Y up) position of a point is ``(x, z, -y)``. ``yaw`` is degrees counter-clockwise
about +Z seen from above, in [0, 360); ``scale`` a uniform factor on the species' placeholder.
"""
from __future__ import annotations

import math
import tomllib
import zlib
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from islandkit.biomes import ALL_BIOMES, BIOME_IDS
from islandkit.formats import shared
from islandkit.options import ExportOptions, OptionSpec, option
from islandkit.settings import ExportOptionError, Settings, setting

from .heights import HeightOptions, UnitsOptions, elevation_to_metres
from .mesh.terrain import MeshOptions

__all__ = ["Species", "SPECIES", "SHAPES", "ScatterOptions", "Placements", "scatter_points", "species_table",
           "poisson_disc", "surface_fans", "surface_at", "mask_suffix"]

#: Placeholder shapes (:mod:`exporters.scatter` builds one small mesh per shape).
SHAPES = ("cone", "round", "palm", "bush", "tuft", "rock")
# The patterns of poisson_disc hold about 0.6 / r^2 points per m^2 (measured: 0.599 on a 700 x 700
# grid); thinning keeps a share of them, never more than _MAX_FILL of that (see Species.check).
_SATURATION = 0.6
_MAX_FILL = 0.6


@dataclass(frozen=True)
class Species(Settings):
    """One kind of scattered object and its placement rules (a table of ``--scatter-rules`` FILE.toml)."""

    error = ExportOptionError

    name: str = setting("rock", "species name, the table's name in a rules file (letters, digits, _ and -)")
    shape: str = setting("rock", "placeholder mesh shape", choices=SHAPES)
    density: str = setting("", "per-biome density: 'biome=per hectare' pairs, comma separated "
                           "(biome names from the biome table, ids allowed)")
    spacing: float = setting(2.0, "least distance between two of this species", low=0.05, high=1000.0, unit="m")
    max_slope: float = setting(90.0, "steepest terrain slope it stands on", low=0.0, high=90.0, unit="deg")
    min_height: float = setting(0.0, "lowest height above sea level", low=-1e6, high=1e6, unit="m")
    max_height: float = setting(1e6, "highest height above sea level", low=-1e6, high=1e6, unit="m")
    min_water_distance: float = setting(0.0, "least distance to a river or lake", low=0.0, high=1e6, unit="m")
    min_coast_distance: float = setting(0.0, "least distance to the sea", low=0.0, high=1e6, unit="m")
    max_coast_distance: float = setting(1e7, "greatest distance to the sea", low=0.0, high=1e7, unit="m")
    min_scale: float = setting(0.8, "smallest scale factor", low=0.01, high=100.0)
    max_scale: float = setting(1.2, "largest scale factor", low=0.01, high=100.0)
    height: float = setting(1.0, "placeholder height at scale 1", low=0.01, high=1000.0, unit="m")
    color: str = setting("#808080", "placeholder colour, sRGB #rrggbb")

    def check(self) -> None:
        if not self.name or not all(c.isalnum() or c in "_-" for c in self.name) or not self.name[0].isalpha():
            raise self.error(f"scatter species {self.name!r}: a name is a letter then letters, digits, _ or -")
        if self.min_height > self.max_height:
            raise self.error(f"scatter species {self.name!r}: min_height {self.min_height:g} m is above "
                             f"max_height {self.max_height:g} m")
        if self.min_coast_distance > self.max_coast_distance:
            raise self.error(f"scatter species {self.name!r}: min_coast_distance is above max_coast_distance")
        if self.min_scale > self.max_scale:
            raise self.error(f"scatter species {self.name!r}: min_scale is above max_scale")
        if len(self.color) != 7 or self.color[0] != "#" or any(c not in "0123456789abcdefABCDEF" for c in self.color[1:]):
            raise self.error(f"scatter species {self.name!r}: color = {self.color!r}: must be #rrggbb")
        limit = _MAX_FILL * _SATURATION / self.spacing ** 2 * 1e4
        for biome, per_ha in self.densities().items():
            if per_ha > limit:
                raise self.error(f"scatter species {self.name!r}: density {per_ha:g} per ha in "
                                 f"{ALL_BIOMES[biome].name!r} is more than {limit:.4g} per ha, what a spacing of "
                                 f"{self.spacing:g} m allows; lower it or the spacing")

    def densities(self) -> dict[int, float]:
        """Biome id -> placements per hectare (biomes not named: 0)."""
        out: dict[int, float] = {}
        for pair in filter(None, (p.strip() for p in self.density.split(","))):
            key, sep, value = pair.rpartition("=")
            key = key.strip()
            biome = int(key) if key.isdigit() else BIOME_IDS.get(key)
            try:
                per_ha = float(value) if sep else float("nan")
            except ValueError:
                per_ha = float("nan")
            if biome is None or not 0 <= biome < len(ALL_BIOMES):
                raise self.error(f"scatter species {self.name!r}: unknown biome {key!r} in density; biomes: "
                                 + ", ".join(b.name for b in ALL_BIOMES))
            if not (math.isfinite(per_ha) and per_ha >= 0):
                raise self.error(f"scatter species {self.name!r}: density {pair!r}: must be 'biome=N' with N "
                                 f"a number of placements per hectare, 0 or more")
            out[biome] = per_ha
        return out


def _density(**per_ha: float) -> str:
    return ",".join(f"{name.replace('_', ' ')}={value:g}" for name, value in per_ha.items())


#: The built-in species. Densities are per hectare of each biome, roughly what a game forest or
#: meadow shows (a real temperate forest has 300-1000 stems of trees per hectare).
SPECIES: tuple[Species, ...] = (
    Species("conifer", "cone", _density(taiga=300, temperate_rainforest=120, temperate_forest=80, alpine=40,
                                        tundra=8, temperate_seasonal_forest=40),
            spacing=3.0, max_slope=35.0, min_height=1.0, min_water_distance=2.0, min_coast_distance=15.0,
            height=12.0, color="#2f5d3a"),
    Species("broadleaf", "round", _density(temperate_forest=180, temperate_seasonal_forest=180,
                                           temperate_rainforest=150, tropical_seasonal_forest=150,
                                           tropical_rainforest=220, savanna=12, grassland=6, marsh=20, shrubland=8),
            spacing=4.0, max_slope=30.0, min_height=0.5, min_water_distance=1.5, min_coast_distance=8.0,
            height=10.0, color="#4f8a3c"),
    Species("palm", "palm", _density(beach=30, tropical_rainforest=30, tropical_seasonal_forest=25, savanna=8,
                                     subtropical_desert=2),
            spacing=4.0, max_slope=20.0, min_height=0.3, max_height=80.0, min_water_distance=1.0,
            max_coast_distance=250.0, height=8.0, color="#7a9a3a"),
    Species("shrub", "bush", _density(shrubland=600, savanna=150, grassland=80, temperate_grassland=120,
                                      tundra=120, desert=15, cold_desert=30, subtropical_desert=25, temperate_forest=120,
                                      temperate_seasonal_forest=120, temperate_rainforest=100, taiga=80, marsh=120,
                                      alpine=60, tropical_seasonal_forest=100, tropical_rainforest=100),
            spacing=1.5, max_slope=40.0, min_height=0.3, min_water_distance=0.5, height=1.5, color="#6b7f3a"),
    Species("grass", "tuft", _density(grassland=1200, temperate_grassland=1200, savanna=900, marsh=800,
                                      tundra=300, shrubland=300, temperate_forest=150, temperate_seasonal_forest=150,
                                      beach=40),
            spacing=1.0, max_slope=45.0, min_height=0.2, height=0.5, min_scale=0.6, max_scale=1.4,
            color="#8fb34a"),
    Species("rock", "rock", _density(bare_rock=250, alpine=120, snow=20, glacier=5, tundra=30, cold_desert=50,
                                     desert=40, subtropical_desert=40, beach=10, grassland=6, temperate_grassland=6,
                                     shrubland=10, temperate_forest=6, temperate_seasonal_forest=6, taiga=8),
            spacing=2.5, max_slope=90.0, min_height=-1e6, min_scale=0.5, max_scale=2.0, height=1.0,
            color="#8a8580"),
)


@dataclass(frozen=True)
class ScatterOptions(OptionSpec):
    """What the scatter format (and the usd format's ``usd_scatter``) places."""

    scatter_species: str = option(",".join(s.name for s in SPECIES),
                                  "species to place (built-in: " + ", ".join(s.name for s in SPECIES)
                                  + "; or any a rules file defines)", repeatable=True, metavar="NAMES")
    scatter_density: float = option(1.0, "multiply every species' densities by this", low=0.0, high=100.0,
                                    metavar="F")
    scatter_rules: str = option("", "TOML file of species rules: a [NAME] table per species, changing a "
                                "built-in one or adding one (keys: the Species fields)", metavar="FILE.toml")
    scatter_max: int = option(1_000_000, "most placements, all species together: beyond, every density is "
                              "scaled down to fit (the JSON's density_factor)", low=0, high=50_000_000, metavar="N")
    scatter_raster_size: int = option(1024, "side in pixels of the raster the water and coast distances "
                                      "and the density masks are measured on", low=16, high=8192, metavar="PX")

    def check(self) -> None:
        species_table(self)

    def file_suffixes(self, options, declared: tuple[str, ...]) -> tuple[str, ...]:
        # The scatter format writes a density mask per species, named after it.
        if ".scatter.csv" not in declared:
            return ()
        return tuple(mask_suffix(sp.name) for sp in species_table(self))


def mask_suffix(species_name: str) -> str:
    """What follows NAME in a species' density mask: ``.scatter.conifer.png``."""
    return f".scatter.{species_name}.png"


def species_table(options: ScatterOptions) -> tuple[Species, ...]:
    """The species ``options`` asks for, built-ins changed by its rules file, in the order asked."""
    table = {s.name: s for s in SPECIES}
    if options.scatter_rules:
        from islandkit.limits import MAX_TOML_BYTES
        from islandkit.userfiles import UserFileError, read_capped

        path = Path(options.scatter_rules)
        try:
            # As a config file is read: a regular file only (a FIFO or device would block or never end), capped.
            data = tomllib.loads(read_capped(path, MAX_TOML_BYTES, "scatter_rules file").decode("utf-8"))
        except UserFileError as exc:
            raise ExportOptionError(str(exc)) from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, RecursionError) as exc:
            raise ExportOptionError(f"scatter_rules = {str(path)!r}: not a TOML file ({exc})") from None
        known = {f.name for f in fields(Species)} - {"name"}
        for name, rules in data.items():
            if not isinstance(rules, dict):
                raise ExportOptionError(f"scatter_rules {str(path)!r}: {name!r} must be a [table] of species rules")
            rules = dict(rules)
            if isinstance(rules.get("density"), dict):
                rules["density"] = ",".join(f"{k}={v}" for k, v in rules["density"].items())
            unknown = sorted(set(rules) - known)
            if unknown:
                raise ExportOptionError(f"scatter_rules {str(path)!r}: [{name}] has unknown key {unknown[0]!r}; "
                                        f"allowed: {', '.join(sorted(known))}")
            base = table.get(name, Species(name=name) if isinstance(name, str) and name[:1].isalpha() else None)
            if base is None:
                raise ExportOptionError(f"scatter_rules {str(path)!r}: [{name}]: a species name starts with a letter")
            try:
                table[name] = replace(base, name=name, **rules)
            except ExportOptionError as exc:
                detail = str(exc).removeprefix(f"scatter species {name!r}: ")
                raise ExportOptionError(f"scatter_rules {str(path)!r}: [{name}] {detail}") from None
    names = [n.strip() for n in options.scatter_species.split(",") if n.strip()]
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ExportOptionError(f"scatter_species: unknown species {unknown[0]!r}; known: {', '.join(table)}")
    return tuple(table[n] for n in dict.fromkeys(names))


@dataclass(frozen=True, eq=False)
class Placements:
    """Every placement of one export, species by species (each species' rows together, in its order).

    Attributes
    ----------
    species : the :class:`Species` placed, in order; ``species_index`` points into it
    species_index : (n,) int32
    xyz : (n, 3) float64, metres, the +Z-up frame of the module docstring
    yaw : (n,) float64, degrees in [0, 360)
    scale : (n,) float64
    biome : (n,) uint8, biome id of the cell under the point
    cell : (n,) int64, the cell under the point
    density_factor : the factor the densities were multiplied by (``scatter_density``, lowered if
        the placements would pass ``scatter_max``)
    eligible_area : (len(species), n_biomes) float64, m² where each species may stand per biome
        (land of that biome passing its rules, measured on the raster): the area the densities refer to
    raster : (size, size) float32 per species: placements per hectare each raster pixel allows
        (density x rules), what the density masks show
    """

    species: tuple
    species_index: np.ndarray
    xyz: np.ndarray
    yaw: np.ndarray
    scale: np.ndarray
    biome: np.ndarray
    cell: np.ndarray
    density_factor: float
    eligible_area: np.ndarray
    raster: tuple

    def __len__(self) -> int:
        return len(self.species_index)

    def counts(self) -> np.ndarray:
        """(len(species),) int64: placements per species."""
        return np.bincount(self.species_index, minlength=len(self.species))


def scatter_points(island, options) -> Placements:
    """The placements of ``island`` for these export options, computed once per export."""
    return shared(island, "scatter", _scatter, options, (ScatterOptions, MeshOptions, HeightOptions, UnitsOptions))


# -- Poisson-disc sampling --------------------------------------------------------------------------

_NEIGHBOURS = np.array([(di, dj) for di in range(-2, 3) for dj in range(-2, 3)
                        if (di, dj) != (0, 0) and abs(di) + abs(dj) < 4], dtype=np.int64)


def poisson_disc(active: np.ndarray, cell: float, rng: np.random.Generator, *, rounds: int = 12,
                 origin: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Points at least ``cell * sqrt(2)`` apart, thrown into the ``active`` cells of a square grid.

    Parameters
    ----------
    active : (rows, cols) bool, the grid cells that may hold a point
    cell : grid cell side; the minimum distance is ``r = cell * sqrt(2)``
    rng : the random stream (the result is a pure function of it and the arguments)
    rounds : darts per empty cell at most (a cell is dropped after 4 failures in a row); 12 fill the
        plane to about 0.6 points per r² (a maximal pattern holds about 0.68)
    origin : (x, y) of the grid's corner ``[0, 0]``; row i spans y in ``origin[1] + [i, i + 1) * cell``

    Returns
    -------
    points : (k, 2) float64, x and y, in row-major order of their grid cells
    """
    rows, cols = active.shape
    r2 = 2.0 * cell * cell
    width = cols + 4
    # Padded by 2 cells each side, so neighbour lookups need no bounds checks; flat indices.
    px = np.full((rows + 4) * width, np.nan)
    py = np.full((rows + 4) * width, np.nan)
    offsets = _NEIGHBOURS[:, 0] * width + _NEIGHBOURS[:, 1]
    ai, aj = np.nonzero(active)
    # The cells of each phase, still empty and still worth a dart: a cell whose darts failed
    # ``give_up`` times in a row is nearly covered by its neighbours' discs and is dropped.
    phases = []
    for a in range(3):
        for b in range(3):
            sel = (ai % 3 == a) & (aj % 3 == b)
            phases.append([ai[sel], aj[sel], np.zeros(int(sel.sum()), dtype=np.int8)])
    give_up = 4
    for _ in range(rounds):
        live = False
        for phase in phases:
            ii, jj, fails = phase
            if len(ii) == 0:
                continue
            live = True
            x = (jj + rng.random(len(jj))) * cell
            y = (ii + rng.random(len(ii))) * cell
            at = (ii + 2) * width + jj + 2
            ok = np.ones(len(ii), dtype=bool)
            # Darts of one phase are 3 cells apart (>= 2 cells between them, > r): only the points
            # already placed can be too close. The (+-2, +-2) cells are farther than r: skipped.
            for off in offsets.tolist():
                nx = px[at + off]
                ok &= ~((nx - x) ** 2 + (py[at + off] - y) ** 2 < r2)  # NaN (empty) compares False
            px[at[ok]] = x[ok]
            py[at[ok]] = y[ok]
            fails = np.where(ok, 0, fails + 1).astype(np.int8)
            stay = ~ok & (fails < give_up)
            phase[:] = [ii[stay], jj[stay], fails[stay]]
        if not live:
            break
    px = px.reshape(rows + 4, width)
    py = py.reshape(rows + 4, width)
    keep = ~np.isnan(px[2:-2, 2:-2])
    return np.column_stack([px[2:-2, 2:-2][keep] + origin[0], py[2:-2, 2:-2][keep] + origin[1]])


# -- the terrain surface ----------------------------------------------------------------------------


def surface_fans(island, height: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`surface_at` looks points up in, built once per island and height.

    Returns
    -------
    corner_height : (n_corners,) float64, metres: the smooth mesh's corner heights, the mean
        height of the cells around each corner (as :mod:`exporters.mesh.terrain` builds them)
    key : (len(polygon_corners),) float64, sorted: ``cell * 7 + angle`` of each corner slot about
        its cell's site, measured counter-clockwise from the cell's first corner
    """
    pc = island.polygon_corners
    corners = island.corners
    m = len(corners)
    owner = np.repeat(np.arange(island.n_cells), island.polygon_sizes)
    corner_h = np.bincount(pc, weights=height[owner], minlength=m) / np.maximum(np.bincount(pc, minlength=m), 1)
    # A cell's corners run counter-clockwise around its site, so their angles measured from the
    # first corner increase along the list; with the cell id added (angles are below 7), one
    # sorted key over every cell's corners finds a point's fan triangle with one searchsorted.
    rel = np.arctan2(*(corners[pc] - island.sites[owner])[:, ::-1].T)
    rel = np.mod(rel - rel[island.polygon_offsets[:-1]][owner], 2 * np.pi)
    return corner_h, owner * 7.0 + rel


def surface_at(island, cells: np.ndarray, xy: np.ndarray, height: np.ndarray, meters_per_unit: float,
               style: str, fans: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Height and slope of the terrain surface at canvas points ``xy`` lying in ``cells``.

    Parameters
    ----------
    cells : (k,) int64, the cell each point lies in (its nearest site)
    xy : (k, 2) float64, canvas units
    height : (n_cells,) float64, metres (:func:`~exporters.heights.elevation_to_metres`)
    style : ``"smooth"`` (the site-to-corner fans of :mod:`exporters.mesh.terrain`) or ``"terraced"``
    fans : :func:`surface_fans` of the island and ``height``, when already made

    Returns
    -------
    z : (k,) float64, metres: the mesh's surface at the point
    slope : (k,) float64, degrees: of the smooth fan triangle under the point
    """
    pc = island.polygon_corners
    offsets = island.polygon_offsets
    sizes = island.polygon_sizes
    corners = island.corners
    corner_h, key = surface_fans(island, height) if fans is None else fans
    # The fan triangle (site, corner j, corner j + 1) holding the point: the last corner whose
    # angle about the site is at most the point's.
    s = island.sites[cells]
    d = xy - s
    start = offsets[cells]
    size = sizes[cells]
    first = corners[pc[start]] - s
    theta = np.mod(np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(first[:, 1], first[:, 0]), 2 * np.pi)
    at = np.searchsorted(key, cells * 7.0 + theta, side="right") - 1
    slot = np.clip(at - start, 0, size - 1)
    ia = pc[start + slot]
    ib = pc[start + (slot + 1) % size]
    a = corners[ia] - s
    b = corners[ib] - s
    det = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    safe = np.where(det == 0, 1.0, det)
    wa = (d[:, 0] * b[:, 1] - d[:, 1] * b[:, 0]) / safe
    wb = (a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]) / safe
    wa, wb = np.clip(wa, 0, 1), np.clip(wb, 0, 1)
    hs, ha, hb = height[cells], corner_h[ia], corner_h[ib]
    smooth_z = hs + wa * (ha - hs) + wb * (hb - hs)
    # Slope of the triangle: |grad z| with the plane through the three points (metres both ways).
    gx = ((ha - hs) * b[:, 1] - (hb - hs) * a[:, 1]) / (safe * meters_per_unit)
    gy = ((hb - hs) * a[:, 0] - (ha - hs) * b[:, 0]) / (safe * meters_per_unit)
    slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    z = smooth_z if style == "smooth" else hs.astype(np.float64)
    return z, slope


# -- the placements ---------------------------------------------------------------------------------


def _species_rng(seed: int, name: str) -> np.random.Generator:
    key = (1 << 32) + zlib.crc32(("scatter:" + name).encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(key,)))


def _rasters(island, size: int, meters_per_unit: float):
    """Cell of every pixel, and distances (m) from every pixel to freshwater and to the sea."""
    from scipy.ndimage import distance_transform_edt

    from .raster import TextureOptions
    from .water import water_coverage

    view = ExportOptions(specs=(TextureOptions, UnitsOptions), texture_size=size, meters_per_unit=meters_per_unit)
    from .raster import texture_cells

    cells = texture_cells(island, view.spec(TextureOptions))
    rivers, lakes = water_coverage(island, view)
    sea = ~np.asarray(island.is_land)[cells]
    fresh = lakes | (rivers >= 128)
    pixel = island.canvas_size / size * meters_per_unit
    to_fresh = distance_transform_edt(~fresh) * pixel if fresh.any() else np.full((size, size), np.inf)
    to_sea = distance_transform_edt(~sea) * pixel if sea.any() else np.full((size, size), np.inf)
    return cells, sea | fresh, to_fresh, to_sea


def _pattern(where: np.ndarray, side: float, r: float, rng) -> tuple[np.ndarray, float]:
    """A Poisson-disc pattern of spacing ``r`` over the raster pixels ``where``.

    Parameters
    ----------
    where : (size, size) bool, raster pixels (row = canvas y) to cover
    side : the canvas side in metres
    r : least distance between points, metres

    Returns
    -------
    points : (k, 2) float64, metres from the canvas corner (x right, y down), inside the canvas
    base : the pattern's density (points per m²) away from its edges
    """
    from scipy.ndimage import binary_dilation

    size = where.shape[0]
    cell = r / math.sqrt(2.0)
    n = max(1, int(math.ceil(side / cell)))
    centre = np.minimum(((np.arange(n) + 0.5) * cell / side * size).astype(np.int64), size - 1)
    # Only the grid rows and columns over the pixels, plus 3 cells around them: the eligible
    # land lies inside the pattern (a pattern's edge is denser: no neighbours beyond it).
    rows = np.nonzero(where.any(axis=1)[centre])[0]
    cols = np.nonzero(where.any(axis=0)[centre])[0]
    if len(rows) == 0 or len(cols) == 0:
        return np.zeros((0, 2)), 1.0
    r0, r1 = max(rows[0] - 3, 0), min(rows[-1] + 4, n)
    c0, c1 = max(cols[0] - 3, 0), min(cols[-1] + 4, n)
    active = where[np.ix_(centre[r0:r1], centre[c0:c1])]
    grown = binary_dilation(active, iterations=3)
    if not grown.any():  # the pixels lie between grid-cell centres (a grid coarser than the raster)
        return np.zeros((0, 2)), 1.0
    points = poisson_disc(grown, cell, rng, origin=(c0 * cell, r0 * cell))
    # The density where the whole 5 x 5 neighbourhood of a grid cell is in the pattern.
    interior = ~binary_dilation(~np.pad(grown, 2), structure=np.ones((5, 5), bool))[2:-2, 2:-2]
    gi = np.clip(((points[:, 1] / cell) - r0).astype(np.int64), 0, r1 - r0 - 1)
    gj = np.clip(((points[:, 0] / cell) - c0).astype(np.int64), 0, c1 - c0 - 1)
    if interior.sum() >= 25:
        base = interior[gi, gj].sum() / (interior.sum() * cell * cell)
    else:
        base = max(len(points), 1) / (grown.sum() * cell * cell)
    inside = (points[:, 0] < side) & (points[:, 1] < side)
    return points[inside], float(base)


def _scatter(island, options) -> Placements:
    scatter = options.spec(ScatterOptions)
    mesh = options.spec(MeshOptions)
    heights = options.spec(HeightOptions)
    mpu = options.spec(UnitsOptions).meters_per_unit
    species = species_table(scatter)
    n_biomes = len(ALL_BIOMES)
    size = scatter.scatter_raster_size
    side = island.canvas_size * mpu
    height = elevation_to_metres(island.elevation, heights)
    pix_cells, wet, to_fresh, to_sea = _rasters(island, size, mpu)
    pix_biome = np.asarray(island.biome)[pix_cells]
    pixel_area = (side / size) ** 2
    # The raster's pixel centres, for the per-pixel rules the masks and eligible areas show.
    centres = (np.arange(size) + 0.5) * (island.canvas_size / size)
    gx, gy = np.meshgrid(centres, centres)
    fans = surface_fans(island, height)
    pix_z = np.empty((size, size))
    pix_slope = np.empty((size, size))
    for lo in range(0, size, 128):  # bands of rows: a few MB of temporaries at a time
        hi = min(lo + 128, size)
        band = np.column_stack([gx[lo:hi].ravel(), gy[lo:hi].ravel()])
        z, slope = surface_at(island, pix_cells[lo:hi].ravel().astype(np.int64), band, height, mpu,
                              mesh.mesh_style, fans)
        pix_z[lo:hi], pix_slope[lo:hi] = z.reshape(hi - lo, size), slope.reshape(hi - lo, size)
    del gx, gy

    def allowed(sp, z, slope, fresh, sea, is_wet):
        return (~is_wet & (slope <= sp.max_slope) & (z >= sp.min_height) & (z <= sp.max_height)
                & (fresh >= sp.min_water_distance) & (sea >= sp.min_coast_distance) & (sea <= sp.max_coast_distance))

    tables = []
    for sp in species:
        t = np.zeros(n_biomes)
        for b, v in sp.densities().items():
            t[b] = v
        tables.append(t)
    masks = [allowed(sp, pix_z, pix_slope, to_fresh, to_sea, wet) for sp in species]
    eligible = np.array([np.bincount(pix_biome[m], minlength=n_biomes) * pixel_area for m in masks])
    expected = float(sum((eligible[k] * tables[k]).sum() / 1e4 for k in range(len(species)))) * scatter.scatter_density
    factor = scatter.scatter_density
    # A huge canvas must not fill the disk: at most scatter_max placements are expected (the
    # thinning is random, so the count itself may pass it by a few hundred).
    if expected > scatter.scatter_max:
        factor *= scatter.scatter_max / expected

    from scipy.spatial import cKDTree

    tree = cKDTree(island.sites)
    cell_biome = np.asarray(island.biome)
    out = {k: [] for k in ("species", "xyz", "yaw", "scale", "biome", "cell")}
    rasters = []
    for k, sp in enumerate(species):
        per_ha = tables[k] * factor
        rasters.append(np.where(masks[k], per_ha[pix_biome], 0.0).astype(np.float32))
        peak = float(per_ha.max()) if per_ha.size else 0.0
        if peak <= 0 or not masks[k].any():
            continue
        rng = _species_rng(island.seed, sp.name)
        # One pattern per density level, about twice as dense as that level needs (never closer
        # than the spacing), over the pixels of the biomes at that level only: the work is about
        # proportional to the points kept, not to the densest biome's density over all the land.
        want = rasters[k] > 0
        chunks = []
        for level in np.unique(per_ha[per_ha > 0]):
            where = want & (per_ha[pix_biome] == level)
            if not where.any():
                continue
            r = max(sp.spacing, math.sqrt(_SATURATION / (2.0 * level / 1e4)))
            points, base = _pattern(where, side, r, rng)
            _, near = tree.query(points / mpu, workers=1)
            # Each biome's points come from its own level's pattern (the pattern reaches a few
            # cells past its biomes' pixels), thinned to its density.
            keep = (per_ha[cell_biome[near]] == level) & (rng.random(len(points)) * base * 1e4 < level)
            chunks.append((points[keep], near[keep].astype(np.int64)))
        points = np.concatenate([c[0] for c in chunks]) if chunks else np.zeros((0, 2))
        near = np.concatenate([c[1] for c in chunks]) if chunks else np.zeros(0, dtype=np.int64)
        # Patterns of two levels meet at biome borders: drop the later point of any pair closer
        # than the spacing there (a few, along the borders).
        if len(chunks) > 1 and len(points) > 1:
            pairs = cKDTree(points).query_pairs(sp.spacing, output_type="ndarray")
            if len(pairs):
                drop = np.zeros(len(points), dtype=bool)
                for i, j in pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))].tolist():
                    if not drop[i]:
                        drop[j] = True
                points, near = points[~drop], near[~drop]
        yaw = rng.random(len(points)) * 360.0
        scale = sp.min_scale + rng.random(len(points)) * (sp.max_scale - sp.min_scale)
        canvas_xy = points / mpu
        biome = cell_biome[near]
        z, slope = surface_at(island, near, canvas_xy, height, mpu, mesh.mesh_style, fans)
        px = np.minimum((canvas_xy / island.canvas_size * size).astype(np.int64), size - 1)
        fresh = to_fresh[px[:, 1], px[:, 0]]
        sea = to_sea[px[:, 1], px[:, 0]]
        is_wet = wet[px[:, 1], px[:, 0]] | ~np.asarray(island.is_land)[near]
        if "lake" in island.cell_data:
            is_wet |= np.asarray(island.cell_data["lake"])[near] >= 0
        ok = allowed(sp, z, slope, fresh, sea, is_wet)
        half = island.canvas_size / 2.0
        xyz = np.column_stack([(canvas_xy[ok, 0] - half) * mpu, (half - canvas_xy[ok, 1]) * mpu, z[ok]])
        out["species"].append(np.full(int(ok.sum()), k, dtype=np.int32))
        out["xyz"].append(xyz)
        out["yaw"].append(yaw[ok])
        out["scale"].append(scale[ok])
        out["biome"].append(biome[ok].astype(np.uint8))
        out["cell"].append(near[ok])
    empty = {"species": np.int32, "yaw": np.float64, "scale": np.float64, "biome": np.uint8, "cell": np.int64}
    cat = {key: np.concatenate(v) if v else np.zeros(0, dtype=empty.get(key, np.float64)) for key, v in out.items()}
    if not out["xyz"]:
        cat["xyz"] = np.zeros((0, 3))
    # Rounded once here to what the text files write (1 mm, 0.01 deg, 0.001), so the CSV, the
    # JSON, the glb and USD hold the same numbers (glb and USD as float32 of them).
    cat["xyz"] = np.round(cat["xyz"], 3)
    cat["yaw"] = np.round(cat["yaw"], 2) % 360.0
    cat["scale"] = np.round(cat["scale"], 3)
    for value in cat.values():
        value.flags.writeable = False
    return Placements(species, cat["species"], cat["xyz"], cat["yaw"], cat["scale"], cat["biome"], cat["cell"],
                      float(factor), eligible, tuple(rasters))
