"""Open a saved .blend in a real Blender (or the PyPI ``bpy`` module) and write a JSON summary of what it holds.

    python tests/tools/blend_summary.py FILE.blend OUT.json          # a Python with bpy
    blender -b --factory-startup --python tests/tools/blend_summary.py -- FILE.blend OUT.json

OUT.json: Blender version; objects (name, type, collections, parent, vertex count of meshes, spline
and point counts of curves, custom properties that are plain values; world positions of the curves' points and of the
``Water`` mesh's vertices); per object with a Geometry
Nodes modifier the instances the evaluated scene holds of it, by instanced object name (counted
from ``depsgraph.object_instances``, so the modifier really runs) and, in ``placed``, the location,
scale and turn about +Z (radians) of its first 50; materials with the images of
their image nodes and which of those nodes are linked to something; and ``error``.
"""
import json
import sys
import traceback

import bpy

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
path, out = args[0], args[1]
summary = {"blender": bpy.app.version_string, "error": None, "objects": [], "instances": {}, "placed": {}, "materials": {}}
try:
    bpy.ops.wm.open_mainfile(filepath=path)
    for obj in bpy.data.objects:
        entry = {"name": obj.name, "type": obj.type, "collections": sorted(c.name for c in obj.users_collection),
                 "parent": obj.parent.name if obj.parent else None, "hide_render": obj.hide_render,
                 "properties": {k: obj[k] for k in obj.keys() if isinstance(obj[k], (int, float, str))}}
        if obj.type == "MESH":
            entry["vertices"] = len(obj.data.vertices)
            if obj.name == "Water":  # where the river curves must lie, as Blender's glTF importer placed it
                entry["world_vertices"] = [list(obj.matrix_world @ v.co) for v in obj.data.vertices]
            entry["materials"] = [m.name for m in obj.data.materials if m]
        if obj.type == "CURVE":
            entry["splines"] = len(obj.data.splines)
            entry["points"] = sum(len(s.points) for s in obj.data.splines)
            entry["world_points"] = [list(obj.matrix_world @ p.co.xyz) for s in obj.data.splines for p in s.points]
            entry["radii"] = [p.radius for s in obj.data.splines for p in s.points]
        summary["objects"].append(entry)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for inst in depsgraph.object_instances:
        if inst.is_instance and inst.parent is not None:
            by = summary["instances"].setdefault(inst.parent.original.name, {})
            name = inst.object.original.name if inst.object.original else inst.object.name
            by[name] = by.get(name, 0) + 1
            placed = summary["placed"].setdefault(inst.parent.original.name, [])
            if len(placed) < 50:  # location, uniform scale and turn about +Z of the first instances
                m = inst.matrix_world
                loc, rot, scale = m.decompose()
                placed.append([*loc, scale[0], rot.to_euler().z])
    for material in bpy.data.materials:
        if not material.use_nodes:
            continue
        images = {}
        for node in material.node_tree.nodes:
            if node.type == "TEX_IMAGE" and node.image is not None:
                images[node.label or node.name] = {"file": bpy.path.basename(node.image.filepath),
                                                   "linked": any(s.is_linked for s in node.outputs)}
        summary["materials"][material.name] = images
except Exception as error:  # the summary says what failed
    summary["error"] = f"{type(error).__name__}: {error}"
    summary["traceback"] = traceback.format_exc().splitlines()
with open(out, "w") as fh:
    json.dump(summary, fh, indent=1)
