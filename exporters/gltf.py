"""glTF 2.0 export: the island solid as one self-contained ``NAME.glb`` (or ``.gltf`` + ``.bin`` + PNG).

Layout of the asset::

    scene "Scene"
      node "Island"  mesh "Island": POSITION, NORMAL, TEXCOORD_0, COLOR_0, _CELL_ID, UNSIGNED_INT indices
                     material "Island": PBR, baseColorTexture = the biome texture, metallic 0, roughness 1
                     with ``tiles`` K > 1: no mesh of its own but K x K children "Tile_x{i}_y{j}",
                     each a mesh of the terrain faces whose centroid lies in that tile (:mod:`exporters.tiles`);
                     with ``lods`` N each tile node holds children "Tile_x{i}_y{j}_LOD0" .. "_LOD{N}"
                     (:mod:`exporters.mesh.lod`)
      node "Sea"     (``options.sea``) a flat square at 0 m, material "Sea": translucent blue, BLEND
      node "Water"   (islands with rivers or lakes) lake surfaces at their level and river ribbons on
                     the terrain (:mod:`exporters.mesh.water`), material "Water": blue, BLEND, glossy
      node "IslandCollision-colonly" (``options.collision``) the simplified collision solid
                     (:mod:`exporters.mesh.collision`), POSITION and indices only, no material
      node "IslandNavmesh-navmesh" (``options.navmesh``) the navigation mesh
                     (:mod:`exporters.mesh.navmesh`), POSITION and indices only, no material

Conventions: +Y up, metres, right-handed, counter-clockwise front faces (see :mod:`exporters.mesh`
for the frame: seen from above the island looks exactly like the PNG texture, which is sampled with
``TEXCOORD_0 = (x / size, y / size)``, origin at the image's top-left as glTF defines it).

- ``COLOR_0`` is FLOAT VEC4 in *linear* RGB (glTF defines COLOR_0 as linear; 8-bit colours come
  out white in Godot 3.2). Note that glTF multiplies COLOR_0 into the base colour.
- ``_CELL_ID`` is an application-specific attribute (glTF reserves leading-underscore names for
  those): FLOAT SCALAR, the cell id of every vertex (exact for ids below 2**24), ``-1`` on the
  bottom cap. Vertices are never shared between cells, so it is exact per face as well.
- ``asset.extras`` holds ``seed``, ``config`` (the full island config) and ``islandkit_version``,
  and ``cell_attributes``: name, kind, description (and unit, labels) of every cell attribute,
  which NAME.regions.json lists per cell (the ``_CELL_ID`` of a hit is the region's ``id``).

With ``gltf_quantize`` (KHR_mesh_quantization, :func:`_quantized_mesh`): positions normalised
int16 under each node's translation and scale, normals int8, UVs and colours normalised uint16,
16-bit indices. The terraced terrain is then :mod:`exporters.mesh.shared`'s mesh: no NORMAL (glTF
2.0, Meshes > Overview: "When normals are not specified, client implementations MUST calculate
flat normals", which is what the terraced solid's are) and one vertex per cell, corner and height,
about 12 a cell instead of 20; a mesh of more than ``INDEX16_VERTICES`` vertices is cut into
primitives of whole cells, so no vertex is written twice. Without the option every byte is as before.

The file is written directly (json + one binary buffer, encoded by :mod:`exporters.gltfbin`) rather
than through ``trimesh.exchange.gltf``:
that exporter writes 8-bit colours, has no way to add a custom attribute, node names of our choosing,
``asset.extras`` or ``bufferView.target`` (the validator hints about it), and the layout here is
small enough to own. The mesh itself is built once in :mod:`exporters.mesh`; its
``to_trimesh()`` view is what the tests load back to compare against. Output is deterministic:
same island and options, same bytes.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np

from islandkit import provenance
from islandkit.formats import Format
from islandkit.options import OptionSpec, option

from .gltfbin import (
    ARRAY_BUFFER, BYTE, ELEMENT_ARRAY_BUFFER, FLOAT, SHORT, UNSIGNED_INT, UNSIGNED_SHORT, GltfBuffer, centred,
    glb_bytes, json_text, quantized_rows, snorm, unit_rows, unorm, write_glb,
)
from .heights import HeightOptions, UnitsOptions
from .mesh.collision import CollisionOptions, build_collision
from .mesh.colors import srgb_to_linear
from .mesh.islandmesh import IslandMesh
from .mesh.lod import LodOptions, check_lods, lod_name, tile_lods
from .mesh.navmesh import NAVMESH_NODE, NavmeshOptions, build_navmesh, walkable_png
from .mesh.sea import SEA_ALPHA, SEA_COLOR, build_sea_surface
from .mesh.shared import build_shared_mesh
from .mesh.terrain import MeshOptions, build_mesh
from .mesh.water import WATER_ALPHA, WATER_COLOR, build_water
from .heightmap import HeightmapOptions
from .normalmap import NormalTextureOptions, texture_normal_png, up_normals, vertex_tangents
from .texture import PaletteOptions, TextureOptions, texture_png
from .tiles import TileOptions, tile_meshes, tile_name
from .water import WaterOptions

__all__ = ["write", "gltf_document", "GltfDocument", "write_glb", "glb_bytes", "GltfBuffer", "CELL_ID_ATTRIBUTE",
           "GltfOptions", "FORMAT"]


@dataclass(frozen=True)
class GltfOptions(OptionSpec):
    """What the glTF file holds and how it is split."""

    gltf_separate: bool = option(False, "write NAME.gltf + .bin + texture instead of one NAME.glb")
    vertex_colors: bool = option(True, "glTF: leave out COLOR_0 (viewers multiply it into the texture, "
                                 "darkening it)")
    cell_id: bool = option(True, "glTF: leave out the _CELL_ID attribute (for loaders that fail on custom "
                           "attributes, such as panda3d-gltf 1.3)")
    gltf_quantize: bool = option(False, "glTF: compact vertex data (KHR_mesh_quantization: int16 positions "
                                 "under a node scale, uint16 UVs and colours, 16-bit indices; the terraced "
                                 "terrain without normals, its vertices shared)")

CELL_ID_ATTRIBUTE = "_CELL_ID"
#: The normal map beside a separate ``.gltf`` (``normal_texture``): not NAME.normal.png, which the
#: png format writes, so both formats can share a folder.
GLTF_NORMAL_SUFFIX = ".normalmap.png"
KHR_MESH_QUANTIZATION = "KHR_mesh_quantization"
#: Beside the glTF with ``navmesh``: where the navigation mesh lies, seen from above (8-bit, texture size).
WALKABLE_SUFFIX = ".walkable.png"
#: The collision mesh's node (``collision``): Godot's "-colonly" suffix makes it a static collider,
#: and its importer names that StaticBody after the rest of the name, COLLISION_BODY ("Island-colonly"
#: gave "Island2", "Island" being the render mesh's node).
COLLISION_NODE = "IslandCollision-colonly"
COLLISION_BODY = "IslandCollision"
#: Sampler filters and wrapping of the biome texture.
_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071
#: Most vertices of a primitive with 16-bit indices: glTF forbids the index 65535 (the primitive
#: restart value of graphics APIs; Meshes, Overview), so they run 0 .. 65534.
INDEX16_VERTICES = 65535
#: Most primitives a quantized mesh is cut into for 16-bit indices: Godot's limit on the surfaces
#: of one mesh (``RenderingServer.MAX_MESH_SURFACES``); a mesh that would need more keeps one
#: primitive with 32-bit indices.
MAX_PRIMITIVES = 256


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.glb``, or with ``options.gltf_separate`` ``NAME.gltf`` + ``NAME.bin`` +
    ``NAME.basecolor.png`` (relative URIs); return the paths written."""
    folder = Path(folder)
    walkable = []
    if getattr(options, "navmesh", False):
        walkable = [folder / f"{name}{WALKABLE_SUFFIX}"]
        walkable[0].write_bytes(walkable_png(island, build_navmesh(island, options), options.texture_size,
                                             options.meters_per_unit))
    if not options.gltf_separate:
        document = gltf_document(island, options)
        path = folder / f"{name}.glb"
        with open(path, "wb") as fh:
            document.write_glb(fh)
        return [path, *walkable]
    bin_name, png_name, normal_name = f"{name}.bin", f"{name}.basecolor.png", f"{name}{GLTF_NORMAL_SUFFIX}"
    document = gltf_document(island, options, buffer_uri=file_uri(bin_name), image_uri=file_uri(png_name),
                             normal_uri=file_uri(normal_name))
    gltf_path, bin_path, png_path = folder / f"{name}.gltf", folder / bin_name, folder / png_name
    gltf_path.write_text(json_text(document.json), encoding="utf-8")
    with open(bin_path, "wb") as fh:
        document.buffer.write_to(fh)
    png_path.write_bytes(document.png)
    paths = [gltf_path, bin_path, png_path]
    if document.normal is not None:
        (folder / normal_name).write_bytes(document.normal)
        paths.append(folder / normal_name)
    return [*paths, *walkable]


def file_uri(file_name: str) -> str:
    """A file name beside the .gltf as a relative URI reference (RFC 3986): every byte but the
    unreserved ``A-Z a-z 0-9 - . _ ~`` percent-encoded from UTF-8, so ``a b``, ``%``, ``#``, ``?``
    and ``:`` reach the reader as the file's own name (``a%20b.bin`` is ``a%2520b.bin``) and a
    name with a colon is never read as a scheme."""
    return quote(file_name, safe="")


@dataclass(frozen=True, eq=False)
class GltfDocument:
    """A glTF asset ready to write: the JSON, its one binary buffer and the biome texture.

    Attributes
    ----------
    json : the glTF JSON document (a dict; :func:`~exporters.gltfbin.json_text` makes its text)
    buffer : the binary buffer, written piece by piece (:class:`~exporters.gltfbin.GltfBuffer`)
    png : the biome texture's PNG bytes; inside ``buffer`` too when the document embeds it
        (``embedded``), else the file the image's URI names
    """

    json: dict
    buffer: GltfBuffer
    png: bytes
    normal: bytes | None = None

    @property
    def embedded(self) -> bool:
        """Whether buffer and texture are inside the asset (GLB) rather than files beside it."""
        return "uri" not in self.json["buffers"][0]

    def write_glb(self, fh) -> None:
        """The asset as a GLB container, written to the binary file ``fh``."""
        write_glb(fh, self.json, self.buffer)

    def glb_bytes(self) -> bytes:
        return glb_bytes(self.json, self.buffer)


def gltf_document(island, options, *, buffer_uri: str | None = None, image_uri: str | None = None,
                  normal_uri: str | None = None) -> GltfDocument:
    """The glTF asset of ``island`` (:class:`GltfDocument`): the JSON, its binary buffer, the texture.

    With ``buffer_uri`` / ``image_uri`` unset the texture is embedded in the buffer (for GLB); with
    them set the buffer and image are referenced by those relative URIs (``.gltf`` + files beside it).
    The steps run in file order: the terrain (or its tiles), the sea, the water, the collision
    solid, then the texture and the buffer's own entry.
    """
    quantize = getattr(options, "gltf_quantize", False)
    check_lods(options)
    # Quantized, the terraced mesh shares its vertices and leaves NORMAL out (exporters.mesh.shared).
    shared = quantize and options.mesh_style == "terraced" and not options.normal_texture
    terrain = build_shared_mesh(island, options) if shared else build_mesh(island, options)
    normal = texture_normal_png(island, options) if options.normal_texture else None
    if normal is not None and not shared:  # the shared mesh has no normals: readers make flat ones, up on tops
        terrain = up_normals(terrain)
    png = texture_png(island, options)
    buf = GltfBuffer()
    doc = _skeleton(island, options, quantize)
    _add_terrain(doc, buf, island, terrain, options, quantize, shared)
    if options.sea:
        _add_sea(doc, buf, island, options, quantize)
    _add_water(doc, buf, island, options, quantize)
    if getattr(options, "collision", False):
        _add_collision(doc, buf, island, options, quantize, render_triangles=len(terrain.faces))
    if getattr(options, "navmesh", False):
        _add_navmesh(doc, buf, island, options, quantize)
    _add_texture(doc, buf, png, image_uri)
    if normal is not None:
        _add_normal_texture(doc, buf, normal, normal_uri)
    doc["buffers"].append({"byteLength": len(buf)} if buffer_uri is None
                          else {"byteLength": len(buf), "uri": buffer_uri})
    return GltfDocument(doc, buf, png, normal)


def _skeleton(island, options, quantize: bool) -> dict:
    """The document before any mesh: asset (with the island's provenance and cell attributes),
    the scene with node "Island", the terrain material and its texture sampler, empty lists."""
    doc: dict = {
        "asset": {
            "version": "2.0",
            "generator": provenance.SOFTWARE,
            "extras": {
                **provenance.record(island),
                "units": "metres",
                "up_axis": "+Y",
                "mesh_style": options.mesh_style,
                **({"cell_id_attribute": CELL_ID_ATTRIBUTE} if options.cell_id else {}),
                # What a _CELL_ID leads to: every attribute of the cell, in NAME.regions.json.
                "cell_attributes": [_describe(spec) for spec in island.cell_data.specs],
            },
        },
        "scene": 0,
        "scenes": [{"name": "Scene", "nodes": [0]}],
        "nodes": [{"name": "Island", "mesh": 0}],
        "meshes": [],
        "materials": [
            {
                "name": "Island",
                "pbrMetallicRoughness": {
                    "baseColorTexture": {"index": 0, "texCoord": 0},
                    "metallicFactor": 0.0,
                    "roughnessFactor": 1.0,
                },
            }
        ],
        "samplers": [{"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR,
                      "wrapS": _CLAMP_TO_EDGE, "wrapT": _CLAMP_TO_EDGE}],
        "textures": [{"sampler": 0, "source": 0}],
        "images": [],
        "accessors": [],
        "bufferViews": [],
        "buffers": [],
    }
    if quantize:
        doc["extensionsUsed"] = [KHR_MESH_QUANTIZATION]
        doc["extensionsRequired"] = [KHR_MESH_QUANTIZATION]
    return doc


def _add_terrain(doc: dict, buf: GltfBuffer, island, terrain, options, quantize: bool, shared: bool) -> None:
    """The terrain as node "Island"'s mesh, or with ``tiles`` K > 1 as K x K child nodes."""
    k = getattr(options, "tiles", 1)
    # The shared mesh is coloured by cell: its COLOR_0 values are converted once for all tiles.
    colours = _colours16(terrain.color_table).astype(np.uint16) if shared and options.vertex_colors else None
    lods = getattr(options, "lods", 0)
    if k == 1 and not lods:
        doc["meshes"].append(_mesh_entry(doc, buf, "Island", terrain, material=0, full=True,
                                          vertex_colors=options.vertex_colors, cell_id=options.cell_id,
                                          node=doc["nodes"][0] if quantize else None, colour_table=colours,
                                          tangents=options.normal_texture and not shared))
        return
    # One node per tile under "Island" (which then has no mesh of its own), each face in the
    # tile its centroid falls in (exporters.tiles.face_tiles), so engines can cull and stream them.
    # With lods, each tile node holds its levels as children Tile_x{i}_y{j}_LOD{k} instead.
    island_node = doc["nodes"][0]
    del island_node["mesh"]
    island_node["children"] = []
    tiles = tile_meshes(island, terrain, options)
    levels = tile_lods(island, terrain, tiles, options)
    for i, j, part in tiles:
        node = {"name": tile_name(i, j), "extras": {"tile": [i, j], "tiles": k}}
        island_node["children"].append(len(doc["nodes"]))
        doc["nodes"].append(node)
        meshes = [(tile_name(i, j), part)] if not lods else \
            [(lod_name(tile_name(i, j), level), mesh) for level, mesh in enumerate([part, *levels[(i, j)]])]
        for level, (mesh_name, mesh) in enumerate(meshes):
            target = node
            if lods:
                target = {"name": mesh_name, "extras": {"tile": [i, j], "lod": level, "lods": lods,
                                                        "triangles": len(mesh.faces),
                                                        "target_triangles": getattr(mesh, "target_triangles",
                                                                                    len(mesh.faces))}}
                node.setdefault("children", []).append(len(doc["nodes"]))
                doc["nodes"].append(target)
            target["mesh"] = len(doc["meshes"])
            doc["meshes"].append(_mesh_entry(doc, buf, mesh_name, mesh, material=0, full=True,
                                              vertex_colors=options.vertex_colors, cell_id=options.cell_id,
                                              node=target if quantize else None, colour_table=colours,
                                              tangents=options.normal_texture and not shared))


def _add_scene_node(doc: dict, node: dict) -> None:
    """``node`` appended to the nodes and to the scene's root nodes."""
    doc["nodes"].append(node)
    doc["scenes"][0]["nodes"].append(len(doc["nodes"]) - 1)


def _add_sea(doc: dict, buf: GltfBuffer, island, options, quantize: bool) -> None:
    """Node "Sea": the sea-level square, material "Sea" (translucent blue, BLEND)."""
    sea = build_sea_surface(island, options)
    sea_rgba = [*map(float, srgb_to_linear(np.array(_hex01(SEA_COLOR)))), SEA_ALPHA]
    doc["materials"].append({
        "name": "Sea",
        "pbrMetallicRoughness": {"baseColorFactor": sea_rgba, "metallicFactor": 0.0, "roughnessFactor": 0.1},
        "alphaMode": "BLEND",
    })
    node = {"name": "Sea", "mesh": len(doc["meshes"])}
    doc["meshes"].append(_mesh_entry(doc, buf, "Sea", sea, material=len(doc["materials"]) - 1, full=False,
                                      node=node if quantize else None))
    _add_scene_node(doc, node)


def _add_water(doc: dict, buf: GltfBuffer, island, options, quantize: bool) -> None:
    """Node "Water" (islands with rivers or lakes): lake surfaces and river ribbons, material "Water"."""
    water = build_water(island, options)
    if water.is_empty:
        return
    # Lakes and rivers: one blue, translucent, glossy material engines render as water.
    water_rgba = [*map(float, srgb_to_linear(np.array(_hex01(WATER_COLOR)))), WATER_ALPHA]
    doc["materials"].append({
        "name": "Water",
        "pbrMetallicRoughness": {"baseColorFactor": water_rgba, "metallicFactor": 0.0, "roughnessFactor": 0.05},
        "alphaMode": "BLEND",
        "doubleSided": True,
    })
    surface = _Surface(water.vertices, water.faces, water.normals)
    node = {"name": "Water", "mesh": len(doc["meshes"])}
    doc["meshes"].append(_mesh_entry(doc, buf, "Water", surface, material=len(doc["materials"]) - 1,
                                      full=False, node=node if quantize else None))
    _add_scene_node(doc, node)


def _add_navmesh(doc: dict, buf: GltfBuffer, island, options, quantize: bool) -> None:
    """Node "IslandNavmesh-navmesh": the navigation mesh (:mod:`exporters.mesh.navmesh`), POSITION and
    indices only, no material. Godot's importer makes a NavigationMeshInstance of a "-navmesh" node;
    other engines see a plain mesh to hand their navigation system."""
    nav = build_navmesh(island, options)
    position = buf.accessor(doc, nav.vertices, FLOAT, "VEC3", ARRAY_BUFFER, bounds=True)
    if quantize and len(nav.vertices) <= INDEX16_VERTICES:
        indices = buf.index16_accessor(doc, nav.faces.reshape(-1))
    else:
        indices = buf.accessor(doc, nav.faces.reshape(-1), UNSIGNED_INT, "SCALAR", ELEMENT_ARRAY_BUFFER)
    node = {"name": NAVMESH_NODE, "mesh": len(doc["meshes"]),
            "extras": {"walkable_slope_deg": float(options.walkable_slope), "triangles": len(nav.faces)}}
    doc["meshes"].append({"name": NAVMESH_NODE, "primitives": [{"attributes": {"POSITION": position},
                                                                "indices": indices, "mode": 4}]})
    _add_scene_node(doc, node)


def _add_collision(doc: dict, buf: GltfBuffer, island, options, quantize: bool, render_triangles: int) -> None:
    """Node "IslandCollision-colonly": the collision solid, POSITION and indices only, no material."""
    # Godot's importer turns a node named "-colonly" into a StaticBody with a collision shape
    # and no visual mesh; other engines see a plain mesh they can use as a collider.
    shape = build_collision(island, options, render_triangles=render_triangles)
    position = buf.accessor(doc, shape.vertices, FLOAT, "VEC3", ARRAY_BUFFER, bounds=True)
    if quantize and len(shape.vertices) <= INDEX16_VERTICES:
        indices = buf.index16_accessor(doc, shape.faces.reshape(-1))
    else:
        indices = buf.accessor(doc, shape.faces.reshape(-1), UNSIGNED_INT, "SCALAR", ELEMENT_ARRAY_BUFFER)
    doc["meshes"].append({"name": COLLISION_NODE, "primitives": [{
        "attributes": {"POSITION": position}, "indices": indices, "mode": 4}]})
    _add_scene_node(doc, {"name": COLLISION_NODE, "mesh": len(doc["meshes"]) - 1,
                          "extras": {"collision": True, "triangles": int(len(shape.faces)), "grid_side": shape.side}})


def _add_normal_texture(doc: dict, buf: GltfBuffer, png: bytes, uri: str | None) -> None:
    """The normal map (``normal_texture``) as image and texture 1, the terrain material's normalTexture."""
    image = {"name": "normal map", "mimeType": "image/png"}
    image.update({"bufferView": buf.view(doc, png)} if uri is None else {"uri": uri})
    doc["images"].append(image)
    doc["textures"].append({"sampler": 0, "source": len(doc["images"]) - 1})
    doc["materials"][0]["normalTexture"] = {"index": len(doc["textures"]) - 1, "texCoord": 0}


def _add_texture(doc: dict, buf: GltfBuffer, png: bytes, image_uri: str | None) -> None:
    """The biome texture: a bufferView of the PNG (``image_uri`` None) or a reference to the file."""
    if image_uri is None:
        doc["images"].append({"name": "biome texture", "bufferView": buf.view(doc, png), "mimeType": "image/png"})
    else:
        doc["images"].append({"name": "biome texture", "uri": image_uri, "mimeType": "image/png"})


@dataclass(frozen=True, eq=False)
class _Surface:
    """A triangle surface with its own vertex normals (the water) as _mesh_entry reads it."""

    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray


def _describe(spec) -> dict:
    entry = {"name": spec.name, "kind": spec.kind, "description": spec.description}
    if spec.unit:
        entry["unit"] = spec.unit
    if spec.labels:
        entry["labels"] = list(spec.labels)
    return entry


def _hex01(color: str) -> list[float]:
    return [int(color[i : i + 2], 16) / 255.0 for i in (1, 3, 5)]


def _colours16(rows: np.ndarray) -> np.ndarray:
    """sRGBA rows as COLOR_0 stores them quantized: RGB made linear, all four normalised uint16 values."""
    from .mesh.colors import _linear_colors

    return unorm(_linear_colors(np.asarray(rows).astype(np.float32)), 16)


def _quantized_mesh(doc: dict, buf: GltfBuffer, name: str, mesh, material: int, node: dict, full: bool,
                    vertex_colors: bool, cell_id: bool, colour_table: np.ndarray | None = None,
                    tangents: bool = False) -> dict:
    """One mesh under KHR_mesh_quantization; sets ``node``'s translation and scale.

    POSITION: normalised int16 (padded to 8 bytes a vertex) of ``(p - centre) / half``, where the
    node's translation is the bounding box centre and its scale the half extents, so the node maps
    the stored values back to metres (error at most half / 65534 per axis). NORMAL: normalised
    int8 (padded to 4 bytes), left out for a mesh without normals (the shared-vertex terraced mesh,
    whose reader computes flat ones); TEXCOORD_0 and COLOR_0: normalised uint16 (``colour_table``:
    the stored COLOR_0 of every cell and, last, of no cell, for a mesh coloured by cell); _CELL_ID float.

    Indices are 16-bit: the mesh is one primitive when it has at most ``INDEX16_VERTICES``
    vertices, else it is cut into primitives of whole cells (:func:`_index16_pieces`) sharing one
    bufferView per attribute; a mesh that cannot be cut so keeps one primitive with 32-bit indices.
    """
    from .mesh.islandmesh import _stored

    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    lo, hi = (vertices.min(axis=0), vertices.max(axis=0)) if len(vertices) else (np.zeros(3), np.zeros(3))
    centre = (lo + hi) / 2.0
    half = (hi - lo) / 2.0
    half[half <= 0.0] = 1.0
    node["translation"] = [float(v) for v in centre]
    node["scale"] = [float(v) for v in half]
    # (semantic, stored rows, component type, accessor type, byte stride, normalised)
    columns = [("POSITION", quantized_rows(vertices, 4, np.int16, lambda rows: snorm(centred(rows, centre, half), 16)),
                SHORT, "VEC3", 8, True)]
    del vertices
    normals = _stored(mesh, "vertex_normals")
    if normals is not None:
        columns.append(("NORMAL", quantized_rows(normals, 4, np.int8, lambda rows: snorm(unit_rows(rows), 8)),
                        BYTE, "VEC3", 4, True))
        if tangents:
            columns.append(("TANGENT", quantized_rows(vertex_tangents(mesh.vertex_normals), 4, np.int8,
                                                      lambda rows: snorm(rows, 8)), BYTE, "VEC4", 4, True))
    if full:
        columns.append(("TEXCOORD_0", quantized_rows(mesh.uv, 2, np.uint16, lambda rows: unorm(rows, 16)),
                        UNSIGNED_SHORT, "VEC2", 4, True))
        if vertex_colors:
            if colour_table is None:
                colours = quantized_rows(_stored(mesh, "vertex_colors"), 4, np.uint16, _colours16)
            else:  # by cell, from the table converted once (the same values as row by row)
                colours = np.take(colour_table, np.asarray(mesh.cell_of_vertex), axis=0)
            columns.append(("COLOR_0", colours, UNSIGNED_SHORT, "VEC4", 8, True))
        if cell_id:
            columns.append((CELL_ID_ATTRIBUTE, np.asarray(mesh.cell_of_vertex, dtype=np.float32), FLOAT, "SCALAR", 4,
                            False))
    faces = np.asarray(mesh.faces)
    pieces = _index16_pieces(mesh)
    wide = pieces is None
    if wide:
        pieces = [(0, len(mesh.vertices), 0, len(faces))]
    views = []
    for _, data, _, _, stride, _ in columns:
        view = buf.view(doc, data, ARRAY_BUFFER)
        doc["bufferViews"][view]["byteStride"] = stride  # one view, an accessor per piece
        views.append(view)
    if wide:
        index_view = None
    else:
        # Each piece's indices count from its own first vertex.
        shift = np.repeat(np.array([v0 for v0, _, _, _ in pieces], dtype=np.int64),
                          [f1 - f0 for _, _, f0, f1 in pieces])
        local = faces - shift[:, None]
        del shift
        index_view = buf.view(doc, local.astype(np.uint16).reshape(-1), ELEMENT_ARRAY_BUFFER)
        del local
    starts = np.array([v0 for v0, _, _, _ in pieces], dtype=np.int64)
    q = columns[0][1][:, :3]
    piece_lo = np.minimum.reduceat(q, starts, axis=0) if len(q) else np.zeros((1, 3), dtype=np.int16)
    piece_hi = np.maximum.reduceat(q, starts, axis=0) if len(q) else np.zeros((1, 3), dtype=np.int16)
    primitives = []
    for p, (v0, v1, f0, f1) in enumerate(pieces):
        attributes = {}
        for (semantic, _, component, kind, stride, normalized), view in zip(columns, views):
            entry = {"bufferView": view, "componentType": component, "count": v1 - v0, "type": kind}
            if v0:
                entry["byteOffset"] = v0 * stride
            if normalized:
                entry["normalized"] = True
            if semantic == "POSITION":  # in the stored integers, as the validator reads them
                entry["min"] = [int(v) for v in piece_lo[p]]
                entry["max"] = [int(v) for v in piece_hi[p]]
            doc["accessors"].append(entry)
            attributes[semantic] = len(doc["accessors"]) - 1
        if wide:
            indices = buf.accessor(doc, faces.reshape(-1), UNSIGNED_INT, "SCALAR", ELEMENT_ARRAY_BUFFER)
        else:
            entry = {"bufferView": index_view, "componentType": UNSIGNED_SHORT, "count": 3 * (f1 - f0), "type": "SCALAR"}
            if f0:
                entry["byteOffset"] = 6 * f0
            doc["accessors"].append(entry)
            indices = len(doc["accessors"]) - 1
        primitives.append({"attributes": attributes, "indices": indices, "material": material, "mode": 4})
    return {"name": name, "primitives": primitives}


def _index16_pieces(mesh) -> list[tuple[int, int, int, int]] | None:
    """``mesh`` cut into pieces of whole cells of at most ``INDEX16_VERTICES`` vertices each, as
    ``[(first vertex, end vertex, first face, end face)]``; None when it cannot be: more vertices
    and not grouped by cell (vertices and faces in cell order, every face on vertices of its own
    cell: :class:`exporters.mesh.shared.SharedMesh` and its tiles are), a cell too big, or more
    than ``MAX_PRIMITIVES`` pieces. No vertex is duplicated: a face never leaves its cell."""
    nv, nf = len(mesh.vertices), len(mesh.faces)
    if nv <= INDEX16_VERTICES:
        return [(0, nv, 0, nf)]
    cells = getattr(mesh, "cell_of_vertex", None)
    if cells is None:
        return None
    group = np.where(np.asarray(cells) < 0, np.iinfo(np.int64).max, cells)  # the bottom cap last
    faces = np.asarray(mesh.faces)
    face_group = group[faces[:, 0]]
    if ((np.diff(group) < 0).any() or (np.diff(face_group) < 0).any()
            or (group[faces[:, 1]] != face_group).any() or (group[faces[:, 2]] != face_group).any()):
        return None
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(group)) + 1, [nv]])
    cuts = [0]
    while cuts[-1] < nv:  # one step per piece (at most MAX_PRIMITIVES), not per cell
        end = int(bounds[np.searchsorted(bounds, cuts[-1] + INDEX16_VERTICES, side="right") - 1])
        if end <= cuts[-1] or len(cuts) > MAX_PRIMITIVES:
            return None
        cuts.append(end)
    # A piece's faces are those of its cells: from the first face of its first cell on.
    face_cuts = [0, *np.searchsorted(face_group, group[cuts[1:-1]]).tolist(), nf]
    return [(cuts[k], cuts[k + 1], face_cuts[k], face_cuts[k + 1]) for k in range(len(cuts) - 1)]


def _mesh_entry(doc: dict, buf: GltfBuffer, name: str, mesh: IslandMesh, material: int, full: bool,
                vertex_colors: bool = True, cell_id: bool = True, node: dict | None = None,
                colour_table: np.ndarray | None = None, tangents: bool = False) -> dict:
    """Accessors for one IslandMesh and the glTF mesh that draws it with ``material``.

    The attributes reference the mesh's own arrays and are converted to float32 / uint32 chunk
    by chunk as the buffer is written (normals normalised, colours made linear on the way).
    With ``node`` (the node that will draw it) the attributes are quantized instead
    (:func:`_quantized_mesh`) and the node gets the transform that decodes the positions.
    """
    from .mesh.colors import _linear_colors
    from .mesh.islandmesh import _stored

    if node is not None:
        return _quantized_mesh(doc, buf, name, mesh, material, node, full, vertex_colors, cell_id, colour_table,
                               tangents)

    attributes = {
        "POSITION": buf.accessor(doc, mesh.vertices, FLOAT, "VEC3", ARRAY_BUFFER, bounds=True),
        "NORMAL": buf.accessor(doc, _stored(mesh, "vertex_normals"), FLOAT, "VEC3", ARRAY_BUFFER,
                               transform=unit_rows),
    }
    if tangents:  # the material has a normalTexture: the tangent frame it is read in
        attributes["TANGENT"] = buf.accessor(doc, vertex_tangents(mesh.vertex_normals), FLOAT, "VEC4", ARRAY_BUFFER)
    if full:
        attributes["TEXCOORD_0"] = buf.accessor(doc, mesh.uv, FLOAT, "VEC2", ARRAY_BUFFER)
        if vertex_colors:
            # glTF multiplies COLOR_0 into the base colour, so with the texture the island renders
            # darker in viewers that honour both; vertex_colors=False leaves the texture alone.
            # (Linear colours as IslandMesh.vertex_colors_linear, a chunk at a time.)
            attributes["COLOR_0"] = buf.accessor(doc, _stored(mesh, "vertex_colors"), FLOAT, "VEC4", ARRAY_BUFFER,
                                                 transform=_linear_colors)
        if cell_id:
            attributes[CELL_ID_ATTRIBUTE] = buf.accessor(doc, mesh.cell_of_vertex, FLOAT, "SCALAR", ARRAY_BUFFER)
    indices = buf.accessor(doc, np.asarray(mesh.faces).reshape(-1), UNSIGNED_INT, "SCALAR", ELEMENT_ARRAY_BUFFER)
    return {"name": name, "primitives": [{"attributes": attributes, "indices": indices,
                                          "material": material, "mode": 4}]}


FORMAT = Format(
    "gltf", (".glb", ".gltf", ".bin", ".basecolor.png", GLTF_NORMAL_SUFFIX, WALKABLE_SUFFIX),
    "elevation mesh as binary glTF 2.0 with embedded biome texture", write,
    options=(MeshOptions, UnitsOptions, HeightOptions, TextureOptions, PaletteOptions, WaterOptions, GltfOptions,
             CollisionOptions, TileOptions, LodOptions, NavmeshOptions, NormalTextureOptions, HeightmapOptions),
    order=40,
)
