"""The ``usd`` and ``usdz`` formats: a layered USD island asset (or one layer), and the same packed in a usdz.

Layered layout (``usd_layout = "layered"``, the structure asset pipelines reference)::

    NAME.usda            interface: defaultPrim /Island (Xform, kind component, assetInfo,
                         extentsHint), provenance in customLayerData, payload @./NAME/payload.usda@
    NAME/payload.usda    sublayers ./mtl.usda (stronger) over ./geo.usdc
    NAME/geo.usdc        /Island/Geom/Terrain (+ /Island/Geom/Sea): points, normals, primvars, subsets;
                         with ``tiles`` K > 1 /Island/Geom/Tiles/Tile_x{i}_y{j} instead of Terrain;
                         with ``usd_scatter`` the placements' PointInstancer /Island/Scatter/Instances
                         (:mod:`exporters._usdscatter`; never in usdz)
    NAME/mtl.usda        /Island/Looks/* UsdPreviewSurface materials and the bindings onto the geometry
    NAME/texture.png     the biome texture every terrain material reads

``usd_layout = "single"`` writes the same prims into one ``NAME.usdc`` with ``NAME.texture.png``
beside it; ``usdz`` packs that single layer and its texture into ``NAME.usdz``. The terrain carries
every cell attribute of the island as a per-face primvar. The authoring (pxr) is in
:mod:`exporters._usdlayers`, imported only when one of these formats runs, so listing formats and
writing the others never pays pxr's start-up.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from islandkit.formats import Format
from islandkit.options import OptionSpec, option

from .heights import HeightOptions, UnitsOptions
from .mesh.collision import CollisionOptions
from .mesh.terrain import MeshOptions
from .normalmap import NormalTextureOptions
from .scatterpoints import ScatterOptions
from .texture import PaletteOptions, TextureOptions
from .tiles import TileOptions
from .mesh.lod import LodOptions
from .water import WaterOptions

__all__ = ["UsdOptions", "UP_AXES", "USD_LAYOUTS", "write", "write_usdz", "FORMAT", "USDZ_FORMAT"]

UP_AXES = ("Y", "Z")
USD_LAYOUTS = ("layered", "single")


@dataclass(frozen=True)
class UsdOptions(OptionSpec):
    """The USD stage's frame and layer layout."""

    up_axis: str = option("Y", "USD up axis: Y or Z (glTF and usdz are always +Y up)", choices=UP_AXES,
                          metavar="AXIS")
    usd_layout: str = option("layered", "USD: layered (interface + payload layers) or single (one NAME.usdc)",
                             choices=USD_LAYOUTS, metavar="LAYOUT")
    usd_scatter: bool = option(False, "add the scatter placements (the scatter format's) as a PointInstancer "
                               "under /Island/Scatter; never in usdz, AR viewers do not support it")


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write the USD asset in the layout ``options.usd_layout`` asks for; return every file written."""
    from . import _usdlayers

    return _usdlayers.write(island, folder, name, options)


def write_usdz(island, folder: Path, name: str, options) -> list[Path]:
    """Pack the single-layer asset and its texture into ``NAME.usdz``."""
    from . import _usdlayers

    return _usdlayers.write_usdz(island, folder, name, options)


_OPTIONS = (MeshOptions, UnitsOptions, HeightOptions, TextureOptions, PaletteOptions, WaterOptions, UsdOptions,
            CollisionOptions, TileOptions, LodOptions, NormalTextureOptions, ScatterOptions)
_PXR = (("pxr", "usd-core"),)
#: The shared products both read (islandkit.formats.memoized): the USD terrain's Vt arrays
#: (``_usdgeometry.PRODUCT``), the texture, the water and collision meshes, the LOD tiles.
_USES = ("usd terrain", "texture_png", "water_mesh", "collision mesh", "lod tiles")


def _usdz_uses(options) -> tuple[str, ...]:
    # usdz is always +Y up: it reuses the usd format's terrain when that is +Y up too, and
    # otherwise builds its own from the mesh.
    return _USES if options.up_axis == "Y" else (*_USES, "mesh")


def _usd_uses(options) -> tuple[str, ...]:
    return (*_USES, "mesh", *(("scatter",) if options.usd_scatter else ()))


FORMAT = Format("usd", (".usda", ".usdc", ".texture.png", "/payload.usda", "/geo.usdc", "/mtl.usda", "/texture.png"),
                "layered USD asset: interface layer with geometry and material payload layers", write,
                options=_OPTIONS, requires=_PXR, uses=_usd_uses, order=50)
USDZ_FORMAT = Format("usdz", (".usdz",), "the USD asset packed into one .usdz archive", write_usdz,
                     options=_OPTIONS, requires=_PXR, uses=_usdz_uses, order=60)
