"""The samples: every config loads and exports, and samples/seed7 is what this version makes."""
from __future__ import annotations

from pathlib import Path

import pytest

import exporters
import islandkit
from helpers import file_content

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


@pytest.mark.parametrize("path", sorted(SAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_sample_configs_load_and_export(path, tmp_path):
    config = islandkit.IslandConfig.from_toml(path)
    # Fewer cells keep the test quick; everything else is the sample's own.
    small = config.replace(cells=min(config.sites.cells, 800), lloyd=min(config.sites.lloyd_iterations, 5))
    island = islandkit.generate(small)
    written = exporters.export(island, "all", tmp_path, path.stem, texture_size=64, heightmap_size=33,
                               preview_size=128, scatter_max=500)
    assert {p.name for p in written} >= {f"{path.stem}.png", f"{path.stem}.regions.json", f"{path.stem}.glb"}
    assert island.is_land.any() and not island.is_land.all()


def test_seed7_sample_is_current(tmp_path):
    config = islandkit.IslandConfig.from_toml(SAMPLES / "seed_defaults.toml").replace(cells=2000)
    island = islandkit.generate(config)
    written = exporters.export_many(
        island, ["png", "json", "gltf"], tmp_path, "seed7",
        exporters.ExportOptions(texture_size=1024, heightmap_size=513),
    )
    for path in written:
        assert file_content(path) == file_content(SAMPLES / "seed7" / path.name), (
            f"samples/seed7/{path.name} is stale: regenerate it with python -m islandkit.dev regenerate")


def test_sample_content_ignores_the_config_record_but_not_the_island(tmp_path):
    island = islandkit.generate(seed=7, cells=300, lloyd=2)
    more = islandkit.generate(islandkit.IslandConfig(seed=7).replace(cells=300, lloyd=2, min_lake_cells=4))
    other = islandkit.generate(seed=8, cells=300, lloyd=2)
    files = {}
    for label, isl in (("a", island), ("b", more), ("c", other)):
        folder = tmp_path / label
        exporters.export_many(isl, ["png", "json", "gltf"], folder, "s", exporters.ExportOptions(texture_size=64,
                              heightmap_size=33))
        files[label] = folder
    for name in ("s.png", "s.regions.json", "s.glb"):
        # b's config differs (a setting that changes nothing on this island) but its content not
        assert (files["a"] / name).read_bytes() != (files["b"] / name).read_bytes()
        assert file_content(files["a"] / name) == file_content(files["b"] / name)
        assert file_content(files["a"] / name) != file_content(files["c"] / name)
