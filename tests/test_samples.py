"""The samples: every config loads and exports, and samples/seed7 is what this version makes."""
from __future__ import annotations

from pathlib import Path

import pytest

import exporters
import islandkit

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


@pytest.mark.parametrize("path", sorted(SAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_sample_configs_load_and_export(path, tmp_path):
    config = islandkit.IslandConfig.from_toml(path)
    # Fewer cells keep the test quick; everything else is the sample's own.
    small = config.replace(cells=min(config.sites.cells, 800), lloyd=min(config.sites.lloyd_iterations, 5))
    island = islandkit.generate(small)
    written = exporters.export(island, "all", tmp_path, path.stem, texture_size=64, heightmap_size=33)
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
        assert path.read_bytes() == (SAMPLES / "seed7" / path.name).read_bytes(), (
            f"samples/seed7/{path.name} is stale: regenerate it with the command in samples/README.md")
