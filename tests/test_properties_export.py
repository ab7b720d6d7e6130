"""Property-based: any allowed config and export options give files that pass their validators,
and every format is byte-identical across processes."""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from PIL import Image

import exporters
import islandkit
from islandkit.cli import main as cli_main
from islandkit.formats import get_format
from exporters.mesh import build_mesh, weld

from helpers import gltf_validator_report, read_glb, regions_validator, usd_validate

REPO = Path(__file__).resolve().parents[1]

island_settings = st.fixed_dictionaries(
    {
        # The default island and the seed's pipeline, which the land and water settings below shape most.
        "preset": st.sampled_from(["uplift", "reference"]),
        "seed": st.integers(0, islandkit.config.MAX_SEED),
        "cells": st.integers(islandkit.config.MIN_CELLS, 400),
        "lloyd": st.integers(0, 10),
        "sampling": st.sampled_from(["uniform", "poisson", "hex"]),
        "size": st.floats(1.0, 1e5),
        "threshold": st.floats(-2.0, 2.0),
        "noise_amplitude": st.floats(0.0, 3.0),
        "fraction": st.floats(0.0, 1.0),
        "weight": st.floats(0.0, 0.95),
        "relief_scale": st.floats(1.0, 1e4),
        "enabled": st.booleans(),
        "river_threshold": st.floats(1e-4, 1.0),
        "min_lake_cells": st.integers(1, 20),
    }
)
export_options = st.fixed_dictionaries(
    {
        "texture_size": st.integers(16, 64),
        "heightmap_size": st.sampled_from([33, 65]),
        "outline": st.booleans(),
        "show_freshwater": st.booleans(),
        "height_scale": st.floats(0.01, 1e4),
        "depth_scale": st.floats(0.01, 10.0),
        "meters_per_unit": st.floats(0.01, 100.0),
        "mesh_style": st.sampled_from(["terraced", "smooth"]),
        "sea": st.booleans(),
        "up_axis": st.sampled_from(["Y", "Z"]),
        # Up to 256 px: the labels appear from LABEL_MIN_SIZE (256) on, and the map's cost grows with its area.
        "preview_size": st.integers(16, 256),
        # A canvas of 1e5 units at 100 m each is 1e10 ha: the scatter's cap keeps it to a few rows.
        "scatter_max": st.sampled_from([0, 500]),
        "scatter_raster_size": st.sampled_from([16, 64]),
    }
)


def generate(settings: dict):
    """The island of one drawn ``settings``: its preset, then the rest as plain setting names."""
    rest = dict(settings)
    return islandkit.generate(islandkit.IslandConfig().with_preset(rest.pop("preset")), **rest)


def check_2d(paths: dict[str, Path], island) -> None:
    regions_validator().validate(json.loads(paths["regions.json"].read_text()))
    files = [paths[f"masks{k}.png"] for k in range(-(-len(island.biome_names) // 4))]
    masks = sum(np.asarray(Image.open(path), dtype=np.int64).sum(axis=2) for path in files)
    assert (masks == 255).all()
    height = np.asarray(Image.open(paths["height.png"]))
    assert height.dtype == np.uint16
    geo = json.loads(paths["geojson"].read_text())
    water = len(island.products.get("rivers", ())) + len(island.products.get("lakes", ()))
    assert len(geo["features"]) == island.n_cells + water
    assert ("water.png" in paths) == ("lake" in island.cell_data)


def export_all(island, out: Path, options: dict) -> dict[str, Path]:
    written = exporters.export(island, "all", out, "p", **options)
    return {p.name.split(".", 1)[1]: p for p in written if p.parent == out}


# The smallest corner of every range, always tried. The one failure hypothesis has found here so
# far (sampling = "hex" missing from the schema's enum) is kept as its own regression test,
# test_schema_knows_the_same_sampling_methods_as_the_config in test_regions.py.
@example(settings={"preset": "uplift", "seed": 0, "cells": 16, "lloyd": 0, "sampling": "hex", "size": 1.0, "threshold": -2.0,
                   "noise_amplitude": 0.0, "fraction": 1.0, "weight": 0.95, "relief_scale": 1.0, "enabled": True,
                   "river_threshold": 1e-4, "min_lake_cells": 1},
         options={"texture_size": 16, "heightmap_size": 33, "outline": True, "show_freshwater": True,
                  "height_scale": 0.01, "depth_scale": 0.01, "meters_per_unit": 0.01, "mesh_style": "smooth",
                  "sea": True, "up_axis": "Z", "preview_size": 16, "scatter_max": 500, "scatter_raster_size": 16})
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(settings=island_settings, options=export_options)
def test_every_format_exports_valid_files(settings, options, tmp_path_factory):
    island = generate(settings)
    out = tmp_path_factory.mktemp("prop")
    paths = export_all(island, out, options)
    check_2d(paths, island)
    mesh = build_mesh(island, exporters.ExportOptions(**options))
    welded = weld(mesh)
    assert welded.is_watertight and welded.is_winding_consistent
    assert np.isfinite(mesh.vertices).all()


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(settings=island_settings, options=export_options)
def test_3d_formats_pass_the_real_validators(settings, options, tmp_path_factory):
    island = generate(settings)
    out = tmp_path_factory.mktemp("prop3d")
    written = exporters.export_many(island, ["gltf", "usd"], out, "v", exporters.ExportOptions(**options))
    report = gltf_validator_report(out / "v.glb")
    issues = report["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), report
    for layer in ("v.usda", "v/payload.usda", "v/geo.usdc", "v/mtl.usda"):
        errors, _ = usd_validate(out / layer)
        assert errors == []
    assert len(written) == 6


def _digests(args: list[str], out: Path, in_process: bool = False) -> dict[str, str]:
    command = ["export", "-f", "all", "--out", str(out), "--name", "d", "-q", *args]
    if in_process:
        assert cli_main(command) == 0
    else:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        subprocess.run([sys.executable, "-m", "islandkit", *command], check=True, env=env, capture_output=True,
                       timeout=300)
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("seed, style", [(3, "terraced"), (4, "smooth")])
def test_every_format_is_byte_identical_across_processes(seed, style, tmp_path):
    args = ["--seed", str(seed), "--cells", "500", "--lloyd", "5", "--texture-size", "128",
            "--heightmap-size", "65", "--preview-size", "256", "--scatter-max", "2000", "--mesh-style", style,
            "--sea"]
    first = _digests(args, tmp_path / "a")
    second = _digests(args, tmp_path / "b")
    assert first == second
    # Every format of "all" is in the set (its files are named by its suffixes), so none is left unchecked.
    for fmt in exporters.resolve_formats(["all"]):
        suffixes = get_format(fmt).suffixes
        assert any(name.endswith(suffixes) for name in first), f"{fmt} wrote none of {suffixes}"
    # Another seed changes every file; this one needs no process of its own.
    other = _digests([*args[:1], str(seed + 100), *args[2:]], tmp_path / "c", in_process=True)
    # (a weightmap per biome present: the other island's biomes may differ)
    assert all(".layer." in k for k in set(first) ^ set(other))
    assert all(other[k] != first[k] for k in set(first) & set(other) if k.endswith((".json", ".glb", ".usdc", ".png",
                                                                                   ".html")))


engine_options = st.fixed_dictionaries(
    {
        "texture_size": st.sampled_from([16, 32, 64]),
        "heightmap_size": st.sampled_from([33, 65]),
        "tiles": st.sampled_from([1, 2, 4]),  # divide every texture size and heightmap size - 1 above
        "gltf_quantize": st.booleans(),
        "collision": st.booleans(),
        "heightmap_format": st.sampled_from(["png16", "r16", "exr", "png16,r16", "r16,exr", "png16,r16,exr"]),
        "mesh_style": st.sampled_from(["terraced", "smooth"]),
        "sea": st.booleans(),
        "up_axis": st.sampled_from(["Y", "Z"]),
        "vertex_colors": st.booleans(),
        "show_freshwater": st.booleans(),
    }
)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(settings=island_settings, options=engine_options)
def test_engine_options_together_with_the_old_ones_give_valid_files(settings, options, tmp_path_factory):
    island = generate(settings)
    out = tmp_path_factory.mktemp("engine")
    written = exporters.export_many(island, ["png", "gltf", "usd"], out, "e", exporters.ExportOptions(**options))
    names = {p.name for p in written}
    issues = gltf_validator_report(out / "e.glb")["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues
    for layer in ("e.usda", "e/payload.usda", "e/geo.usdc", "e/mtl.usda"):
        errors, _ = usd_validate(out / layer)
        assert errors == []
    kinds = options["heightmap_format"].split(",")
    k, size = options["tiles"], options["heightmap_size"]
    for kind, suffix in (("png16", "height.png"), ("r16", "height.r16"), ("exr", "height.exr")):
        assert (f"e.{suffix}" in names) == (kind in kinds)
        tiled = {n for n in names if n.startswith("e_x") and n.endswith(suffix)}
        assert len(tiled) == (k * k if kind in kinds and k > 1 else 0)
    if "r16" in kinds:
        whole = np.fromfile(out / "e.height.r16", dtype="<u2").reshape(size, size)
        if k > 1:  # tiles share their border rows and columns, and put together make the whole map
            step = (size - 1) // k
            for i in range(k):
                for j in range(k):
                    tile = np.fromfile(out / f"e_x{i}_y{j}.height.r16", dtype="<u2").reshape(step + 1, step + 1)
                    assert np.array_equal(tile, whole[j * step : (j + 1) * step + 1, i * step : (i + 1) * step + 1])
    doc, _ = read_glb(out / "e.glb")
    assert ("KHR_mesh_quantization" in doc.get("extensionsRequired", [])) == options["gltf_quantize"]
    assert any(n.get("name") == "IslandCollision-colonly" for n in doc["nodes"]) == options["collision"]


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tiles=st.integers(-3, 40), texture=st.sampled_from([48, 64, 100]), height=st.sampled_from([33, 65, 129]))
def test_tile_counts_the_sizes_do_not_take_are_refused_before_any_work(tiles, texture, height, tmp_path_factory,
                                                                        capsys):
    ok = 1 <= tiles <= 16 and texture % tiles == 0 and (height - 1) % tiles == 0
    out = tmp_path_factory.mktemp("badtiles") / "out"
    code = cli_main(["export", "-f", "png", "--cells", "60", "--lloyd", "0", "--texture-size", str(texture),
                               "--heightmap-size", str(height), "--tiles", str(tiles), "--out", str(out), "-q"])
    err = capsys.readouterr().err
    if ok:
        assert code == 0, err
    else:
        assert code == 2 and err.count("\n") == 1 and "tiles" in err, err
        assert not out.exists()
