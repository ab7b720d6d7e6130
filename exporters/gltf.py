"""glTF 2.0 export: the island solid as one self-contained ``NAME.glb`` (or ``.gltf`` + ``.bin`` + PNG).

Layout of the asset::

    scene "Scene"
      node "Island"  mesh "Island": POSITION, NORMAL, TEXCOORD_0, COLOR_0, _CELL_ID, UNSIGNED_INT indices
                     material "Island": PBR, baseColorTexture = the biome texture, metallic 0, roughness 1
      node "Sea"     (``options.sea``) a flat square at 0 m, material "Sea": translucent blue, BLEND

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

The file is written directly (json + one binary buffer) rather than through ``trimesh.exchange.gltf``:
that exporter writes 8-bit colours, has no way to add a custom attribute, node names of our choosing,
``asset.extras`` or ``bufferView.target`` (the validator hints about it), and the layout here is
small enough to own. The mesh itself is built once in :mod:`exporters.mesh`; its
``to_trimesh()`` view is what the tests load back to compare against. Output is deterministic:
same island and options, same bytes.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np

from islandkit import provenance
from islandkit.formats import Format
from islandkit.options import OptionSpec, option

from .heights import HeightOptions, UnitsOptions
from .mesh import SEA_ALPHA, SEA_COLOR, IslandMesh, MeshOptions, build_mesh, build_sea_surface, srgb_to_linear
from .texture import PaletteOptions, TextureOptions, texture_png

__all__ = ["write", "gltf_document", "glb_bytes", "CELL_ID_ATTRIBUTE", "GltfOptions", "FORMAT"]


@dataclass(frozen=True)
class GltfOptions(OptionSpec):
    """What the glTF file holds and how it is split."""

    gltf_separate: bool = option(False, "write NAME.gltf + .bin + texture instead of one NAME.glb")
    vertex_colors: bool = option(True, "glTF: leave out COLOR_0 (viewers multiply it into the texture, "
                                 "darkening it)")
    cell_id: bool = option(True, "glTF: leave out the _CELL_ID attribute (for loaders that fail on custom "
                           "attributes, such as panda3d-gltf 1.3)")

CELL_ID_ATTRIBUTE = "_CELL_ID"

_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071
_GLB_MAGIC, _GLB_VERSION = 0x46546C67, 2
_CHUNK_JSON, _CHUNK_BIN = 0x4E4F534A, 0x004E4942


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write ``NAME.glb``, or with ``options.gltf_separate`` ``NAME.gltf`` + ``NAME.bin`` +
    ``NAME.basecolor.png`` (relative URIs); return the paths written."""
    folder = Path(folder)
    if not options.gltf_separate:
        doc, blob = gltf_document(island, options)
        path = folder / f"{name}.glb"
        path.write_bytes(glb_bytes(doc, blob))
        return [path]
    bin_name, png_name = f"{name}.bin", f"{name}.basecolor.png"
    doc, blob, png = gltf_document(island, options, buffer_uri=file_uri(bin_name), image_uri=file_uri(png_name))
    gltf_path, bin_path, png_path = folder / f"{name}.gltf", folder / bin_name, folder / png_name
    gltf_path.write_text(_json_text(doc), encoding="utf-8")
    bin_path.write_bytes(blob)
    png_path.write_bytes(png)
    return [gltf_path, bin_path, png_path]


def file_uri(file_name: str) -> str:
    """A file name beside the .gltf as a relative URI reference (RFC 3986): every byte but the
    unreserved ``A-Z a-z 0-9 - . _ ~`` percent-encoded from UTF-8, so ``a b``, ``%``, ``#``, ``?``
    and ``:`` reach the reader as the file's own name (``a%20b.bin`` is ``a%2520b.bin``) and a
    name with a colon is never read as a scheme."""
    return quote(file_name, safe="")


def gltf_document(island, options, *, buffer_uri: str | None = None, image_uri: str | None = None):
    """The glTF JSON (a dict) and its binary buffer.

    With ``buffer_uri`` / ``image_uri`` unset the texture is embedded in the buffer (for GLB) and
    ``(doc, blob)`` is returned; with them set the buffer and image are referenced by those
    relative URIs and ``(doc, blob, png)`` is returned.
    """
    terrain = build_mesh(island, options)
    png = texture_png(island, options)
    buf = _Buffer()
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
    doc["meshes"].append(_mesh_entry(doc, buf, "Island", terrain, material=0, full=True,
                                      vertex_colors=options.vertex_colors, cell_id=options.cell_id))
    if options.sea:
        sea = build_sea_surface(island, options)
        sea_rgba = [*map(float, srgb_to_linear(np.array(_hex01(SEA_COLOR)))), SEA_ALPHA]
        doc["materials"].append({
            "name": "Sea",
            "pbrMetallicRoughness": {"baseColorFactor": sea_rgba, "metallicFactor": 0.0, "roughnessFactor": 0.1},
            "alphaMode": "BLEND",
        })
        doc["meshes"].append(_mesh_entry(doc, buf, "Sea", sea, material=1, full=False))
        doc["nodes"].append({"name": "Sea", "mesh": 1})
        doc["scenes"][0]["nodes"].append(1)
    if image_uri is None:
        doc["images"].append({"name": "biome texture", "bufferView": buf.view(doc, png), "mimeType": "image/png"})
    else:
        doc["images"].append({"name": "biome texture", "uri": image_uri, "mimeType": "image/png"})
    blob = buf.bytes()
    doc["buffers"].append({"byteLength": len(blob)} if buffer_uri is None
                          else {"byteLength": len(blob), "uri": buffer_uri})
    return (doc, blob) if buffer_uri is None else (doc, blob, png)


def _describe(spec) -> dict:
    entry = {"name": spec.name, "kind": spec.kind, "description": spec.description}
    if spec.unit:
        entry["unit"] = spec.unit
    if spec.labels:
        entry["labels"] = list(spec.labels)
    return entry


def glb_bytes(doc: dict, blob: bytes) -> bytes:
    """A GLB container: 12-byte header, JSON chunk padded with spaces, BIN chunk padded with zeros."""
    text = _json_text(doc).encode("utf-8")
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    total = 12 + 8 + len(text) + 8 + len(blob)
    return b"".join([
        struct.pack("<III", _GLB_MAGIC, _GLB_VERSION, total),
        struct.pack("<II", len(text), _CHUNK_JSON), text,
        struct.pack("<II", len(blob), _CHUNK_BIN), blob,
    ])


def _json_text(doc: dict) -> str:
    # allow_nan=False: a NaN would make invalid JSON; better to fail loudly here.
    return json.dumps(doc, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def _hex01(color: str) -> list[float]:
    return [int(color[i : i + 2], 16) / 255.0 for i in (1, 3, 5)]


class _Buffer:
    """The binary buffer under construction: every piece starts on a 4-byte boundary."""

    def __init__(self) -> None:
        self._parts: list[bytes] = []
        self._length = 0

    def view(self, doc: dict, data: bytes, target: int | None = None) -> int:
        pad = -self._length % 4
        if pad:
            self._parts.append(b"\0" * pad)
            self._length += pad
        entry = {"buffer": 0, "byteOffset": self._length, "byteLength": len(data)}
        if target is not None:
            entry["target"] = target
        self._parts.append(data)
        self._length += len(data)
        doc["bufferViews"].append(entry)
        return len(doc["bufferViews"]) - 1

    def bytes(self) -> bytes:
        return b"".join(self._parts)

    def accessor(self, doc: dict, array: np.ndarray, component: int, kind: str, target: int,
                 bounds: bool = False) -> int:
        dtype = np.float32 if component == _FLOAT else np.uint32
        data = np.ascontiguousarray(array, dtype=dtype)
        entry = {"bufferView": self.view(doc, data.tobytes(), target), "componentType": component,
                 "count": len(data), "type": kind}
        if bounds:
            # min/max of the float32 values actually stored, which the validator compares exactly.
            entry["min"] = [float(v) for v in data.min(axis=0)]
            entry["max"] = [float(v) for v in data.max(axis=0)]
        doc["accessors"].append(entry)
        return len(doc["accessors"]) - 1


def _mesh_entry(doc: dict, buf: _Buffer, name: str, mesh: IslandMesh, material: int, full: bool,
                vertex_colors: bool = True, cell_id: bool = True) -> dict:
    """Accessors for one IslandMesh and the glTF mesh that draws it with ``material``."""
    normals = mesh.vertex_normals / np.linalg.norm(mesh.vertex_normals, axis=1, keepdims=True)
    attributes = {
        "POSITION": buf.accessor(doc, mesh.vertices, _FLOAT, "VEC3", _ARRAY_BUFFER, bounds=True),
        "NORMAL": buf.accessor(doc, normals, _FLOAT, "VEC3", _ARRAY_BUFFER),
    }
    if full:
        attributes["TEXCOORD_0"] = buf.accessor(doc, mesh.uv, _FLOAT, "VEC2", _ARRAY_BUFFER)
        if vertex_colors:
            # glTF multiplies COLOR_0 into the base colour, so with the texture the island renders
            # darker in viewers that honour both; vertex_colors=False leaves the texture alone.
            attributes["COLOR_0"] = buf.accessor(doc, mesh.vertex_colors_linear, _FLOAT, "VEC4", _ARRAY_BUFFER)
        if cell_id:
            attributes[CELL_ID_ATTRIBUTE] = buf.accessor(doc, mesh.cell_of_vertex, _FLOAT, "SCALAR", _ARRAY_BUFFER)
    indices = buf.accessor(doc, mesh.faces.reshape(-1), _UINT, "SCALAR", _ELEMENT_ARRAY_BUFFER)
    return {"name": name, "primitives": [{"attributes": attributes, "indices": indices,
                                          "material": material, "mode": 4}]}


FORMAT = Format(
    "gltf", (".glb", ".gltf", ".bin", ".basecolor.png"),
    "elevation mesh as binary glTF 2.0 with embedded biome texture", write,
    options=(MeshOptions, UnitsOptions, HeightOptions, TextureOptions, PaletteOptions, GltfOptions),
)
