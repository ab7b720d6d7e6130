"""The ``scatter`` format: vegetation and rock placements as CSV and JSON, one density mask per species, and an instanced glb.

Files (the placements are :func:`exporters.scatterpoints.scatter_points`, the same in every file
and in the USD asset's ``PointInstancer`` with ``--usd-scatter``):

- ``NAME.scatter.csv``: one row per placement, ``x,y,z,yaw,scale,species,biome,cell`` (metres,
  degrees, factor, species name, biome id, cell id);
- ``NAME.scatter.json``: the same rows (``placements``, arrays in ``columns`` order, the species by
  index) with the species table and its rules, the frame and the provenance; ``format``
  ``"islandkit.scatter"``, ``format_version`` 1, JSON Schema ``exporters/schemas/scatter.schema.json``
  (made by :func:`schema`: the contract other tools, such as a Blender scene builder, read);
- ``NAME.scatter.SPECIES.png``: 8-bit greyscale density mask per species at
  ``scatter_raster_size``, 255 the species' highest density (``mask_max_per_ha`` in the JSON), 0
  where it may not stand (water, slope, height, distances); pixel (0, 0) is canvas (0, 0), as
  every PNG of islandkit;
- ``NAME.scatter.glb``: a node ``Scatter`` with one child per species, each a small placeholder
  mesh drawn at every placement with ``EXT_mesh_gpu_instancing`` (TRANSLATION, ROTATION, SCALE);
  in the glTF frame of ``NAME.glb`` (+Y up), so the two files line up when both are imported.

Why a separate glb and not nodes in ``NAME.glb``: the extension is required to read the nodes as
placements (a loader without it would draw each species once, at the origin), and loaders without
it (Godot 3.2, Blender before 3.6, Panda3D) must keep reading the terrain; so the scatter glb
declares it in ``extensionsRequired`` and the terrain glb stays as it was.

Frame of the CSV and JSON: metres, right-handed, +Z up, origin at the canvas centre at sea level,
x east, y north (see :mod:`exporters.scatterpoints`); glTF position ``(x, z, -y)``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from islandkit import provenance
from islandkit.biomes import ALL_BIOMES, hex_to_rgb
from islandkit.formats import Format
from islandkit.progress import report

from .celltext import config_schema, schema_text
from .gltfbin import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, UNSIGNED_SHORT, GltfBuffer, write_glb
from .heights import HeightOptions, UnitsOptions
from .mesh.colors import srgb_to_linear
from .mesh.terrain import MESH_STYLES, MeshOptions
from .scatterpoints import SPECIES, ScatterOptions, Species, mask_suffix, scatter_points
from .texture import png_bytes

__all__ = ["FORMAT", "FORMAT_NAME", "FORMAT_VERSION", "SCHEMA_PATH", "COLUMNS", "placeholder", "write", "schema",
           "gltf_document"]

FORMAT_NAME = "islandkit.scatter"
FORMAT_VERSION = 1
SCHEMA_PATH = Path(__file__).parent / "schemas" / "scatter.schema.json"
SCHEMA_ID = f"urn:islandkit:schema:scatter:{FORMAT_VERSION}"
#: The columns of the CSV and of every row of the JSON's ``placements``.
COLUMNS = ("x", "y", "z", "yaw", "scale", "species", "biome", "cell")
#: Decimals written: positions to 1 mm, yaw to 0.01 deg, scale to 0.001 (the placements are rounded so).
POSITION_DECIMALS, YAW_DECIMALS, SCALE_DECIMALS = 3, 2, 3
EXTENSION = "EXT_mesh_gpu_instancing"
#: The JSON's ``frame``: how its numbers read.
_FRAME_TEXT = {"units": "metres", "up": "+z", "x": "east, (canvas x - size / 2) * meters_per_unit",
               "y": "north, (size / 2 - canvas y) * meters_per_unit",
               "z": "height above sea level on the terrain surface of the glTF and USD meshes",
               "origin": "canvas centre at sea level", "gltf_position": "(x, z, -y)",
               "yaw": "degrees counter-clockwise about +z seen from above"}


def write(island, folder: Path, name: str, options) -> list[Path]:
    """Write the CSV, the JSON, a density mask per species and the instanced glb; return the paths."""
    folder = Path(folder)
    placements = scatter_points(island, options)
    report("export scatter", 1, 5)
    xyz, yaw, scale = placements.xyz, placements.yaw, placements.scale
    names = [sp.name for sp in placements.species]
    paths = [folder / f"{name}.scatter.csv", folder / f"{name}.scatter.json", folder / f"{name}.scatter.glb"]
    _write_csv(paths[0], xyz, yaw, scale, placements, names)
    report("export scatter", 2, 5)
    masks = []
    for sp, raster in zip(placements.species, placements.raster):
        peak = float(raster.max()) if raster.size else 0.0
        image = np.zeros(raster.shape, np.uint8) if peak <= 0 else np.round(raster / peak * 255.0).astype(np.uint8)
        path = folder / f"{name}{mask_suffix(sp.name)}"
        path.write_bytes(png_bytes(image, provenance.text_chunks(island)))
        masks.append((path.name, peak))
        paths.append(path)
    report("export scatter", 3, 5)
    paths[1].write_text(_json_text(island, options, placements, xyz, yaw, scale, masks), encoding="utf-8")
    report("export scatter", 4, 5)
    doc, buf = gltf_document(island, placements, xyz, yaw, scale)
    with open(paths[2], "wb") as fh:
        write_glb(fh, doc, buf)
    return paths


def _write_csv(path: Path, xyz, yaw, scale, placements, names) -> None:
    p, y, s = POSITION_DECIMALS, YAW_DECIMALS, SCALE_DECIMALS
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(COLUMNS) + "\n")
        chunk = 1 << 16
        for lo in range(0, len(placements), chunk):
            hi = lo + chunk
            rows = zip(xyz[lo:hi].tolist(), yaw[lo:hi].tolist(), scale[lo:hi].tolist(),
                       placements.species_index[lo:hi].tolist(), placements.biome[lo:hi].tolist(),
                       placements.cell[lo:hi].tolist())
            fh.write("".join(f"{a:.{p}f},{b:.{p}f},{c:.{p}f},{w:.{y}f},{k:.{s}f},{names[i]},{bi},{ce}\n"
                             for (a, b, c), w, k, i, bi, ce in rows))


def _species_record(sp: Species, index: int, count: int, mask: tuple[str, float], eligible: np.ndarray) -> dict:
    rules = {info.name: getattr(sp, info.name) for info in Species.infos() if info.name not in ("name", "density")}
    return {
        "index": index, "name": sp.name, **rules,
        "density": {ALL_BIOMES[b].name: v for b, v in sorted(sp.densities().items())},
        "count": int(count),
        "eligible_area": {ALL_BIOMES[b].name: round(float(a), 1) for b, a in enumerate(eligible) if a > 0},
        "mask": mask[0], "mask_max_per_ha": round(mask[1], 6),
    }


def _json_text(island, options, placements, xyz, yaw, scale, masks) -> str:
    counts = placements.counts()
    head = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        **provenance.record(island),
        "frame": {**_FRAME_TEXT, "size_m": island.canvas_size * options.meters_per_unit},
        "surface": {"mesh_style": options.mesh_style, "height_scale": options.height_scale,
                    "depth_scale": options.depth_scale, "meters_per_unit": options.meters_per_unit},
        "density_factor": placements.density_factor,
        "biomes": [{"id": b.id, "name": b.name} for b in ALL_BIOMES],
        "species": [_species_record(sp, k, counts[k], masks[k], placements.eligible_area[k])
                    for k, sp in enumerate(placements.species)],
        "columns": list(COLUMNS),
        "count": int(len(placements)),
    }
    text = json.dumps(head, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    p, y, s = POSITION_DECIMALS, YAW_DECIMALS, SCALE_DECIMALS
    parts = [text[:-1], ',"placements":[']
    rows = zip(xyz.tolist(), yaw.tolist(), scale.tolist(), placements.species_index.tolist(),
               placements.biome.tolist(), placements.cell.tolist())
    parts.append(",".join(f"[{a:.{p}f},{b:.{p}f},{c:.{p}f},{w:.{y}f},{k:.{s}f},{i},{bi},{ce}]"
                          for (a, b, c), w, k, i, bi, ce in rows))
    parts.append("]}\n")
    return "".join(parts)


# -- placeholder meshes ------------------------------------------------------------------------------


def placeholder(sp: Species) -> tuple[np.ndarray, np.ndarray]:
    """A small mesh standing for ``sp``: its base at the origin, ``sp.height`` tall at scale 1.

    Returns
    -------
    vertices : (v, 3) float64, metres, +Z up (the frame of the placements)
    faces : (f, 3) int64, counter-clockwise seen from outside
    """
    import trimesh

    h = sp.height

    def at(mesh, dz, sx=1.0, sy=1.0, sz=1.0):
        mesh.apply_scale((sx, sy, sz))
        mesh.apply_translation((0.0, 0.0, dz))
        return mesh

    c = trimesh.creation
    parts = {
        "cone": lambda: [at(c.cylinder(0.04 * h, 0.2 * h, sections=6), 0.1 * h),
                         at(c.cone(0.25 * h, 0.85 * h, sections=8), 0.15 * h)],
        "round": lambda: [at(c.cylinder(0.05 * h, 0.45 * h, sections=6), 0.225 * h),
                          at(c.icosphere(1, 0.32 * h), 0.64 * h)],
        "palm": lambda: [at(c.cylinder(0.035 * h, 0.92 * h, sections=6), 0.46 * h),
                         at(c.cone(0.4 * h, 0.12 * h, sections=7), 0.88 * h)],
        "bush": lambda: [at(c.icosphere(1, 0.5 * h), 0.45 * h, 1.2, 1.2, 1.0)],
        "tuft": lambda: [at(c.cone(0.25 * h, h, sections=5), 0.0)],
        "rock": lambda: [at(c.icosphere(0, 0.5 * h), 0.2 * h, 1.0, 0.8, 0.6)],
    }[sp.shape]()
    mesh = trimesh.util.concatenate(parts)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _flat(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unshared vertices with flat normals, in the glTF frame (+Y up): positions, normals, indices."""
    gl = np.column_stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]])
    tri = gl[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return tri.reshape(-1, 3), np.repeat(n, 3, axis=0), np.arange(3 * len(faces))


def _quaternions_about_up(yaw_deg: np.ndarray) -> np.ndarray:
    """(n, 4) float64 unit quaternions (x, y, z, w) turning ``yaw`` degrees about glTF's +Y, which
    is counter-clockwise seen from above (+Y up, -Z north)."""
    half = np.radians(yaw_deg) / 2.0
    q = np.zeros((len(yaw_deg), 4))
    q[:, 1] = np.sin(half)
    q[:, 3] = np.cos(half)
    return q


def gltf_document(island, placements, xyz, yaw, scale) -> tuple[dict, GltfBuffer]:
    """The scatter glb's JSON and buffer: a ``Scatter`` node with one instanced child per species."""
    doc: dict = {
        "asset": {"version": "2.0", "generator": provenance.SOFTWARE,
                  "extras": {**provenance.record(island), "units": "metres", "up_axis": "+Y",
                             "scatter_format": FORMAT_NAME}},
        "extensionsUsed": [EXTENSION], "extensionsRequired": [EXTENSION],
        "scene": 0, "scenes": [{"name": "Scatter", "nodes": [0]}],
        "nodes": [{"name": "Scatter", "children": []}], "meshes": [], "materials": [], "accessors": [],
        "bufferViews": [], "buffers": [],
    }
    buf = GltfBuffer()
    for k, sp in enumerate(placements.species):
        rows = np.nonzero(placements.species_index == k)[0]
        if len(rows) == 0:
            continue  # an accessor may not be empty: a species with no placement has no node
        pos, nrm, idx = _flat(*placeholder(sp))
        rgb = srgb_to_linear(np.array(hex_to_rgb(sp.color)) / 255.0)
        doc["materials"].append({"name": sp.name, "pbrMetallicRoughness": {
            "baseColorFactor": [*(round(float(v), 6) for v in rgb), 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.9}})
        attributes = {"POSITION": buf.accessor(doc, pos, FLOAT, "VEC3", ARRAY_BUFFER, bounds=True),
                      "NORMAL": buf.accessor(doc, nrm, FLOAT, "VEC3", ARRAY_BUFFER)}
        view = buf.view(doc, np.ascontiguousarray(idx, dtype=np.uint16), ELEMENT_ARRAY_BUFFER)
        doc["accessors"].append({"bufferView": view, "componentType": UNSIGNED_SHORT, "count": len(idx),
                                 "type": "SCALAR"})
        doc["meshes"].append({"name": sp.name, "primitives": [{"attributes": attributes, "indices": len(doc["accessors"]) - 1,
                                                               "material": len(doc["materials"]) - 1}]})
        p = xyz[rows]
        # Instance attributes live in bufferViews without a target (the extension's rule).
        translation = buf.accessor(doc, np.column_stack([p[:, 0], p[:, 2], -p[:, 1]]), FLOAT, "VEC3", None)
        rotation = buf.accessor(doc, _quaternions_about_up(yaw[rows]), FLOAT, "VEC4", None)
        scales = buf.accessor(doc, np.repeat(scale[rows, None], 3, axis=1), FLOAT, "VEC3", None)
        doc["nodes"].append({"name": sp.name, "mesh": len(doc["meshes"]) - 1,
                             "extras": {"species": sp.name, "count": int(len(rows))},
                             "extensions": {EXTENSION: {"attributes": {
                                 "TRANSLATION": translation, "ROTATION": rotation, "SCALE": scales}}}})
        doc["nodes"][0]["children"].append(len(doc["nodes"]) - 1)
    if not doc["nodes"][0]["children"]:
        del doc["nodes"][0]["children"]
    if len(buf):
        doc["buffers"].append({"byteLength": len(buf)})
    for key in ("meshes", "materials", "accessors", "bufferViews", "buffers"):
        if not doc[key]:
            del doc[key]
    if "meshes" not in doc:
        # Nothing placed: no node uses the extension, and the validator flags an unused one.
        del doc["extensionsUsed"], doc["extensionsRequired"]
    return doc, buf


# -- the schema --------------------------------------------------------------------------------------


def schema() -> dict:
    """The JSON Schema of ``NAME.scatter.json`` (``exporters/schemas/scatter.schema.json`` is this,
    written by ``python -m exporters.scatter``; a test checks they are equal)."""
    from islandkit.config import MAX_SEED, config_groups

    rules = {info.name: info.json_schema() for info in Species.infos() if info.name not in ("name", "density")}
    per_biome = {"type": "object", "propertyNames": {"enum": [b.name for b in ALL_BIOMES]},
                 "additionalProperties": {"type": "number", "minimum": 0}}
    species = {
        "type": "object", "additionalProperties": False,
        "required": ["index", "name", *rules, "density", "count", "eligible_area", "mask", "mask_max_per_ha"],
        "properties": {
            "index": {"description": "What the placements' species column holds.", "type": "integer", "minimum": 0},
            "name": {"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_-]*$"},
            **rules,
            "density": {**per_biome, "description": "Placements per hectare of each biome's eligible area "
                        "(before density_factor)."},
            "count": {"type": "integer", "minimum": 0},
            "eligible_area": {**per_biome, "description": "m² of each biome where the rules let it stand."},
            "mask": {"description": "File name of its density mask.", "type": "string"},
            "mask_max_per_ha": {"description": "Density (per ha, after density_factor) that the mask's 255 "
                                "stands for.", "type": "number", "minimum": 0},
        },
    }
    row = {"description": "x, y, z (m), yaw (deg), scale, species index, biome id, cell id.",
           "type": "array", "minItems": 8, "maxItems": 8, "items": False, "prefixItems": [
               {"type": "number"}, {"type": "number"}, {"type": "number"},
               {"type": "number", "minimum": 0, "exclusiveMaximum": 360}, {"type": "number", "exclusiveMinimum": 0},
               {"type": "integer", "minimum": 0}, {"type": "integer", "minimum": 0, "maximum": len(ALL_BIOMES) - 1},
               {"type": "integer", "minimum": 0}]}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "islandkit scatter placements",
        "description": "NAME.scatter.json: every placement of the scatter format, in metres, +z up.",
        "type": "object", "additionalProperties": False,
        "required": ["format", "format_version", "seed", "config", "islandkit_version", "frame", "surface",
                     "density_factor", "biomes", "species", "columns", "count", "placements"],
        "properties": {
            "format": {"const": FORMAT_NAME, "type": "string"},
            "format_version": {"const": FORMAT_VERSION, "type": "integer"},
            "seed": {"$ref": "#/$defs/seed"},
            "config": config_schema(config_groups()),
            "islandkit_version": {"type": "string"},
            "frame": {"description": "How x, y, z, yaw read (text), and the canvas side in metres.",
                      "type": "object", "required": [*_FRAME_TEXT, "size_m"],
                      "properties": {**{k: {"type": "string"} for k in _FRAME_TEXT},
                                     "size_m": {"type": "number", "exclusiveMinimum": 0}}},
            "surface": {"description": "The export options the heights follow (those of the glTF and USD meshes).",
                        "type": "object", "required": ["mesh_style", "height_scale", "depth_scale", "meters_per_unit"],
                        "properties": {"mesh_style": {"type": "string", "enum": list(MESH_STYLES)},
                                       "height_scale": {"type": "number"}, "depth_scale": {"type": "number"},
                                       "meters_per_unit": {"type": "number"}}},
            "density_factor": {"type": "number", "minimum": 0},
            "biomes": {"type": "array", "items": {"type": "object", "required": ["id", "name"], "properties": {
                "id": {"type": "integer", "minimum": 0}, "name": {"type": "string"}}}},
            "species": {"type": "array", "items": {"$ref": "#/$defs/species"}},
            "columns": {"type": "array", "const": list(COLUMNS)},
            "count": {"type": "integer", "minimum": 0},
            "placements": {"type": "array", "items": row},
        },
        "$defs": {"seed": {"type": "integer", "minimum": 0, "maximum": MAX_SEED}, "species": species},
    }


# The built-in species' masks are declared; a rules file's own species add theirs through
# ScatterOptions.file_suffixes (checked against the 255-byte name limit before any work).
FORMAT = Format("scatter", (".scatter.csv", ".scatter.json", ".scatter.glb", *(mask_suffix(s.name) for s in SPECIES)),
                "vegetation and rock placements per biome (CSV, JSON, density masks, instanced glb)", write,
                options=(ScatterOptions, MeshOptions, HeightOptions, UnitsOptions), uses=("scatter",),
                order=48)

if __name__ == "__main__":  # python -m exporters.scatter: rewrite the shipped schema
    SCHEMA_PATH.write_text(schema_text(schema()), encoding="utf-8")
    print(SCHEMA_PATH)
