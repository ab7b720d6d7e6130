"""The Blender scene builder (python -m exporters.blender_scene DIR): the saved .blend, opened again in Blender, holds the terrain, water, river curves on the water, scatter instances and the material on the masks."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import exporters
import islandkit
from exporters import ExportOptions
from helpers import REPO, TOOLS, bpy_python

SCRIPT = REPO / "exporters" / "blender_scene.py"
COLUMNS = ["x", "y", "z", "yaw", "scale", "species", "biome", "cell"]
# A small scatter file in the scatter format's layout (+Z up metres, yaw in degrees): 7 conifers, 3 rocks, no palm.
ROWS = ([[10.0 + i, 20.0, 5.0, 30.0 * i, 1.0 + 0.1 * i, 0, 3, 100 + i] for i in range(7)]
        + [[-50.0, -40.0 + i, 2.0, 90.0, 0.9, 1, 5, 200 + i] for i in range(3)])
SPECIES = [{"index": 0, "name": "conifer", "shape": "cone", "height": 8.0, "color": "#2f5d2f"},
           {"index": 1, "name": "rock", "shape": "rock", "height": 1.0, "color": "#808080"},
           {"index": 2, "name": "palm", "shape": "palm", "height": 6.0, "color": "#6a8f3a"}]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene")
    island = islandkit.generate(seed=4, cells=800, lloyd=2)
    exporters.export_many(island, ["gltf", "rivers", "png"], out, "isle",
                          ExportOptions(texture_size=128, heightmap_size=65))
    # a terrain mask as the masks format names them (NAME.mask.KIND.png): loaded like the splat masks
    shutil.copy(out / "isle.water.png", out / "isle.mask.lake.png")
    (out / "isle.scatter.json").write_text(json.dumps({
        "format": "islandkit.scatter", "format_version": 1, "frame": {"units": "metres", "up": "+z"},
        "species": SPECIES, "columns": COLUMNS, "count": len(ROWS), "placements": ROWS}))
    return out


def _summary(python: Path, blend: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "summary.json"
        run = subprocess.run([str(python), str(TOOLS / "blend_summary.py"), str(blend), str(out)],
                             capture_output=True, text=True, timeout=300)
        assert out.exists(), (run.stdout + run.stderr)[-3000:]
        summary = json.loads(out.read_text())
    assert summary["error"] is None, "\n".join(summary.get("traceback", []))
    return summary


@pytest.mark.importer
def test_the_bpy_wheel_builds_a_blend_with_terrain_water_rivers_scatter_and_the_material(folder):
    python = bpy_python()
    if python is None:
        pytest.skip(f"no Python with bpy (python3 -m venv {REPO / '.tools' / 'bpyvenv'} && pip install 'bpy==4.5.*')")
    run = subprocess.run([str(python), str(SCRIPT), str(folder)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
    summary = _summary(python, folder / "isle.blend")
    objects = {o["name"]: o for o in summary["objects"]}
    assert objects["Island"]["type"] == "MESH" and objects["Island"]["materials"] == ["IslandTerrain"]
    assert objects["Water"]["type"] == "MESH"
    # the material uses the texture, the normal map and the water mask; the splat masks are there to mix
    images = summary["materials"]["IslandTerrain"]
    linked = {v["file"] for v in images.values() if v["linked"]}
    assert linked == {"isle.png", "isle.normal.png", "isle.water.png"}
    assert {v["file"] for v in images.values()} >= {f"isle.masks{k}.png" for k in range(2)} | {"isle.mask.lake.png"}
    assert "isle.height.png" not in {v["file"] for v in images.values()}
    # one curve per river, every point, lying on the imported water: a ribbon's vertices stand half
    # its width either side of the centre line, so none is further from a curve point than that
    rivers = json.loads((folder / "isle.rivers.json").read_text())["rivers"]
    curves = {o["name"]: o for o in summary["objects"] if o["type"] == "CURVE"}
    assert sorted(curves) == sorted(f"River.{r['id']:04d}" for r in rivers)
    water = cKDTree(np.array(objects["Water"]["world_vertices"]))
    for r in rivers:
        curve = curves[f"River.{r['id']:04d}"]
        assert curve["points"] == len(r["points"]) and curve["properties"]["strahler"] == r["strahler"]
        distance, _ = water.query(np.array(curve["world_points"]))
        assert (distance <= 0.5 * np.array(r["width"]) + 1e-3).all(), r["id"]
        assert np.allclose(curve["radii"], 0.5 * np.array(r["width"]), atol=1e-6)
    # the scatter instances, counted in the evaluated scene, where the rows put them
    assert summary["instances"] == {"Scatter.conifer": {"Placeholder.conifer": 7}, "Scatter.rock": {"Placeholder.rock": 3}}
    placed = np.array(summary["placed"]["Scatter.conifer"])
    rows = np.array(ROWS[:7])
    assert np.allclose(placed[:, :3], rows[:, :3], atol=1e-4) and np.allclose(placed[:, 3], rows[:, 4], atol=1e-5)
    turn = np.radians(rows[:, 3])
    assert np.allclose(np.cos(placed[:, 4]), np.cos(turn), atol=1e-5) and np.allclose(np.sin(placed[:, 4]), np.sin(turn), atol=1e-5)
    assert "Scatter.palm" not in objects  # a species without placements gets nothing
    assert not list(folder.glob(".*partial*"))


@pytest.mark.importer
def test_the_one_step_command_runs_debian_blender_3_4_without_bpy_and_skips_a_missing_scatter(folder, tmp_path):
    if shutil.which("blender") is None:
        pytest.skip("blender is not on PATH (Debian: apt-get install blender python3-numpy)")
    copy = tmp_path / "noscatter"
    shutil.copytree(folder, copy, ignore=shutil.ignore_patterns("*.scatter.json", "*.blend"))
    # this test's Python has no bpy: the module runs Blender itself (Debian's 3.4, numpy.bool restored)
    run = subprocess.run([sys.executable, "-m", "exporters.blender_scene", str(copy), "--out", str(tmp_path / "s.blend")],
                         capture_output=True, text=True, timeout=300, cwd=REPO)
    assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
    line = next(x for x in run.stdout.splitlines() if x.startswith("blender_scene: wrote"))
    assert "river curves" in line and "scatter" not in line, line
    assert (tmp_path / "s.blend").read_bytes()[:7] == b"BLENDER"


def test_bad_folders_are_one_line_and_exit_2(folder, tmp_path, capsys):
    from exporters.blender_scene import main

    assert main([str(tmp_path / "missing")]) == 2
    assert main([str(tmp_path)]) == 2
    shutil.copy(folder / "isle.glb", tmp_path / "a.glb")
    shutil.copy(folder / "isle.glb", tmp_path / "b.glb")
    assert main([str(tmp_path)]) == 2
    assert main([str(tmp_path), "--name", "c"]) == 2
    assert main([str(tmp_path), "--name", "a", "--out", str(tmp_path / "x.txt")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 5 and all(x.startswith("blender_scene: ") for x in lines), lines
    assert "not a folder" in lines[0] and "no NAME.glb" in lines[1] and "a, b" in lines[2] and "--name" in lines[2]
    assert not list(tmp_path.glob("*.blend"))
