"""Load glTF files with Panda3D's glTF loader (panda3d-gltf) and print a JSON summary of each on the last line.

Runs in a Python with ``panda3d`` and ``panda3d-gltf`` (tests/helpers.py makes one under
``.tools/panda3d``)::

    python tests/tools/panda3d_load.py FILE.glb [FILE.glb ...]

Per file: ``error`` (the loader's exception as "Type: message", or None), the tight ``bounds`` of the
loaded model (Panda3D's frame: +Z up, the loader turns glTF's +Y up to it), the names of its
GeomNodes, and the vertex count of all its geoms. No window is opened.
"""
import json
import sys

from panda3d.core import Filename, GeomNode, NodePath, PandaSystem, loadPrcFileData

loadPrcFileData("", "window-type none\naudio-library-name null\nnotify-level error")

import gltf  # noqa: E402  (after the prc settings)
from importlib.metadata import version  # noqa: E402


def summary(path: str) -> dict:
    out = {"file": path, "error": None, "bounds": None, "geom_nodes": [], "vertices": 0}
    try:
        model = gltf.load_model(Filename.from_os_specific(path))
    except Exception as error:  # the loader's own failure is the result
        out["error"] = f"{type(error).__name__}: {error}"
        return out
    root = model if isinstance(model, NodePath) else NodePath(model)
    lo, hi = root.get_tight_bounds()
    out["bounds"] = [list(lo), list(hi)]
    for found in root.find_all_matches("**/+GeomNode"):
        node = found.node()
        assert isinstance(node, GeomNode)
        out["geom_nodes"].append(found.name)
        out["vertices"] += sum(node.get_geom(i).get_vertex_data().get_num_rows() for i in range(node.get_num_geoms()))
    return out


print(json.dumps({"panda3d": PandaSystem.get_version_string(), "panda3d_gltf": version("panda3d-gltf"),
                  "files": [summary(p) for p in sys.argv[1:]]}))
