"""What outside consumers found (three.js, Blender, Panda3D, ARKit's rules, ajv, JavaScript JSON, usd-core 26.5's ARKit checker): each fixed and held here."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest

import exporters
import islandkit
from exporters import ExportOptions
from helpers import REPO, ajv, blender_summary, gltf_validator_report, read_glb
from islandkit.cli import main

SCHEMAS = REPO / "exporters" / "schemas"


@pytest.fixture(scope="module")
def tiny():
    return islandkit.generate(seed=4, cells=120, lloyd=2)


# -- glTF URIs are RFC 3986 references -------------------------------------------------------------

NAMES = ["a b", "a%20b", "x#y", "q?r", "c:d", "島 ü", "100%"]


@pytest.fixture(scope="module")
def separate(tiny, tmp_path_factory):
    folder = tmp_path_factory.mktemp("uris")
    for name in NAMES:
        exporters.export(tiny, "gltf", folder, name, gltf_separate=True, texture_size=32)
    return folder


@pytest.mark.parametrize("name", NAMES)
def test_separate_gltf_uris_are_percent_encoded_and_resolve_to_their_own_files(separate, name):
    doc = json.loads((separate / f"{name}.gltf").read_text(encoding="utf-8"))
    uris = [doc["buffers"][0]["uri"], doc["images"][0]["uri"]]
    assert [unquote(u) for u in uris] == [f"{name}.bin", f"{name}.basecolor.png"]
    unreserved = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-._~%")
    assert all(set(u) <= unreserved for u in uris), uris  # nothing a URI parser reads as syntax
    # "a%20b" must not load the "a b" island's buffer: its URI names its own file.
    assert (separate / unquote(uris[0])).read_bytes() == (separate / f"{name}.bin").read_bytes()
    issues = gltf_validator_report(separate / f"{name}.gltf")["issues"]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]) == (0, 0, 0, 0), \
        [(m["code"], m.get("pointer")) for m in issues["messages"]]


@pytest.mark.importer
@pytest.mark.parametrize("name", ["a%20b", "c:d"])
def test_blender_loads_separate_gltf_with_awkward_names(separate, name):
    summary = blender_summary(separate / f"{name}.gltf")
    assert summary["images"], "the texture did not load"
    assert summary["meshes"] and summary["meshes"][0]["faces"] > 0


# -- _CELL_ID can be left out -------------------------------------------------------------------------


def test_no_cell_id_leaves_the_attribute_out_and_stays_valid(tiny, tmp_path):
    (path,) = exporters.export(tiny, "gltf", tmp_path, "nocell", cell_id=False, texture_size=32)
    doc, _ = read_glb(path)
    attributes = doc["meshes"][0]["primitives"][0]["attributes"]
    assert "_CELL_ID" not in attributes and {"POSITION", "NORMAL", "TEXCOORD_0"} <= set(attributes)
    assert "cell_id_attribute" not in doc["asset"]["extras"]
    issues = gltf_validator_report(path)["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0)
    (default,) = exporters.export(tiny, "gltf", tmp_path, "withcell", texture_size=32)
    assert "_CELL_ID" in read_glb(default)[0]["meshes"][0]["primitives"][0]["attributes"]


def test_no_cell_id_is_a_flag(tmp_path, capsys):
    assert main(["export", "-f", "gltf", "--no-cell-id", "--cells", "64", "--lloyd", "1", "--texture-size", "32",
                 "--out", str(tmp_path), "-q"]) == 0
    doc, _ = read_glb(tmp_path / "island_1.glb")
    assert "_CELL_ID" not in doc["meshes"][0]["primitives"][0]["attributes"]


# -- Panda3D: --target panda3d -------------------------------------------------------------------------


@pytest.mark.importer
def test_panda3d_loads_the_panda3d_profile_at_its_size_where_the_default_and_quantized_files_fail(tmp_path, capsys):
    # panda3d-gltf 1.3.0 crashed on every default glb ("'NoneType' object has no attribute 'basename'",
    # on _CELL_ID) and read --gltf-quantize files 32,767x too large: --target panda3d leaves both out.
    from helpers import panda3d_summary

    small = ["--cells", "300", "--lloyd", "2", "--texture-size", "64", "--heightmap-size", "65", "-q"]
    assert main(["export", "-f", "gltf", "-f", "png", "--target", "panda3d", "--name", "p3", "--out", str(tmp_path),
                 *small]) == 0
    doc, _ = read_glb(tmp_path / "p3.glb")
    primitive = doc["meshes"][0]["primitives"][0]
    assert "_CELL_ID" not in primitive["attributes"] and "COLOR_0" not in primitive["attributes"]
    assert "KHR_mesh_quantization" not in doc.get("extensionsUsed", [])
    assert not any(n["name"].endswith("-colonly") for n in doc["nodes"])  # Panda3D would draw it
    assert (tmp_path / "p3.height.png").exists()
    assert main(["export", "-f", "gltf", "--name", "default", "--out", str(tmp_path), *small]) == 0
    assert main(["export", "-f", "gltf", "--gltf-quantize", "--no-cell-id", "--name", "quantized", "--out",
                 str(tmp_path), *small]) == 0
    report = panda3d_summary(tmp_path / "p3.glb", tmp_path / "default.glb", tmp_path / "quantized.glb")
    assert report["panda3d_gltf"] == "1.3.0"
    profile, default, quantized = report["files"]
    assert profile["error"] is None and {"Island", "Water"} <= set(profile["geom_nodes"])
    lo, hi = np.array(profile["bounds"])
    # +Z up in Panda3D: the 1500 m canvas across x and y, the heights along z
    assert np.allclose([lo[0], lo[1], hi[0], hi[1]], [-750, -750, 750, 750], atol=1e-3) and 0 < hi[2] < 1000
    # what the docs say the profile avoids, as this loader does it
    assert default["error"] is not None and "basename" in default["error"]
    assert quantized["error"] is None and np.array(quantized["bounds"])[1][0] == pytest.approx(750 * 32767, rel=1e-3)


# -- usdz is always Y up ----------------------------------------------------------------------------------


def test_usdz_is_y_up_even_when_z_is_asked(tiny, tmp_path):
    pxr = pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    paths = exporters.export_many(tiny, ["usdz", "usd"], tmp_path, "ar", ExportOptions(up_axis="Z", texture_size=32))
    usdz = next(p for p in paths if p.suffix == ".usdz")
    assert UsdGeom.GetStageUpAxis(Usd.Stage.Open(str(usdz))) == "Y"
    assert UsdGeom.GetStageUpAxis(Usd.Stage.Open(str(tmp_path / "ar.usda"))) == "Z"  # usd keeps its axis
    assert pxr is not None


def test_default_usdz_passes_usd_core_26_5_arkit_checker_with_rivers_as_meshes(tmp_path):
    # usd-core 26.5's ComplianceChecker(arkit=True) failed every default usdz: "Prim
    # </Island/Geom/Water/Rivers> has unsupported type 'BasisCurves'" (AR viewers drop curves).
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    from helpers import arkit_check

    island = islandkit.generate(seed=1)  # the command line's default island
    paths = exporters.export_many(island, ["usdz", "usd"], tmp_path, "ar", ExportOptions())
    usdz = next(p for p in paths if p.suffix == ".usdz")
    report = arkit_check(usdz)
    assert report["version"] == [0, 26, 5]
    assert (report["errors"], report["failed"]) == ([], [])
    stage = Usd.Stage.Open(str(usdz))
    rivers = stage.GetPrimAtPath("/Island/Geom/Water/Rivers")
    assert rivers.GetTypeName() == "Mesh" and len(UsdGeom.Mesh(rivers).GetFaceVertexCountsAttr().Get()) > 100
    # the layered asset keeps the rivers' centre lines and widths
    layered = Usd.Stage.Open(str(tmp_path / "ar.usda"))
    assert layered.GetPrimAtPath("/Island/Geom/Water/Rivers").GetTypeName() == "BasisCurves"


# -- names: every file name fits 255 bytes, no control characters ------------------------------------------


@pytest.mark.parametrize("name, needle", [
    ("x" * 245, "255"),
    ("x" * 300, "255"),
    ("島" * 90, "255"),
    ("a\nb", "control"),
    ("a\tb", "control"),
    ("a\x7fb", "control"),
    ("a\x85b", "control"),
    ("a\x1bb", "control"),
])
def test_bad_names_are_refused_before_any_work(name, needle, tmp_path, capsys):
    start = time.monotonic()
    code = main(["export", "-f", "png", "-f", "gltf", "--cells", "200000", "--out", str(tmp_path / "o"), "--name", name])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and needle in err and "Traceback" not in err, err
    assert time.monotonic() - start < 5, "refused only after generating"
    assert not (tmp_path / "o").exists()


def test_the_longest_name_that_fits_works(tiny, tmp_path):
    longest_suffix = max(len(s) for s in exporters.get_format("png").suffixes)
    name = "n" * (255 - longest_suffix)
    paths = exporters.export(tiny, "png", tmp_path, name, texture_size=32, heightmap_size=33)
    assert max(len(p.name.encode()) for p in paths) == 255
    with pytest.raises(exporters.ExportOptionError, match="255"):
        exporters.export(tiny, "png", tmp_path, name + "n")


def test_a_name_starting_with_a_dash_is_fine_given_with_equals(tmp_path, capsys):
    assert main(["export", "-f", "json", "--cells", "64", "--lloyd", "1", "--out", str(tmp_path), "--name=-x", "-q"]) == 0
    assert (tmp_path / "-x.regions.json").exists()


# -- the JSON Schemas pass ajv's strict mode ---------------------------------------------------------------


def test_schemas_compile_in_ajv_strict_mode(tiny, tmp_path):
    regions_schema, geojson_schema = SCHEMAS / "regions.schema.json", SCHEMAS / "geojson.schema.json"
    run = ajv("compile", "--spec=draft2020", "--strict=true", "-s", str(regions_schema))
    assert run.returncode == 0, run.stderr + run.stdout
    # The GeoJSON schema is self-contained: it compiles without the regions schema beside it.
    run = ajv("compile", "--spec=draft2020", "--strict=true", "-s", str(geojson_schema))
    assert run.returncode == 0, run.stderr + run.stdout
    # And ajv (not only python-jsonschema) accepts what islandkit writes.
    exporters.export_many(tiny, ["json", "geojson"], tmp_path, "isle")
    run = ajv("validate", "--spec=draft2020", "--strict=true", "-s", str(regions_schema),
              "-d", str(tmp_path / "isle.regions.json"))
    assert run.returncode == 0, run.stderr + run.stdout
    # ajv-cli picks its parser by extension and does not know .geojson.
    (tmp_path / "isle.geojson.json").write_bytes((tmp_path / "isle.geojson").read_bytes())
    run = ajv("validate", "--spec=draft2020", "--strict=true", "-s", str(geojson_schema),
              "-d", str(tmp_path / "isle.geojson.json"))
    assert run.returncode == 0, run.stderr + run.stdout


# -- seeds stay exact in JavaScript -------------------------------------------------------------------------


def test_seeds_are_limited_to_what_a_double_holds_exactly(capsys, tmp_path):
    biggest = 2**53 - 1
    assert float(biggest) == biggest and float(biggest + 1) == float(biggest + 2)  # why the limit is there
    assert islandkit.IslandConfig(seed=biggest).seed == biggest
    with pytest.raises(islandkit.ConfigError, match=r"seed = 9007199254740992: must be an integer from 0 to 9007199254740991"):
        islandkit.IslandConfig(seed=2**53)
    assert main(["generate", "--seed", str(2**53), "--cells", "64"]) == 2
    assert "9007199254740991" in capsys.readouterr().err
    island = islandkit.generate(seed=biggest, cells=64, lloyd=1)
    exporters.export(island, "json", tmp_path, "big")
    assert json.loads((tmp_path / "big.regions.json").read_text())["seed"] == biggest


# -- smaller surprises ----------------------------------------------------------------------------------------


def test_a_dangling_out_symlink_is_named_as_such(tmp_path, capsys):
    link = tmp_path / "out"
    os.symlink(tmp_path / "gone", link)
    assert main(["export", "-f", "json", "--cells", "64", "--out", str(link)]) == 2
    err = capsys.readouterr().err
    assert "dangling symlink" in err and err.count("\n") == 1, err


def test_gltf_and_usd_agree_on_the_terrain_roughness(tiny, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdShade

    paths = exporters.export_many(tiny, ["gltf", "usd"], tmp_path, "r", ExportOptions(texture_size=32))
    doc, _ = read_glb(next(p for p in paths if p.suffix == ".glb"))
    gltf_roughness = doc["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"]
    stage = Usd.Stage.Open(str(tmp_path / "r.usda"))
    shader = UsdShade.Shader(stage.GetPrimAtPath("/Island/Looks/Textured/PreviewSurface"))
    assert shader.GetInput("roughness").Get() == pytest.approx(gltf_roughness)


@pytest.mark.parametrize("command", ["export", "generate", "batch"])
def test_preset_help_names_every_preset(command, capsys):
    from islandkit.config import PRESETS

    assert main([command, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    help_line = text[text.index("--preset PRESET settings applied"):][:400]
    assert "natural" in PRESETS and all(name in help_line for name in PRESETS), help_line
