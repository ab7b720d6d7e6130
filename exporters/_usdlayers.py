"""The USD layers of the ``usd`` and ``usdz`` formats, authored with pxr: interface, payload, geometry and materials.

Imported only when a USD format runs (pxr takes about a second to import). This module writes the
files and builds the layers (:func:`geo_layer`, :func:`mtl_layer`, :func:`payload_layer`,
:func:`interface_layer`, :func:`single_layer`) from one :class:`UsdContent`; the terrain's Vt arrays
and its look groups are :mod:`exporters._usdgeometry`'s, the prims are authored by
:mod:`exporters._usdauthor`.

The layout of the files is described in :mod:`exporters.usd`.

Looks: ``Looks/Textured`` is bound to the whole terrain; a ``materialBind`` partition of GeomSubsets,
one per biome present (plus ``freshwater`` when shown and ``base`` for the bottom cap), binds each
to its own material. Those read the same texture, so the island looks alike in consumers that
follow subsets (Blender: one material slot per biome) and in those that don't.

``usd_layout = "single"`` writes the same prims into one ``NAME.usdc`` with ``NAME.texture.png``
beside it; :func:`write_usdz` packs that single layer and its texture into ``NAME.usdz``.

Everything, Looks included, lives under the defaultPrim so bindings survive referencing, and every
asset path is relative, so the folder can move. Layers are authored on anonymous layers and written
with ``Sdf.Layer.Export`` (``Usd.Stage.Export`` would flatten and make asset paths absolute).

Frames: the mesh comes in glTF's frame (+Y up, X = canvas x, Z = canvas y, metres). With
``up_axis = "Z"`` points and normals are turned +90 degrees about X, ``(X, Y, Z) -> (X, -Z, Y)``:
a rotation, not a mirror, so faces stay counter-clockwise (USD ``rightHanded``) and the island seen
from +Z looks like the PNG.

Colours: UsdPreviewSurface and ``displayColor`` work in linear RGB, so the sRGB biome colours are
linearised; the texture stays sRGB (``sourceColorSpace = "sRGB"``).
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from pxr import Sdf, Usd, UsdGeom

from islandkit import provenance
from islandkit.progress import report

from ._usdauthor import author_geometry, author_interface, author_looks
from ._usdgeometry import PRODUCT, ROOT, LookGroups, TerrainGeometry, terrain_geometry
from .normalmap import texture_normal_png
from .texture import texture_png

#: The normal map beside a single-layer ``NAME.usdc`` (``normal_texture``; NAME.normal.png is the png format's).
USD_NORMAL_SUFFIX = ".texture_normal.png"

__all__ = ["write", "write_usdz", "terrain_geometry", "TerrainGeometry", "UsdContent", "ROOT", "PRODUCT"]


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write the USD asset in the layout ``options.usd_layout`` asks for; return every file written.

    Each layer is exported as soon as it is built and dropped before the next is made, so at most
    one layer's prims are alive at a time; the geometry's arrays are the export's shared
    :func:`terrain_geometry`, which usdz reuses.
    """
    folder = Path(folder)
    content = UsdContent.of(island, options)
    if options.usd_layout == "single":
        texture, normal = f"{name}.texture.png", f"{name}{USD_NORMAL_SUFFIX}"
        (folder / texture).write_bytes(content.png)
        single_layer(content, name, f"./{texture}", f"./{name}.usdc", f"./{normal}" if content.normal else None,
                     scatter=options.usd_scatter).Export(str(folder / f"{name}.usdc"))
        if content.normal:
            (folder / normal).write_bytes(content.normal)
            return [folder / f"{name}.usdc", folder / texture, folder / normal]
        return [folder / f"{name}.usdc", folder / texture]

    sub = folder / name
    sub.mkdir(parents=True, exist_ok=True)
    # Progress per layer: the geometry layer of a million-cell island takes several seconds.
    report("export usd", 1, 8)
    layers = (
        (sub / "geo.usdc", lambda: geo_layer(content)),
        (sub / "mtl.usda", lambda: mtl_layer(content, "./texture.png", "./normal.png" if content.normal else None)),
        (sub / "payload.usda", lambda: payload_layer(content)),
        (folder / f"{name}.usda", lambda: interface_layer(content, name, f"./{name}/payload.usda")),
    )
    for k, (path, build) in enumerate(layers):
        build().Export(str(path))  # the layer is dropped here, before the next one is built
        report("export usd", 2 + k, 8)
    (sub / "texture.png").write_bytes(content.png)
    files = ["payload.usda", "geo.usdc", "mtl.usda", "texture.png"]
    if content.normal:
        (sub / "normal.png").write_bytes(content.normal)
        files.append("normal.png")
    report("export usd", 7, 8)  # 8: export_many reports the last step
    return [folder / f"{name}.usda", *(sub / f for f in files)]


def write_usdz(island, folder: Path, name: str, options) -> list[Path]:
    """Pack the single-layer asset and its texture into ``NAME.usdz`` (root layer first, as usdz requires).

    Always +Y up, whatever ``up_axis`` says: usdz is for AR viewers, and ARKit's rules (and
    usd-core's ComplianceChecker) require ``upAxis = "Y"``. The archive is written by
    :func:`exporters.usdzip.write_usdz` (the layout ``Sdf.ZipFileWriter`` writes, several times faster).
    """
    from .usdzip import write_usdz as pack

    folder = Path(folder)
    content = UsdContent.of(island, options.replace(up_axis="Y"))
    target = folder / f"{name}.usdz"
    report("export usdz", 1, 4)
    with tempfile.TemporaryDirectory(prefix=".usdz-", dir=folder) as tmp:
        root, tex, nrm = Path(tmp) / f"{name}.usdc", Path(tmp) / "texture.png", Path(tmp) / "normal.png"
        single_layer(content, name, "./texture.png", f"./{name}.usdz",
                     "./normal.png" if content.normal else None, river_ribbons=True).Export(str(root))
        report("export usdz", 2, 4)
        tex.write_bytes(content.png)
        files = [(root, root.name), (tex, tex.name)]
        if content.normal:
            nrm.write_bytes(content.normal)
            files.append((nrm, nrm.name))
        pack(target, files)
    report("export usdz", 3, 4)
    return [target]


@dataclass(frozen=True, eq=False)
class UsdContent:
    """Everything the layers of one export are built from, computed once.

    Attributes
    ----------
    island, options : what is exported
    geometry : the terrain's Vt arrays (:func:`~exporters._usdgeometry.terrain_geometry`)
    png : the biome texture's PNG bytes
    groups : the look groups of the terrain faces, named and coloured
    """

    island: object
    options: object
    geometry: TerrainGeometry
    png: bytes
    groups: LookGroups
    normal: bytes | None = None

    @classmethod
    def of(cls, island, options) -> "UsdContent":
        # All the layers take from the mesh; building it drops the mesh unless a format still to
        # run reads it (Format.uses), and a second format of the export finds it built.
        geometry = terrain_geometry(island, options)
        png = texture_png(island, options)
        normal = texture_normal_png(island, options) if getattr(options, "normal_texture", False) else None
        return cls(island, options, geometry, png, LookGroups.of(island, geometry), normal)


def _new_layer(content: UsdContent) -> tuple[Sdf.Layer, Usd.Stage]:
    """An anonymous layer and its stage: up axis, metres, the root prim as defaultPrim, provenance."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if content.options.up_axis == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)  # the mesh is in metres whatever meters_per_unit is
    root = UsdGeom.Xform.Define(stage, ROOT)
    stage.SetDefaultPrim(root.GetPrim())
    layer.customLayerData = {"islandkit": provenance.record(content.island)}
    return layer, stage


def geo_layer(content: UsdContent) -> Sdf.Layer:
    """The geometry layer: terrain, sea, water, collision."""
    layer, stage = _new_layer(content)
    author_geometry(stage, content.island, content.options, content.geometry, content.groups)
    if getattr(content.options, "usd_scatter", False):
        _author_scatter(stage, content)
    return layer


def _author_scatter(stage: Usd.Stage, content: UsdContent) -> None:
    from ._usdscatter import author_scatter

    author_scatter(stage, content.island, content.options)


def mtl_layer(content: UsdContent, texture: str, normal: str | None = None) -> Sdf.Layer:
    """The materials layer: the looks reading ``texture`` (and ``normal``), bound by overs on the geometry's prims."""
    layer, stage = _new_layer(content)
    author_looks(stage, content.island, content.options, content.geometry, content.groups, texture, normal)
    return layer


def payload_layer(content: UsdContent) -> Sdf.Layer:
    """The payload: the materials and geometry layers as sublayers."""
    layer, stage = _new_layer(content)
    del stage  # composition links are authored on the bare layer: no stage tries to resolve them
    layer.subLayerPaths = ["./mtl.usda", "./geo.usdc"]
    return layer


def interface_layer(content: UsdContent, name: str, payload: str) -> Sdf.Layer:
    """The asset's interface layer: kind, assetInfo and extents on the root prim, the payload."""
    layer, stage = _new_layer(content)
    author_interface(stage.GetPrimAtPath(ROOT), content.island, name, f"./{name}.usda", content.geometry.bounds)
    del stage  # composition links are authored on the bare layer: no stage tries to resolve them
    layer.GetPrimAtPath(ROOT).payloadList.Prepend(Sdf.Payload(payload))
    return layer


def single_layer(content: UsdContent, name: str, texture: str, identifier: str, normal: str | None = None,
                 river_ribbons: bool = False, scatter: bool = False) -> Sdf.Layer:
    """Interface, geometry and looks in one layer (``usd_layout = "single"`` and usdz, whose rivers
    are ``river_ribbons``: a Mesh, as ARKit has no BasisCurves; ``scatter``: the PointInstancer,
    never in usdz)."""
    layer, stage = _new_layer(content)
    author_interface(stage.GetPrimAtPath(ROOT), content.island, name, identifier, content.geometry.bounds)
    author_geometry(stage, content.island, content.options, content.geometry, content.groups, river_ribbons)
    if scatter:
        _author_scatter(stage, content)
    author_looks(stage, content.island, content.options, content.geometry, content.groups, texture, normal)
    return layer
