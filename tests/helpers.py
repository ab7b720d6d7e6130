"""Shared test helpers: the glTF validator and GLB reader, JSON Schema validators, USD checks, a shoelace oracle, importer drivers.

In full: the Khronos glTF-Validator runner, the GLB and accessor readers, the JSON Schema validators
for the region list and GeoJSON, the USD validation and stage helpers, a shoelace area/centroid
oracle, and the real-importer drivers (Blender, Blender-as-a-module, Godot).

Test modules import what they need from here (``from helpers import ...``; pytest puts ``tests/``
on ``sys.path``) and never from each other. Importing this module needs nothing beyond numpy and
pytest: node, jsonschema, usd-core, Blender and Godot are looked for only when a helper that needs
one is called, and the calling test is skipped, saying what is missing, when it is not there.
"""
from __future__ import annotations

import copy
import functools
import hashlib
import io
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np
import pytest

from islandkit.batch.worker import _HOOK_CRASH, _HOOK_CRASH_ONCE, _HOOK_DELAY, _HOOK_FAIL

if TYPE_CHECKING:  # only for the annotations; pxr and jsonschema are imported when used
    import jsonschema
    from pxr import Sdf, Usd

__all__ = [
    "REPO",
    "TOOLS",
    # glTF
    "VALIDATOR_SCRIPT",
    "VALIDATOR_PACKAGE",
    "gltf_validator_report",
    "read_glb",
    "read_accessor",
    "read_primitives",
    "read_quantized_node",
    "assert_within_half_step",
    # JSON Schema
    "regions_validator",
    "geojson_validator",
    "rivers_validator",
    # USD
    "usd_validate",
    "assert_usd_valid",
    "usd_referenced",
    "usd_asset_paths",
    "usd_material_of",
    # geometry oracle
    "shoelace",
    # real importers
    "IMPORTER_TIMEOUT",
    "BPY_VENV_PYTHON",
    "blender_summary",
    "bpy_python",
    "bpy_summary",
    "godot_summary",
    # a real Dask cluster
    "free_port",
    "dask_cluster_on_localhost",
    "ARKIT_USD_CORE",
    "three_summary",
    "arkit_check",
    "panda3d_summary",
    "tool_python",
]

REPO = Path(__file__).resolve().parents[1]
TOOLS = REPO / "tests" / "tools"


# -- glTF: the Khronos validator and a GLB reader ------------------------------------------------------

VALIDATOR_SCRIPT = TOOLS / "validate_gltf.mjs"
VALIDATOR_PACKAGE = "gltf-validator@2.0.0-dev.3.10"


def _npm_install(*packages: str) -> None:
    """``npm install`` into ``<repo>/.tools/node``, one process at a time: pytest-xdist's workers may
    all find a tool missing at once, and two npm runs in one prefix corrupt it."""
    import fcntl

    prefix = REPO / ".tools" / "node"
    prefix.mkdir(parents=True, exist_ok=True)
    with open(prefix / ".install.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        subprocess.run(["npm", "install", "--silent", "--no-audit", "--no-fund", "--prefix", str(prefix), *packages],
                       capture_output=True, timeout=300)


def _run_validator(node: str, path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([node, str(VALIDATOR_SCRIPT), str(path)], capture_output=True, text=True, timeout=60)


def gltf_validator_report(path: Path) -> dict:
    """The Khronos glTF-Validator's JSON report on ``path`` (.glb or .gltf), run through node.

    Skips the test when node is not installed. On first use in a checkout it installs the validator
    with npm into ``<repo>/.tools/node`` (or uses env GLTF_VALIDATOR_DIR); when node is there but the
    validator cannot be found, the test fails saying how to install it.
    """
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed, so the Khronos glTF-Validator cannot run")
    run = _run_validator(node, path)
    if run.returncode == 3 and not os.environ.get("GLTF_VALIDATOR_DIR") and shutil.which("npm"):
        # First use on this checkout: install the validator where the script looks for it.
        _npm_install(VALIDATOR_PACKAGE)
        run = _run_validator(node, path)
    if run.returncode == 3:
        where = os.environ.get("GLTF_VALIDATOR_DIR") or REPO / ".tools" / "node"
        pytest.fail(
            f"node is present but gltf-validator is not installed in {where}; install it with\n"
            f"  npm install --prefix {REPO / '.tools' / 'node'} {VALIDATOR_PACKAGE}\n"
            f"({run.stderr.strip()})"
        )
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


AJV_PACKAGES = ("ajv-cli@5.0.0", "ajv-formats@3.0.1")


THREE_PACKAGE = "three@0.171.0"


def three_summary(path: Path) -> dict:
    """What three.js's GLTFLoader (under Node.js, ``tests/tools/three_load.mjs``) builds from a
    .glb: every object's name, type, whether it is an InstancedMesh and its instance count.

    Skips the test when node is not installed; installs three with npm into ``<repo>/.tools/node``
    on first use (or uses env THREE_DIR)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed (three.js runs under Node.js)")
    script = TOOLS / "three_load.mjs"
    run = subprocess.run([node, str(script), str(path)], capture_output=True, text=True, timeout=120)
    if run.returncode == 3 and not os.environ.get("THREE_DIR") and shutil.which("npm"):
        _npm_install(THREE_PACKAGE)
        run = subprocess.run([node, str(script), str(path)], capture_output=True, text=True, timeout=120)
    if run.returncode != 0:
        pytest.fail(f"three.js could not load {path.name} (exit {run.returncode}): {run.stderr[-2000:]}")
    return json.loads(run.stdout)


def ajv(*args: str) -> subprocess.CompletedProcess:
    """Run ajv-cli (the JSON Schema validator JavaScript tools use) with ``args``.

    Skips without node; installs ajv-cli with npm into ``<repo>/.tools/node`` on first use.
    """
    if shutil.which("node") is None:
        pytest.skip("node is not installed, so ajv cannot run")
    binary = REPO / ".tools" / "node" / "node_modules" / ".bin" / "ajv"
    if not binary.exists() and shutil.which("npm"):
        _npm_install(*AJV_PACKAGES)
    if not binary.exists():
        pytest.fail(f"ajv-cli is not installed; install it with npm install --prefix {REPO / '.tools' / 'node'} "
                    + " ".join(AJV_PACKAGES))
    return subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=120)


def read_glb(path: Path) -> tuple[dict, bytes]:
    """(JSON chunk parsed, BIN chunk bytes) of a GLB file, asserting the container layout on the way:
    magic ``glTF``, version 2, the total length, a JSON then a BIN chunk, both 4-byte aligned."""
    data = Path(path).read_bytes()
    magic, version, total = struct.unpack_from("<III", data, 0)
    assert (magic, version, total) == (0x46546C67, 2, len(data))
    json_len, json_type = struct.unpack_from("<II", data, 12)
    assert json_type == 0x4E4F534A and json_len % 4 == 0
    bin_len, bin_type = struct.unpack_from("<II", data, 20 + json_len)
    assert bin_type == 0x004E4942 and bin_len % 4 == 0
    assert 28 + json_len + bin_len == len(data)
    return json.loads(data[20 : 20 + json_len]), data[28 + json_len :]


_COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


def read_accessor(doc: dict, blob: bytes, index: int, *, decode: bool = False) -> np.ndarray:
    """Accessor ``index`` of a GLB as an (count,) or (count, width) array of its stored values
    (any component type, the accessor's ``byteOffset`` and the bufferView's ``byteStride``
    honoured). With ``decode``, a ``normalized`` accessor is turned into floats by glTF's
    equations (``max(c / 32767, -1)`` for shorts, ``c / 65535`` for unsigned shorts, ...)."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_COMPONENT_DTYPES[acc["componentType"]])
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    stride = view.get("byteStride", dtype.itemsize * width)
    offset = view["byteOffset"] + acc.get("byteOffset", 0)
    count = acc["count"]
    assert count == 0 or offset + stride * (count - 1) + dtype.itemsize * width <= view["byteOffset"] + view["byteLength"]
    out = np.ndarray((count, width), dtype=dtype, buffer=blob, offset=offset, strides=(stride, dtype.itemsize)).copy()
    if decode and acc.get("normalized"):
        top = float(np.iinfo(dtype).max)
        out = out / top if np.iinfo(dtype).min == 0 else np.maximum(out / top, -1.0)
    return out if width > 1 else out[:, 0]


def read_primitives(doc: dict, blob: bytes, mesh: int, *, decode: bool = True) -> dict:
    """All primitives of glTF mesh ``mesh`` put together as one mesh: ``{semantic: (v, ...)
    array}`` of every attribute (decoded, see :func:`read_accessor`), ``"faces"`` (f, 3) int64
    into them, and ``"pieces"``, each primitive's (vertex count, index component type)."""
    out: dict = {}
    faces, pieces, offset = [], [], 0
    for prim in doc["meshes"][mesh]["primitives"]:
        count = None
        for semantic, index in prim["attributes"].items():
            values = read_accessor(doc, blob, index, decode=decode)
            out.setdefault(semantic, []).append(values)
            count = len(values)
        f = read_accessor(doc, blob, prim["indices"]).astype(np.int64).reshape(-1, 3)
        faces.append(f + offset)
        pieces.append((count, doc["accessors"][prim["indices"]]["componentType"]))
        offset += count
    result = {k: np.concatenate(v) for k, v in out.items()}
    result["faces"] = np.concatenate(faces)
    result["pieces"] = pieces
    return result


def read_quantized_node(doc: dict, blob: bytes, node: dict) -> dict:
    """The KHR_mesh_quantization mesh of ``node``, all primitives together (:func:`read_primitives`),
    with ``"metres"``: POSITION decoded by the node's translation and scale. Asserts on the way
    that positions are normalised int16 padded to 8 bytes and that each primitive's POSITION
    ``min``/``max`` are its stored integers' (what the validator compares)."""
    for prim in doc["meshes"][node["mesh"]]["primitives"]:
        acc = doc["accessors"][prim["attributes"]["POSITION"]]
        assert acc["componentType"] == 5122 and acc["normalized"]
        assert doc["bufferViews"][acc["bufferView"]]["byteStride"] == 8
        raw = read_accessor(doc, blob, prim["attributes"]["POSITION"])
        assert acc["min"] == raw.min(axis=0).tolist() and acc["max"] == raw.max(axis=0).tolist()
    mesh = read_primitives(doc, blob, node["mesh"])
    mesh["metres"] = np.asarray(node["translation"]) + np.asarray(node["scale"]) * mesh["POSITION"]
    return mesh


def assert_within_half_step(decoded: np.ndarray, expected: np.ndarray, node: dict) -> None:
    """Decoded int16 positions are within half a quantization step (scale / 32767 / 2) of ``expected``."""
    half = np.asarray(node["scale"])
    assert decoded.shape == expected.shape
    assert (np.abs(decoded - expected).max(axis=0) <= half / 32767.0 * 0.5 + 1e-9).all()


# -- JSON Schema validators ----------------------------------------------------------------------------


def _jsonschema():
    return pytest.importorskip("jsonschema", reason="jsonschema (in the test extra) validates the exported files")


def _schemas() -> dict[str, dict]:
    """The shipped schemas by file name, each checked against the 2020-12 meta-schema by the
    reference implementation (``jsonschema``): read and checked once a process (the check takes
    about half a second, and many tests make validators), a fresh copy for each caller."""
    return copy.deepcopy(_checked_schemas())


@functools.lru_cache(maxsize=None)
def _checked_schemas() -> dict[str, dict]:
    from exporters import regions

    meta = _jsonschema().Draft202012Validator
    schemas = {f: json.loads((regions.SCHEMA_PATH.parent / f).read_text(encoding="utf-8"))
               for f in ("regions.schema.json", "geojson.schema.json", "rivers.schema.json")}
    for schema in schemas.values():
        meta.check_schema(schema)
    return schemas


def _fast_validator(schema: dict, **kwargs):
    """A draft 2020-12 validator with format checks from ``jsonschema-rs`` (the Rust implementation:
    60x faster than ``jsonschema`` on a 3000-cell region list, 4 s to 0.06 s). Same methods:
    ``is_valid``, ``iter_errors``, ``validate``; ``test_regions`` checks the two agree."""
    import jsonschema_rs

    return jsonschema_rs.Draft202012Validator(schema, validate_formats=True, **kwargs)


def _schema_validator(file: str, reference: bool):
    """A draft 2020-12 validator with format checks for the shipped schema ``file`` (itself checked):
    jsonschema-rs's, or with ``reference`` the ``jsonschema`` package's."""
    schema = _schemas()[file]
    if reference:
        validator = _jsonschema().Draft202012Validator
        return validator(schema, format_checker=validator.FORMAT_CHECKER)
    return _fast_validator(schema)


def regions_validator(reference: bool = False):
    """A validator for the shipped regions.json schema (:func:`_schema_validator`)."""
    return _schema_validator("regions.schema.json", reference)


def geojson_validator(reference: bool = False):
    """The islandkit GeoJSON profile schema, self-contained (no other schema registered)."""
    return _schema_validator("geojson.schema.json", reference)


def rivers_validator(reference: bool = False):
    """A validator for the shipped rivers.json schema (self-contained)."""
    return _schema_validator("rivers.schema.json", reference)


# -- USD -----------------------------------------------------------------------------------------------


def _pxr():
    """The pxr package; skips the calling test when usd-core is not installed."""
    return pytest.importorskip("pxr", reason="usd-core is not installed (pip install usd-core)")


def usd_validate(path: Path) -> tuple[list[str], list[str]]:
    """Run every registered UsdValidation validator (as today's usdchecker does) over the stage at
    ``path``; return (errors, warnings) as readable lines."""
    _pxr()
    from pxr import Usd, UsdUtils, UsdValidation

    stage = Usd.Stage.Open(str(path))
    assert stage, f"{path} does not open"
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) >= 20, "the validator plugins did not load"
    delegate = UsdUtils.CoalescingDiagnosticDelegate()  # keeps resolver chatter out of the test log
    results = UsdValidation.ValidationContext(validators).Validate(stage)
    del delegate
    errors, warnings = [], []
    for r in results:
        if r.HasNoError():
            continue
        line = f"{Path(path).name}: [{r.GetIdentifier()}] {r.GetMessage()}"
        (errors if r.GetType() == UsdValidation.ValidationErrorType.Error else warnings).append(line)
    return errors, warnings


def assert_usd_valid(path: Path) -> None:
    """No validator reports an error on the stage at ``path`` (warnings are printed)."""
    errors, warnings = usd_validate(path)
    for w in warnings:
        print("USD validation warning:", w)
    assert errors == []


def usd_referenced(path: Path, load: bool = True) -> tuple["Usd.Stage", "Usd.Prim"]:
    """The asset referenced through its defaultPrim into a fresh in-memory stage at /World/Isle,
    as a pipeline does."""
    _pxr()
    from pxr import Usd

    stage = Usd.Stage.CreateInMemory(load=Usd.Stage.LoadAll if load else Usd.Stage.LoadNone)
    prim = stage.DefinePrim("/World/Isle")
    assert prim.GetReferences().AddReference(str(path))
    return stage, prim


def usd_asset_paths(layer: "Sdf.Layer") -> list[str]:
    """Every asset path a layer authors: sublayers, payloads, references, asset-valued fields."""
    _pxr()
    from pxr import Sdf

    found = list(layer.subLayerPaths)

    def visit(path: Sdf.Path) -> None:
        spec = layer.GetObjectAtPath(path)
        if isinstance(spec, Sdf.PrimSpec):
            found.extend(p.assetPath for p in spec.payloadList.GetAddedOrExplicitItems())
            found.extend(r.assetPath for r in spec.referenceList.GetAddedOrExplicitItems())
            info = spec.assetInfo or {}
            found.extend(v.path for v in info.values() if isinstance(v, Sdf.AssetPath))
        elif isinstance(spec, Sdf.AttributeSpec) and spec.typeName == Sdf.ValueTypeNames.Asset:
            found.append(spec.default.path)

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return found


def usd_material_of(prim: "Usd.Prim") -> str:
    """Path of the material bound to ``prim`` (as resolved by UsdShade), or "" when none is."""
    _pxr()
    from pxr import UsdShade

    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    return str(material.GetPath()) if material else ""


# -- geometry oracle -----------------------------------------------------------------------------------


def shoelace(points) -> tuple[float, np.ndarray]:
    """Signed area and area centroid of a simple polygon, the seed report's formula (section 5.2):

        A = 1/2 sum(x_i y_{i+1} - x_{i+1} y_i),  C = sum((p_i + p_{i+1}) cross_i) / (6 A)

    ``points`` is (k, 2), open (first corner not repeated) or closed (last == first, as GeoJSON
    rings are): a repeated closing point adds a zero-length edge, which contributes exactly 0.
    The area is positive for counter-clockwise corners in (x, y); the centroid is NaN when the
    area is 0. Independent of the production code, which builds cells from Delaunay triangles.
    """
    p = np.asarray(points, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * float(cross.sum())
    moments = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()])
    centroid = moments / (6.0 * area) if area != 0.0 else np.full(2, np.nan)
    return area, centroid


# -- real third-party importers ------------------------------------------------------------------------
#
# Each driver runs one script from tests/tools/ in its own process and returns the JSON summary it
# wrote (see tests/tools/blender_summary.py and tests/tools/godot_import.py for the fields). When the
# program is not installed the calling test is skipped, saying what is missing; when it is installed
# but the import fails, the test fails with the importer's own error and the end of its log.

BPY_VENV_PYTHON = REPO / ".tools" / "bpyvenv" / "bin" / "python"
IMPORTER_TIMEOUT = 300  # seconds; imports take 1-3 s here, a first start on a cold disk can take much longer


def _blender_driver(command: list[str], *paths: Path) -> list[dict]:
    with tempfile.TemporaryDirectory(prefix="islandkit_blender_") as tmp:
        out = Path(tmp) / "summary.json"
        run = subprocess.run([*command, *map(str, paths), str(out)], capture_output=True, text=True,
                             timeout=IMPORTER_TIMEOUT * len(paths))
        log = (run.stdout + run.stderr)[-3000:]
        names = ", ".join(p.name for p in paths)
        if not out.exists():
            pytest.fail(f"{command[0]} wrote no summary for {names} (exit {run.returncode}):\n{log}")
        summaries = json.loads(out.read_text())
    summaries = summaries if len(paths) > 1 else [summaries]
    for path, summary in zip(paths, summaries):
        if summary["error"] is not None:
            pytest.fail(f"{command[0]} could not import {path.name}: {summary['error']}\n"
                        + "\n".join(summary.get("traceback", [])) + f"\n{log}")
    return summaries


def blender_summaries(*paths: Path) -> list[dict]:
    """What the ``blender`` executable on PATH (glTF, OBJ, STL, PLY importers) makes of each of
    ``paths``, each imported into an empty scene, in one Blender process."""
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("blender is not on PATH (Debian: apt-get install blender python3-numpy)")
    return _blender_driver([blender, "-b", "--factory-startup", "--python-exit-code", "1",
                            "--python", str(TOOLS / "blender_summary.py"), "--"], *paths)


def blender_summary(path: Path) -> dict:
    """What the ``blender`` executable on PATH (glTF, OBJ, STL, PLY importers) makes of ``path``."""
    return blender_summaries(path)[0]


def bpy_python() -> Path | None:
    """The Python with PyPI ``bpy``: env BPY_PYTHON, else <repo>/.tools/bpyvenv/bin/python."""
    candidate = Path(os.environ["BPY_PYTHON"]) if os.environ.get("BPY_PYTHON") else BPY_VENV_PYTHON
    return candidate if candidate.exists() else None


def bpy_summary(path: Path) -> dict:
    """What Blender-as-a-module (PyPI ``bpy``, built with USD support) makes of ``path``."""
    python = bpy_python()
    if python is None and os.environ.get("BPY_PYTHON"):
        pytest.skip(f"BPY_PYTHON={os.environ['BPY_PYTHON']} does not exist")
    if python is None:
        pytest.skip(f"no Python with bpy: set BPY_PYTHON, or python3 -m venv {REPO / '.tools' / 'bpyvenv'} "
                    f"&& {BPY_VENV_PYTHON} -m pip install 'bpy==4.5.*'")
    return _blender_driver([str(python), str(TOOLS / "blender_summary.py")], path)[0]


def godot_summary(path: Path) -> dict:
    """What Godot 3's editor importer (``godot3-server`` on PATH, or env GODOT) makes of ``path``."""
    godot = os.environ.get("GODOT", "godot3-server")
    if shutil.which(godot) is None:
        pytest.skip(f"{godot} is not on PATH (Debian: apt-get install godot3-server)")
    run = subprocess.run([sys.executable, str(TOOLS / "godot_import.py"), str(path)],
                         capture_output=True, text=True, timeout=IMPORTER_TIMEOUT, env={**os.environ, "GODOT": godot})
    try:
        summary, _ = json.JSONDecoder().raw_decode(run.stdout)
    except json.JSONDecodeError:
        pytest.fail(f"godot_import.py printed no summary for {path.name} (exit {run.returncode}):\n"
                    f"{(run.stdout + run.stderr)[-3000:]}")
    if summary.get("error") is not None:
        pytest.fail(f"Godot could not import {path.name}: {summary['error']} ({summary.get('import_status')})\n"
                    + "\n".join(summary.get("import_errors", []) + summary.get("log", [])))
    return summary


def tool_python(name: str, packages: list[str]) -> Path:
    """The Python of ``<repo>/.tools/NAME``, a venv holding ``packages`` (pip requirement strings),
    made on first use one process at a time (pytest-xdist's workers may all ask at once; ``.ci/run``
    makes it too). Skips the calling test, saying why, where it cannot be made."""
    import fcntl

    venv = REPO / ".tools" / name
    python = venv / "bin" / "python"
    if not python.exists():
        venv.parent.mkdir(parents=True, exist_ok=True)
        with open(venv.parent / f".{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not python.exists():
                made = subprocess.run([sys.executable, "-m", "venv", str(venv)], capture_output=True, text=True)
                pip = made.returncode == 0 and subprocess.run(
                    [str(venv / "bin" / "pip"), "install", "-q", *packages], capture_output=True, text=True,
                    timeout=600)
                if not pip or pip.returncode != 0:
                    shutil.rmtree(venv, ignore_errors=True)  # a half-made venv would fail every later run
                    why = (made.stderr if not pip else pip.stderr).strip().splitlines()[-1:] or ["?"]
                    pytest.skip(f"could not install {' '.join(packages)} into {venv}: {why[0]}")
    return python


#: usd-core with ``UsdUtils.ComplianceChecker`` (ARKit rules); 26.11 no longer ships it.
ARKIT_USD_CORE = "usd-core==26.5"
ARKIT_VENV_PYTHON = REPO / ".tools" / "usd265" / "bin" / "python"


def arkit_check(path: Path) -> dict:
    """What usd-core 26.5's ``ComplianceChecker(arkit=True)`` says of the usdz ``path``: ``{"version",
    "errors", "failed", "warnings"}`` (tests/tools/usd_arkit_check.py). Runs in its own venv,
    ``<repo>/.tools/usd265`` (the tests' usd-core is newer, :func:`tool_python`)."""
    python = tool_python("usd265", [ARKIT_USD_CORE])
    run = subprocess.run([str(python), str(TOOLS / "usd_arkit_check.py"), str(path)],
                         capture_output=True, text=True, timeout=IMPORTER_TIMEOUT)
    if run.returncode != 0:
        pytest.fail(f"usd_arkit_check.py failed on {path.name} (exit {run.returncode}):\n{run.stderr[-3000:]}")
    return json.loads(run.stdout.splitlines()[-1])


#: Panda3D and its glTF loader, as a game's Python would have them (``.tools/panda3d``).
PANDA3D_PACKAGES = ["panda3d==1.10.16", "panda3d-gltf==1.3.0"]


def panda3d_summary(*paths: Path) -> dict:
    """What Panda3D's glTF loader (panda3d-gltf 1.3.0) makes of each of ``paths``, in one process:
    ``{"panda3d", "panda3d_gltf", "files": [{"file", "error", "bounds", "geom_nodes", "vertices"}, ...]}``
    (tests/tools/panda3d_load.py; Panda3D is +Z up). Runs in ``<repo>/.tools/panda3d``."""
    python = tool_python("panda3d", PANDA3D_PACKAGES)
    run = subprocess.run([str(python), str(TOOLS / "panda3d_load.py"), *map(str, paths)],
                         capture_output=True, text=True, timeout=IMPORTER_TIMEOUT)
    if run.returncode != 0:
        pytest.fail(f"panda3d_load.py failed (exit {run.returncode}):\n{(run.stdout + run.stderr)[-3000:]}")
    return json.loads(run.stdout.splitlines()[-1])


# -- sample content, apart from the config record ------------------------------------------------------


def _png_content(data: bytes) -> tuple:
    """A PNG's pixels, mode and size, and its text chunks without ``islandkit:config``."""
    from PIL import Image

    image = Image.open(io.BytesIO(data))
    image.load()
    text = {k: v for k, v in getattr(image, "text", {}).items() if k != "islandkit:config"}
    return image.mode, image.size, hashlib.sha256(image.tobytes()).hexdigest(), sorted(text.items())


def _without_config(value):
    """A JSON value with every ``config`` record (the recorded island settings) left out."""
    if isinstance(value, dict):
        return {k: _without_config(v) for k, v in value.items() if k != "config"}
    if isinstance(value, list):
        return [_without_config(v) for v in value]
    return value


def file_content(path: Path):
    """What a written file says, apart from the record of the settings that made it: a new settings
    group (which every file records) then changes no sample whose island did not change.

    PNG: pixels and text chunks; JSON: the document; GLB: the JSON chunk (buffer layout left out, as
    an embedded PNG's record changes its length) and every bufferView's bytes (an embedded PNG as
    its content); anything else: its bytes."""
    path = Path(path)
    data = path.read_bytes()
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return _png_content(data)
    if path.suffix == ".json":
        return _without_config(json.loads(data))
    if path.suffix == ".glb":
        doc, blob = read_glb(path)
        image_views = {image["bufferView"] for image in doc.get("images", []) if "bufferView" in image}
        views = []
        for k, view in enumerate(doc.get("bufferViews", [])):
            chunk = blob[view.get("byteOffset", 0): view.get("byteOffset", 0) + view["byteLength"]]
            views.append(_png_content(chunk) if k in image_views else hashlib.sha256(chunk).hexdigest())
        layout = {k: v for k, v in doc.items() if k not in ("bufferViews", "buffers")}
        return _without_config(layout), views, [
            {k: v for k, v in view.items() if k not in ("byteOffset", "byteLength")} for view in doc.get("bufferViews", [])]
    return hashlib.sha256(data).hexdigest()


# -- batch ---------------------------------------------------------------------------------------------

#: The environment variables through which tests make batch workers fail, crash or wait.
BATCH_TEST_HOOKS = (_HOOK_FAIL, _HOOK_CRASH, _HOOK_CRASH_ONCE, _HOOK_DELAY)


# -- a real Dask cluster on 127.0.0.1 ------------------------------------------------------------------------


def free_port() -> int:
    """A TCP port on 127.0.0.1 nobody listens on (right now)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def dask_cluster_on_localhost(workers: int = 2) -> Iterator[str]:
    """``dask scheduler`` and ``workers`` ``dask worker`` processes (one thread each) on 127.0.0.1,
    each in its own session, stopped on the way out; yields the scheduler's address. Skips the
    calling test where dask.distributed is not installed."""
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed "
                                                            "(pip install 'islandkit[dask]')")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for var in BATCH_TEST_HOOKS:
        env.pop(var, None)
    common = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], **common)]
    try:
        for _ in range(workers):
            procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nworkers", "1",
                                           "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"], **common))
        client = distributed.Client(address, timeout=60)
        try:
            client.wait_for_workers(workers, timeout=90)
        finally:
            client.close()
        yield address
    finally:
        for proc in reversed(procs):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for proc in reversed(procs):
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)
