"""The Blender scene builder: one ``.blend`` from an export folder: terrain and water from the glb, river curves, scatter instances and a material on the masks.

Not a format: a script that runs inside Blender (or the PyPI ``bpy`` module) on what
``islandkit export`` wrote::

    python -m exporters.blender_scene DIR                 # islandkit's Python: runs bpy if it has it,
                                                          # else `blender` from PATH (or --blender EXE)
    blender -b --python exporters/blender_scene.py -- DIR # inside Blender itself
    python exporters/blender_scene.py DIR                 # a Python with `pip install bpy`

It reads ``DIR/NAME.glb`` (required; ``--name NAME`` where the folder holds several islands) and
whichever of these are there, and writes ``DIR/NAME.blend`` (``--out FILE``), atomically:

- ``NAME.glb`` through Blender's glTF importer: the ``Island`` terrain (or its ``Tile_*`` children),
  ``Water``, ``Sea``; a collision node (``IslandCollision-colonly``) is kept hidden, for display only.
- ``NAME.rivers.json``: one curve object per river, ``River.<id>``, in the collection ``Rivers``:
  a poly spline through its points, turned from glTF's +Y up to Blender's +Z up as the glTF importer
  turns the mesh, ``(x, y, z) -> (x, -z, y)``, so the curves lie on the imported water; each point's
  radius is half the river's width there (give the curve a bevel depth of 1 to see the river's
  width), and the object's custom properties hold ``strahler``, ``joins`` and ``mouth``.
- ``NAME.scatter.json`` (the ``scatter`` format; its frame is already +Z up): per species a
  placeholder mesh (a cone, ``height`` tall, in the species' ``color``) in the hidden collection
  ``Scatter Prototypes``, and an object ``Scatter.<species>`` in ``Scatter`` whose vertices are the
  placements, with ``yaw`` (radians) and ``scale`` point attributes and a Geometry Nodes modifier
  instancing the placeholder on every point; skipped when the file is absent.
- A material ``IslandTerrain`` on the terrain: Base Color from ``NAME.png`` (else the glb's embedded
  texture), a Normal Map from ``NAME.normal.png``, Roughness from ``NAME.water.png`` (water glossy,
  land rough), and every other mask in the folder (``NAME.masks*.png`` splat maps, ``NAME.mask.*.png``
  terrain masks, ``NAME.layer.*.png`` weightmaps, ``NAME.scatter.*.png`` densities: any ``NAME.*.png``
  but the heightmap and normal map) as a non-colour image node, labelled, for a user's own mixing. Images stay files beside the ``.blend`` (paths relative to it).

Debian's Blender 3.4 glTF importer still uses ``numpy.bool``, which numpy 1.24 removed; this script
puts the alias back (``numpy.bool = bool``, what it meant) before importing. It imports nothing of
islandkit's (Blender's own Python does not have it), only the standard library and ``bpy``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

#: Files of an export that are not masks for the material (heightmaps and their sidecars, the normal map).
NOT_MASKS = (".height.png", ".normal.png", ".normalmap.png", ".basecolor.png", ".preview.png")
TERRAIN_MATERIAL = "IslandTerrain"


class SceneError(Exception):
    """What was wrong with the folder or the arguments: one line for the user."""


# -- the command -------------------------------------------------------------------------------------


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m exporters.blender_scene",
                                description="Build a .blend from an islandkit export folder (terrain, water, "
                                            "river curves, scatter instances, a material on the masks).")
    p.add_argument("dir", type=Path, metavar="DIR", help="the export folder (holding NAME.glb)")
    p.add_argument("--name", help="the island's file stem, where DIR holds more than one NAME.glb")
    p.add_argument("--out", type=Path, metavar="FILE.blend", help="where to write (default DIR/NAME.blend)")
    p.add_argument("--blender", metavar="EXE", help="the Blender to run where this Python has no bpy "
                                                    "(default: env BLENDER, else blender on PATH)")
    return p.parse_args(argv)


def find_island(folder: Path, name: str | None) -> str:
    """The island's stem in ``folder``: ``name`` if given (its glb must be there), else the one glb's."""
    if not folder.is_dir():
        raise SceneError(f"{folder}: not a folder (give the folder islandkit export wrote)")
    if name is not None:
        if not (folder / f"{name}.glb").is_file():
            raise SceneError(f"{folder / (name + '.glb')}: not found (export with -f gltf, without --gltf-separate)")
        return name
    stems = sorted(p.name[:-4] for p in folder.glob("*.glb") if not p.name.endswith(".scatter.glb"))
    if not stems:
        raise SceneError(f"{folder}: no NAME.glb here (export with -f gltf, without --gltf-separate)")
    if len(stems) > 1:
        raise SceneError(f"{folder}: {len(stems)} islands ({', '.join(stems[:5])}{', ...' if len(stems) > 5 else ''}); "
                         "say which with --name NAME")
    return stems[0]


def main(argv: list[str] | None = None) -> int:
    """Build the scene in this process (bpy importable) or in Blender (``blender -b --python``)."""
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = parse_args(argv)
    try:
        name = find_island(args.dir, args.name)
        out = args.out if args.out is not None else args.dir / f"{name}.blend"
        if out.suffix != ".blend":
            raise SceneError(f"--out {out}: must end in .blend")
        try:
            import bpy  # noqa: F401
        except ImportError:
            return _run_in_blender(args, argv)
        counts = build(args.dir, name, out)
    except SceneError as error:
        print(f"blender_scene: {error}", file=sys.stderr)
        return 2
    print(f"blender_scene: wrote {out} ({', '.join(f'{k} {v}' for k, v in counts.items())})")
    return 0


def _run_in_blender(args: argparse.Namespace, argv: list[str]) -> int:
    blender = args.blender or os.environ.get("BLENDER") or shutil.which("blender")
    if blender is None or shutil.which(blender) is None:
        raise SceneError("this Python has no bpy and no Blender was found: install Blender (Debian: apt-get install "
                         "blender python3-numpy), give --blender EXE, or pip install bpy")
    command = [blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(Path(__file__).resolve()),
               "--", *[a for a in argv]]
    return subprocess.run(command).returncode


# -- the scene ---------------------------------------------------------------------------------------


def build(folder: Path, name: str, out: Path) -> dict:
    """Build the scene from ``folder``'s files of island ``name`` and save it to ``out`` (atomically:
    a temporary file beside it, then renamed). Returns what it made, by kind."""
    _numpy_bool()
    import bpy

    folder = Path(folder).resolve()
    out = Path(out).resolve()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0
    counts = {}
    imported = _import_glb(folder / f"{name}.glb")
    counts["objects from the glb"] = len(imported)
    terrain = [o for o in imported if o.type == "MESH" and (o.name == "Island" or o.name.startswith("Tile_"))]
    if terrain:
        _terrain_material(terrain, folder, name)
    rivers = folder / f"{name}.rivers.json"
    if rivers.is_file():
        counts["river curves"] = _rivers(json.loads(rivers.read_text(encoding="utf-8")))
    scatter = folder / f"{name}.scatter.json"
    if scatter.is_file():
        counts["scatter instances"] = _scatter(json.loads(scatter.read_text(encoding="utf-8")))
    _sun()
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.stem}.partial.blend")
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(partial), relative_remap=True, check_existing=False)
        os.replace(partial, out)
    finally:
        for leftover in (partial, partial.with_name(partial.name + "1")):
            if leftover.exists():
                leftover.unlink()
    return counts


def _numpy_bool() -> None:
    # Debian's Blender 3.4 glTF importer uses np.bool, which numpy 1.24 removed; the builtin is
    # what it meant. Must happen before the add-on first imports it.
    try:
        import numpy
    except ImportError:
        return
    if "bool" not in numpy.__dict__:
        numpy.bool = bool


def _import_glb(path: Path) -> list:
    import bpy

    before = set(bpy.data.objects)
    result = bpy.ops.import_scene.gltf(filepath=str(path))
    if "FINISHED" not in result:
        raise SceneError(f"{path}: Blender's glTF importer did not finish ({sorted(result)})")
    objects = [o for o in bpy.data.objects if o not in before]
    for obj in objects:
        if obj.name.endswith("-colonly"):  # the engines' collider: shown as wire, never rendered
            obj.display_type = "WIRE"
            obj.hide_render = True
            obj.hide_set(True)
    return objects


def _image(path: Path, colour: bool):
    import bpy

    image = bpy.data.images.load(str(path), check_existing=True)
    if not colour:
        image.colorspace_settings.name = "Non-Color"
    return image


def _image_node(nodes, label: str, path: Path, location: tuple) -> object:
    """A non-colour Image Texture node reading ``path``, labelled."""
    node = nodes.new("ShaderNodeTexImage")
    node.label = node.name = label
    node.image = _image(path, colour=False)
    node.location = location
    return node


def _terrain_material(objects: list, folder: Path, name: str) -> None:
    """``IslandTerrain`` on every terrain object: texture, normal map, water roughness, the masks."""
    import bpy

    material = bpy.data.materials.new(TERRAIN_MATERIAL)
    material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Roughness"].default_value = 1.0
    texture = folder / f"{name}.png"
    base = nodes.new("ShaderNodeTexImage")
    base.label = base.name = "Biome texture"
    base.location = (-700, 300)
    if texture.is_file():
        base.image = _image(texture, colour=True)
    else:  # the glb's embedded texture
        embedded = [n.image for o in objects for slot in o.material_slots if slot.material and slot.material.use_nodes
                    for n in slot.material.node_tree.nodes if n.type == "TEX_IMAGE" and n.image]
        base.image = embedded[0] if embedded else None
    if base.image is not None:
        links.new(base.outputs["Color"], bsdf.inputs["Base Color"])
    normal = folder / f"{name}.normal.png"
    if normal.is_file():
        tex = _image_node(nodes, "Normal map", normal, (-700, -300))
        node = nodes.new("ShaderNodeNormalMap")
        node.location = (-350, -300)
        links.new(tex.outputs["Color"], node.inputs["Color"])
        links.new(node.outputs["Normal"], bsdf.inputs["Normal"])
    water = folder / f"{name}.water.png"
    if water.is_file():
        tex = _image_node(nodes, "Water mask", water, (-700, 0))
        ramp = nodes.new("ShaderNodeMapRange")  # 0 (land) -> roughness 1, 1 (water) -> 0.1
        ramp.location = (-350, 0)
        ramp.inputs["To Min"].default_value = 1.0
        ramp.inputs["To Max"].default_value = 0.1
        links.new(tex.outputs["Color"], ramp.inputs["Value"])
        links.new(ramp.outputs["Result"], bsdf.inputs["Roughness"])
    known = {f"{name}.png", f"{name}.water.png"}
    # The splat masks (NAME.masks0.png ...), terrain masks (NAME.mask.flow.png ...), biome weightmaps
    # (NAME.layer.forest.png ...) and scatter densities (NAME.scatter.conifer.png ...); tiles'
    # files (NAME_x0_y0.*) do not match.
    masks = sorted(p for p in folder.glob(f"{name}.*.png")
                   if p.name not in known and not any(p.name.endswith(s) for s in NOT_MASKS))
    for k, path in enumerate(masks):
        _image_node(nodes, f"Mask {path.name[len(name) + 1:-4]}", path, (-1100, 300 - 280 * k))
    material["islandkit_masks"] = [p.name for p in masks]
    for obj in objects:
        obj.data.materials.clear()
        obj.data.materials.append(material)


def _collection(name: str):
    import bpy

    collection = bpy.data.collections.new(name)
    bpy.context.scene.collection.children.link(collection)
    return collection


def _rivers(doc: dict) -> int:
    """One poly curve per river, glTF's +Y up turned to +Z up; returns how many."""
    import bpy

    rivers = doc.get("rivers", [])
    if not rivers:
        return 0
    collection = _collection("Rivers")
    for river in rivers:
        curve = bpy.data.curves.new(f"River.{river['id']:04d}", type="CURVE")
        curve.dimensions = "3D"
        spline = curve.splines.new("POLY")
        points = river["points"]
        spline.points.add(len(points) - 1)
        flat = []
        for x, y, z in points:
            flat += [x, -z, y, 1.0]  # glTF (x, y up, z) -> Blender (x, -z, y), w = 1
        spline.points.foreach_set("co", flat)
        spline.points.foreach_set("radius", [0.5 * w for w in river["width"]])
        obj = bpy.data.objects.new(curve.name, curve)
        obj["strahler"], obj["joins"], obj["mouth"] = river["strahler"], river["joins"], river["mouth"]
        collection.objects.link(obj)
    return len(rivers)


def _scatter(doc: dict) -> int:
    """Per species a placeholder and a points object instancing it with Geometry Nodes; returns the placements."""
    import bpy

    columns = doc["columns"]
    at = {c: columns.index(c) for c in ("x", "y", "z", "yaw", "scale", "species")}
    rows = doc["placements"]
    species = sorted(doc["species"], key=lambda s: s["index"])
    prototypes = _collection("Scatter Prototypes")
    prototypes.hide_render = True
    placed = _collection("Scatter")
    total = 0
    for sp in species:
        mine = [r for r in rows if r[at["species"]] == sp["index"]]
        if not mine:
            continue
        proto = _placeholder(sp)
        prototypes.objects.link(proto)
        proto.hide_set(True)
        mesh = bpy.data.meshes.new(f"Scatter.{sp['name']}")
        mesh.vertices.add(len(mine))
        mesh.vertices.foreach_set("co", [v for r in mine for v in (r[at["x"]], r[at["y"]], r[at["z"]])])
        for attr, values in (("yaw", [math.radians(r[at["yaw"]]) for r in mine]), ("scale", [r[at["scale"]] for r in mine])):
            mesh.attributes.new(attr, "FLOAT", "POINT").data.foreach_set("value", values)
        mesh.update()
        obj = bpy.data.objects.new(mesh.name, mesh)
        obj["species"] = sp["name"]
        placed.objects.link(obj)
        modifier = obj.modifiers.new("Instances", "NODES")
        modifier.node_group = _instancer(proto)
        total += len(mine)
    return total


def _placeholder(sp: dict):
    """A cone standing on the origin, ``height`` tall, in the species' colour."""
    import bmesh
    import bpy

    height = float(sp.get("height", 1.0))
    mesh = bpy.data.meshes.new(f"Placeholder.{sp['name']}")
    bm = bmesh.new()
    bmesh.ops.create_cone(bm, cap_ends=True, segments=8, radius1=0.3 * height, radius2=0.0, depth=height)
    bmesh.ops.translate(bm, verts=bm.verts, vec=(0.0, 0.0, 0.5 * height))
    bm.to_mesh(mesh)
    bm.free()
    colour = sp.get("color", "#808080").lstrip("#")
    material = bpy.data.materials.new(f"Placeholder.{sp['name']}")
    srgb = [int(colour[i:i + 2], 16) / 255.0 for i in (0, 2, 4)]
    material.diffuse_color = (*[(c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4) for c in srgb], 1.0)
    mesh.materials.append(material)
    return bpy.data.objects.new(mesh.name, mesh)


def _instancer(proto):
    """A Geometry Nodes group: ``proto`` (as an instance) on every point, turned by ``yaw`` about +Z,
    scaled by ``scale``. Works with Blender 3.4's node-group sockets and 4.x's interface."""
    import bpy

    group = bpy.data.node_groups.new(f"Instance {proto.name}", "GeometryNodeTree")
    if hasattr(group, "interface"):  # Blender 4.0 and later
        group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    else:
        group.inputs.new("NodeSocketGeometry", "Geometry")
        group.outputs.new("NodeSocketGeometry", "Geometry")
    nodes, links = group.nodes, group.links
    start, end = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = proto
    if "As Instance" in info.inputs:
        info.inputs["As Instance"].default_value = True
    on_points = nodes.new("GeometryNodeInstanceOnPoints")
    yaw, scale = nodes.new("GeometryNodeInputNamedAttribute"), nodes.new("GeometryNodeInputNamedAttribute")
    for node, attr in ((yaw, "yaw"), (scale, "scale")):
        node.data_type = "FLOAT"
        node.inputs["Name"].default_value = attr
    euler = nodes.new("ShaderNodeCombineXYZ")
    links.new(_attribute_output(yaw), euler.inputs["Z"])
    rotation = euler.outputs["Vector"]
    if on_points.inputs["Rotation"].type == "ROTATION":  # Blender 4.x: a rotation socket, from Euler angles
        convert = nodes.new("FunctionNodeEulerToRotation")
        links.new(rotation, convert.inputs[0])
        rotation = convert.outputs[0]
    links.new(start.outputs[0], on_points.inputs["Points"])
    links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    links.new(rotation, on_points.inputs["Rotation"])
    links.new(_attribute_output(scale), on_points.inputs["Scale"])
    links.new(on_points.outputs["Instances"], end.inputs[0])
    return group


def _attribute_output(node):
    """The float output of a Named Attribute node (3.x has one output per data type, all named "Attribute")."""
    for socket in node.outputs:
        if socket.name == "Attribute" and socket.type == "VALUE" and socket.enabled:
            return socket
    return node.outputs[0]


def _sun() -> None:
    import bpy

    light = bpy.data.lights.new("Sun", "SUN")
    light.energy = 3.0
    obj = bpy.data.objects.new("Sun", light)
    obj.rotation_euler = (math.radians(50), 0.0, math.radians(135))
    bpy.context.scene.collection.objects.link(obj)


if __name__ == "__main__":
    sys.exit(main())
