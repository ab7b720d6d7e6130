"""Import one glTF, USD, OBJ, STL or PLY file into a real Blender and write a JSON summary of what Blender built.

Runs inside a Blender executable or inside the PyPI ``bpy`` module::

    blender -b --factory-startup --python-exit-code 1 --python tests/tools/blender_summary.py -- FILE OUT.json
    python tests/tools/blender_summary.py FILE OUT.json          # a Python with ``bpy`` installed

With several FILEs before OUT.json, each is imported into an empty scene in turn and OUT.json holds
a list of their summaries.

``.glb``/``.gltf`` go through ``bpy.ops.import_scene.gltf``, ``.usd``/``.usda``/``.usdc``/``.usdz``
through ``bpy.ops.wm.usd_import``, ``.obj``/``.stl``/``.ply`` through Blender's own mesh importers.
OUT.json gets: Blender version, operator result (or the error),
objects (name, type), per mesh its vertex/face counts, how many faces are shaded smooth, colour
attributes and UV layers, the world
bounding box of all meshes with its dimensions, materials (with the image feeding Base Color, if
any) and images (with their size). Blender is Z-up and metric. Exit status 0 when the operator
finished and made at least one mesh with faces, else 1 (OUT.json is written either way).
"""
import json
import os
import sys
import traceback

# Debian's Blender 3.4 glTF importer still uses ``np.bool``, which numpy 1.24 removed; the builtin
# is exactly what it meant. Must happen before the importer add-on first imports numpy's alias.
try:
    import numpy

    if "bool" not in numpy.__dict__:
        numpy.bool = bool
except ImportError:  # the glTF importer will then fail and say so in "error"
    pass

import bpy  # noqa: E402

GLTF = (".glb", ".gltf")
USD = (".usd", ".usda", ".usdc", ".usdz")
# Mesh formats: the operators moved between Blender versions (3.x import_mesh.*, 4.x wm.*_import).
MESH_OPERATORS = {
    ".obj": ("wm.obj_import", "import_scene.obj"),
    ".stl": ("wm.stl_import", "import_mesh.stl"),
    ".ply": ("wm.ply_import", "import_mesh.ply"),
}


def run_operator(names, path):
    for name in names:
        group, op = name.split(".")
        operator = getattr(getattr(bpy.ops, group), op)
        try:
            operator.get_rna_type()
        except (KeyError, AttributeError):
            continue
        return sorted(operator(filepath=path))
    raise RuntimeError(f"this Blender has none of the operators {', '.join(names)}")


def image_feeding(socket, seen=None):
    """Name of the first image texture upstream of a node socket (through mix/multiply nodes), or None."""
    seen = set() if seen is None else seen
    for link in socket.links:
        node = link.from_node
        if node.name in seen:
            continue
        seen.add(node.name)
        if node.bl_idname == "ShaderNodeTexImage" and node.image is not None:
            return node.image.name
        for upstream in node.inputs:
            found = image_feeding(upstream, seen)
            if found:
                return found
    return None


def material_summary(mat):
    nodes = mat.node_tree.nodes if mat.use_nodes and mat.node_tree else []
    bsdf = next((n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"), None)
    base = bsdf.inputs.get("Base Color") if bsdf is not None else None
    normal = bsdf.inputs.get("Normal") if bsdf is not None else None
    return {
        "name": mat.name,
        "nodes": sorted({n.bl_idname for n in nodes}),
        "base_color_image": image_feeding(base) if base is not None else None,
        # the image feeding the BSDF's Normal (through the Normal Map node the importer adds), if any
        "normal_image": image_feeding(normal) if normal is not None else None,
    }


def mesh_summary(ob):
    me = ob.data
    colors = getattr(me, "color_attributes", None)
    if colors is None:  # Blender < 3.2
        colors = me.vertex_colors
    return {
        "object": ob.name,
        "vertices": len(me.vertices),
        "faces": len(me.polygons),
        # flat shading: polygons Blender shades smooth (with the normals a file gives, or its own)
        "smooth_faces": sum(1 for p in me.polygons if p.use_smooth),
        "color_attributes": [c.name for c in colors],
        "uv_layers": [uv.name for uv in me.uv_layers],
        "materials": [s.material.name for s in ob.material_slots if s.material],
    }


def world_bbox(objects):
    """(min, max) over every vertex of every mesh object, in world space (all objects at once)."""
    lo, hi = [float("inf")] * 3, [float("-inf")] * 3
    for ob in objects:
        m = ob.matrix_world
        for v in ob.data.vertices:
            w = m @ v.co
            for k in range(3):
                lo[k], hi[k] = min(lo[k], w[k]), max(hi[k], w[k])
    return lo, hi


def summarise(path):
    bpy.ops.wm.read_factory_settings(use_empty=True)  # no default cube, camera or light
    out = {"file": os.path.basename(path), "blender": bpy.app.version_string, "result": None, "error": None}
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext in GLTF:
            out["result"] = sorted(bpy.ops.import_scene.gltf(filepath=path))
        elif ext in USD:
            if not getattr(bpy.app.build_options, "usd", False):
                raise RuntimeError(f"Blender {bpy.app.version_string} is built without USD support")
            out["result"] = sorted(bpy.ops.wm.usd_import(filepath=path))
        elif ext in MESH_OPERATORS:
            out["result"] = run_operator(MESH_OPERATORS[ext], path)
        else:
            raise ValueError(f"not a glTF, USD, OBJ, STL or PLY file: {path}")
    except Exception as e:  # operators raise RuntimeError for the errors they report
        out["error"] = f"{type(e).__name__}: {e}"
        out["traceback"] = traceback.format_exc().splitlines()[-8:]
        return out
    meshes = [ob for ob in bpy.context.scene.objects if ob.type == "MESH"]
    out["objects"] = [{"name": ob.name, "type": ob.type} for ob in bpy.context.scene.objects]
    out["meshes"] = [mesh_summary(ob) for ob in meshes]
    if meshes:
        lo, hi = world_bbox(meshes)
        out["bbox"] = {"min": lo, "max": hi, "dimensions": [h - l for l, h in zip(lo, hi)]}
    out["materials"] = [material_summary(m) for m in bpy.data.materials]
    out["images"] = [{"name": im.name, "size": list(im.size), "depth": im.depth, "is_float": im.is_float}
                     for im in bpy.data.images if im.type == "IMAGE"]
    if out["result"] != ["FINISHED"] or not any(m["faces"] for m in out["meshes"]):
        out["error"] = "the import made no mesh with faces"
    return out


def main():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    paths, out_json = [os.path.abspath(a) for a in argv[:-1]], argv[-1]
    # Several files in one Blender (each into an empty scene) save its start-up per file.
    summaries = [summarise(path) for path in paths]
    with open(out_json, "w") as f:
        json.dump(summaries[0] if len(paths) == 1 else summaries, f, indent=1)
    sys.exit(0 if all(s["error"] is None for s in summaries) else 1)


if __name__ == "__main__":
    main()
