"""Config validation: every bad value is named with the range it must lie in."""
from __future__ import annotations

import math

import pytest

from islandkit import ConfigError, IslandConfig, LandConfig, SitesConfig, WaterConfig, CanvasConfig
from islandkit.config import DEFAULT_PRESET, PRESETS, field_groups


def test_canvas_sites_and_noise_defaults_are_the_seed_reports():
    c = IslandConfig()
    assert (c.sites.cells, c.sites.lloyd_iterations, c.canvas.size) == (5000, 50, 1500.0)
    assert (c.land.noise_amplitude, c.land.threshold, c.land.noise_scale, c.land.octaves) == (0.5, 0.3, 300.0, 4)
    assert (c.water.target_elevation, c.water.tolerance, c.water.fraction) == (0.5, 0.1, 0.2)


def test_the_default_island_is_the_uplift_preset_and_reference_is_the_seeds_pipeline():
    assert DEFAULT_PRESET == "uplift"
    assert IslandConfig().with_preset("uplift") == IslandConfig()
    c = IslandConfig().with_preset("reference")
    assert (c.terrain.landscape, c.shape.island_shape, c.climate.simulate, c.hydrology.channel_area) == \
        ("distance", "radial", False, 0.0)
    # Presets are settings applied over a config: reference then uplift is the default again.
    assert c.with_preset("uplift") == IslandConfig()


def test_the_reference_preset_resets_every_setting_whose_default_is_the_uplift_terrains():
    # Every setting the uplift preset names is either left at its declared default by reference
    # (critical_slope is 90 in both) or set back by it, so no seed-pipeline value is forgotten.
    default = IslandConfig()
    for name in PRESETS["uplift"]:
        group = field_groups()[name]
        if name not in PRESETS["reference"]:
            assert getattr(default.groups[group], name) == PRESETS["uplift"][name], name
    assert set(PRESETS["reference"]) <= set(PRESETS["uplift"])


def test_a_toml_preset_is_the_starting_point_its_tables_change(tmp_path):
    path = tmp_path / "island.toml"
    path.write_text('seed = 3\npreset = "reference"\n[land]\nthreshold = 0.4\n')
    c = IslandConfig.from_toml(path)
    assert c == IslandConfig(seed=3).with_preset("reference").replace(threshold=0.4)
    path.write_text('[land]\nthreshold = 0.4\n')
    assert IslandConfig.from_toml(path) == IslandConfig().replace(threshold=0.4)


@pytest.mark.parametrize("value", ['"dome"', "3", "true", '["reference"]'])
def test_a_bad_toml_preset_is_named_with_the_presets_allowed(tmp_path, value):
    path = tmp_path / "island.toml"
    path.write_text(f"preset = {value}\n")
    with pytest.raises(ConfigError) as err:
        IslandConfig.from_toml(path)
    message = str(err.value)
    assert str(path) in message and "preset" in message and "'reference'" in message and "\n" not in message


@pytest.mark.parametrize(
    "build, field, allowed",
    [
        (lambda: SitesConfig(cells=3), "sites.cells", "from 16"),
        (lambda: SitesConfig(cells=2.5), "sites.cells", "integer"),
        (lambda: SitesConfig(cells=True), "sites.cells", "integer"),
        (lambda: SitesConfig(cells=10**12), "sites.cells", "to 5000000"),
        (lambda: SitesConfig(lloyd_iterations=-1), "sites.lloyd_iterations", "from 0"),
        (lambda: SitesConfig(sampling="grid"), "sites.sampling", "uniform, poisson"),
        (lambda: CanvasConfig(size=0), "canvas.size", "[0.001,"),
        (lambda: CanvasConfig(size=-5), "canvas.size", "[0.001,"),
        (lambda: CanvasConfig(size=math.inf), "canvas.size", "finite"),
        (lambda: CanvasConfig(size=1e-300), "canvas.size", "[0.001,"),
        (lambda: LandConfig(noise_scale=math.nan), "land.noise_scale", "finite"),
        (lambda: LandConfig(octaves=0), "land.octaves", "from 1"),
        (lambda: LandConfig(persistence=1.5), "land.persistence", "[0, 1]"),
        (lambda: LandConfig(threshold="high"), "land.threshold", "finite number"),
        (lambda: WaterConfig(fraction=-0.1), "water.fraction", "[0, 1]"),
        (lambda: WaterConfig(tolerance=2), "water.tolerance", "[0, 1]"),
        (lambda: IslandConfig(seed=-1), "seed", "from 0"),
    ],
)
def test_bad_values_name_the_field_and_the_allowed_range(build, field, allowed):
    with pytest.raises(ConfigError) as err:
        build()
    assert field in str(err.value) and allowed in str(err.value)
    assert "\n" not in str(err.value)


def test_toml_round_trip(tmp_path):
    path = tmp_path / "island.toml"
    path.write_text('seed = 9\n[sites]\ncells = 1200\nsampling = "poisson"\n[land]\nthreshold = 0.4\n')
    c = IslandConfig.from_toml(path)
    assert (c.seed, c.sites.cells, c.sites.sampling, c.land.threshold) == (9, 1200, "poisson", 0.4)
    assert IslandConfig.from_dict(c.to_dict()) == c


@pytest.mark.parametrize(
    "text, needle",
    [
        ("colour = 1\n", "unknown key 'colour'"),
        ("[sites]\ncellz = 10\n", "unknown key sites.'cellz'"),
        ("[sites]\ncells = \"many\"\n", "sites.cells"),
        ("sites = 5\n", "[sites] must be a table"),
        ("[sites\ncells = 1", "not valid TOML"),
    ],
)
def test_bad_toml_files_are_named(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        IslandConfig.from_toml(path)
    assert needle in str(err.value) and str(path) in str(err.value)


def test_unreadable_and_non_utf8_toml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        IslandConfig.from_toml(tmp_path / "missing.toml")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00seed")
    with pytest.raises(ConfigError, match="not UTF-8"):
        IslandConfig.from_toml(binary)
    with pytest.raises(ConfigError, match="is a folder"):
        IslandConfig.from_toml(tmp_path)


def test_empty_toml_gives_the_defaults(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("")
    assert IslandConfig.from_toml(path) == IslandConfig()


def test_replace_by_plain_field_names():
    c = IslandConfig().replace(cells=800, lloyd=3, threshold=0.5, seed=4)
    assert (c.sites.cells, c.sites.lloyd_iterations, c.land.threshold, c.seed) == (800, 3, 0.5, 4)
    with pytest.raises(ConfigError, match="unknown setting 'cell'"):
        IslandConfig().replace(cell=1)


def test_configs_are_frozen():
    with pytest.raises(AttributeError):
        IslandConfig().seed = 3  # type: ignore[misc]
