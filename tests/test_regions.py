"""NAME.regions.json: what the file promises (its JSON Schema, rounding, geometry) and that it keeps it."""
from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest

import islandkit
from exporters import ExportError, ExportOptions, export
from exporters import celltext, regions
from helpers import regions_validator, shoelace


def write_json(island, folder, name="island", **options):
    (path,) = regions.write(island, folder, name, ExportOptions(**options))
    return path


@pytest.fixture(scope="module")
def exported(small_island, tmp_path_factory):
    """small_island exported once with meters_per_unit = 2.5: (path, parsed document)."""
    path = write_json(small_island, tmp_path_factory.mktemp("regions"), meters_per_unit=2.5)
    return path, json.loads(path.read_text(encoding="utf-8"))


def column(doc, key) -> np.ndarray:
    return np.array([r[key] for r in doc["regions"]])


def half_step(decimals: int) -> float:
    # Half a rounding step, plus the float error of printing the rounded value.
    return 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-12


# -- the schema --------------------------------------------------------------------------------------


#: jsonschema-rs validates the suite's files; jsonschema, the reference implementation, must agree.
VALIDATORS = pytest.mark.parametrize("reference", [False, True], ids=["jsonschema-rs", "jsonschema"])


@VALIDATORS
def test_export_validates_against_the_shipped_schema(exported, reference):
    _, doc = exported
    errors = list(regions_validator(reference).iter_errors(doc))
    assert errors == [], errors[:3]


def test_schema_knows_the_same_biomes_as_the_code():
    schema = json.loads(regions.SCHEMA_PATH.read_text(encoding="utf-8"))
    region = schema["$defs"]["region"]["properties"]
    # Every biome table's names (the seed's seven, then the climate stages' Whittaker table).
    assert region["biome"]["enum"] == [b.name for b in islandkit.biomes.ALL_BIOMES]
    assert region["biome_id"]["maximum"] == len(islandkit.biomes.ALL_BIOMES) - 1
    (rule,) = [schema["$defs"][r["$ref"].rsplit("/", 1)[1]] for r in schema["$defs"]["region"]["allOf"]
               if "oneOf" in schema["$defs"][r["$ref"].rsplit("/", 1)[1]]]
    pairs = [(o["properties"]["biome_id"]["const"], o["properties"]["biome"]["const"]) for o in rule["oneOf"]]
    assert pairs == [(b.id, b.name) for b in islandkit.biomes.ALL_BIOMES]


def test_schema_knows_the_same_sampling_methods_as_the_config():
    schema = json.loads(regions.SCHEMA_PATH.read_text(encoding="utf-8"))
    sites = schema["$defs"]["config"]["properties"]["sites"]["properties"]
    assert sites["sampling"]["enum"] == list(islandkit.sampling.SAMPLERS)


def _broken(doc, change):
    broken = copy.deepcopy(doc)
    change(broken)
    return broken


BREAKAGES = {
    "missing top-level seed": lambda d: d.pop("seed"),
    "missing region area": lambda d: d["regions"][0].pop("area"),
    "extra region property": lambda d: d["regions"][0].update(colour="#000000"),
    "is_land not a boolean": lambda d: d["regions"][0].update(is_land="yes"),
    "id not an integer": lambda d: d["regions"][0].update(id=1.5),
    "elevation above 1": lambda d: d["regions"][0].update(elevation=1.5),
    "elevation below -1": lambda d: d["regions"][0].update(elevation=-1.01, is_land=False, biome="ocean", biome_id=0),
    "moisture below 0": lambda d: d["regions"][0].update(moisture=-0.1),
    "biome_id out of range": lambda d: d["regions"][0].update(biome_id=7),
    "biome name does not match id": lambda d: d["regions"][0].update(biome="snow"),
    "polygon of two points": lambda d: d["regions"][0].update(polygon=d["regions"][0]["polygon"][:2]),
    "point with three coordinates": lambda d: d["regions"][0]["polygon"][0].append(0.0),
    "negative area": lambda d: d["regions"][0].update(area=-1.0),
    "freshwater at sea": lambda d: d["regions"][0].update(is_land=False, is_freshwater=True, biome="ocean",
                                                          biome_id=0, elevation=-0.5),
    "land cell with ocean biome": lambda d: d["regions"][0].update(is_land=True, elevation=0.5, biome="ocean",
                                                                   biome_id=0),
    "wrong format name": lambda d: d.update(format="islandkit.region"),
    "future format version": lambda d: d.update(format_version=3),
    "unknown config key": lambda d: d["config"]["land"].update(seaLevel=0.1),
    "bad biome colour": lambda d: d["biomes"][0].update(color="blue"),
}


@pytest.fixture(scope="module")
def short_doc(exported):
    """The exported document cut to its first 16 regions (the schema's minimum), for quick checks."""
    doc = copy.deepcopy(exported[1])
    doc["regions"] = doc["regions"][:16]
    return doc


@VALIDATORS
def test_short_document_is_valid_so_each_breakage_below_is_what_fails(short_doc, reference):
    assert regions_validator(reference).is_valid(short_doc)


@VALIDATORS
@pytest.mark.parametrize("breakage", list(BREAKAGES))
def test_schema_rejects_broken_documents(short_doc, breakage, reference):
    assert not regions_validator(reference).is_valid(_broken(short_doc, BREAKAGES[breakage]))


# -- header ------------------------------------------------------------------------------------------


def test_header_records_how_the_file_was_made(exported, small_island):
    _, doc = exported
    assert doc["format"] == "islandkit.regions" and doc["format_version"] == 2
    assert doc["islandkit_version"] == islandkit.__version__
    assert doc["seed"] == small_island.seed
    assert doc["config"] == small_island.config.to_dict()
    assert doc["canvas"] == {
        "width": small_island.canvas_size, "height": small_island.canvas_size, "units": "canvas units",
        "meters_per_unit": 2.5, "x_axis": "right", "y_axis": "down",
        "winding": "counter-clockwise in (x, y): positive shoelace area",
    }
    assert doc["biomes"] == [{"id": k, "name": name, "color": color}
                             for k, (name, color) in enumerate(zip(small_island.biome_names, small_island.biome_colors))]
    assert [b["name"] for b in doc["biomes"]][:7] == [b.name for b in islandkit.BIOMES]  # the seed's first
    # 1e-3 units on the 1500-unit canvas; 6 significant digits of area for the smallest cell (~1000 units^2).
    assert small_island.area.min() >= 1000
    assert doc["precision"] == {"coordinate_decimals": 3, "area_decimals": 2, "attribute_decimals": 6}


def test_summary_matches_the_island(exported, small_island):
    s = exported[1]["summary"]
    # Per biome, counted and summed cell by cell (regions.summary uses np.bincount).
    in_biome = [small_island.biome == k for k in range(len(small_island.biome_names))]
    counts = [int(mask.sum()) for mask in in_biome]
    areas = [float(small_island.area[mask].sum()) for mask in in_biome]
    assert s["n_cells"] == small_island.n_cells == len(exported[1]["regions"])
    assert s["land_cells"] == small_island.is_land.sum() > 0
    assert s["land_cells"] + s["sea_cells"] == small_island.n_cells
    assert s["freshwater_cells"] == small_island.is_freshwater.sum() > 0
    assert s["land_fraction"] == pytest.approx(small_island.land_fraction, abs=1e-6)
    assert s["biome_cells"] == counts
    assert s["biome_area"] == pytest.approx(areas, abs=0.005)
    assert s["total_area"] == pytest.approx(small_island.canvas_size**2, abs=0.005)


def test_heightmap_mapping_is_the_png_exporters(exported, small_island):
    from exporters.heightmap import heightmap_mapping

    expected = heightmap_mapping(small_island, ExportOptions(meters_per_unit=2.5))
    assert exported[1]["heightmap"] == json.loads(json.dumps(expected))
    assert exported[1]["heightmap"]["size"] == ExportOptions().heightmap_size


# -- regions -----------------------------------------------------------------------------------------


def test_regions_round_trip_to_the_island_within_the_rounding(exported, small_island):
    doc = exported[1]
    p = doc["precision"]
    assert column(doc, "id").tolist() == list(range(small_island.n_cells))
    assert np.abs(np.array(column(doc, "site").tolist()) - small_island.sites).max() <= half_step(p["coordinate_decimals"])
    assert np.abs(column(doc, "area") - small_island.area).max() <= half_step(p["area_decimals"])
    assert np.abs(column(doc, "elevation") - small_island.elevation).max() <= half_step(6)
    assert np.abs(column(doc, "moisture") - small_island.moisture).max() <= half_step(6)
    assert np.array_equal(column(doc, "is_land"), small_island.is_land)
    assert np.array_equal(column(doc, "is_freshwater"), small_island.is_freshwater)
    assert np.array_equal(column(doc, "biome_id"), small_island.biome)
    assert column(doc, "biome").tolist() == [small_island.biome_names[b] for b in small_island.biome]


def test_area_has_six_significant_digits_in_every_cell(exported, small_island):
    rel = np.abs(column(exported[1], "area") - small_island.area) / small_island.area
    assert rel.max() < 5e-6


def test_polygons_are_the_cell_polygons_rounded(exported, small_island):
    doc = exported[1]
    decimals = doc["precision"]["coordinate_decimals"]
    step = half_step(decimals)
    for i, region in enumerate(doc["regions"]):
        corners = small_island.cell_polygon(i)
        rounded = celltext.round_values(corners, decimals).tolist()
        # Rounding may merge corners closer than the step; the file writes such a corner once:
        # every run of equal consecutive corners (the ring wraps around) becomes one point.
        expected = [point for k, point in enumerate(rounded) if k == 0 or point != rounded[k - 1]]
        if len(expected) > 1 and expected[-1] == expected[0]:
            expected.pop()
        assert region["polygon"] == expected, i
        assert len(region["polygon"]) >= 3
        # Independently of the rounding function: each written corner lies within half a step of
        # a corner of the cell (the one nearest it).
        written = np.array(region["polygon"])
        nearest = np.abs(written[:, None, :] - corners[None, :, :]).max(axis=2).min(axis=1)
        assert nearest.max() <= step, i


def test_polygons_stay_counter_clockwise_and_tile_the_canvas(exported, small_island):
    areas = np.array([shoelace(r["polygon"])[0] for r in exported[1]["regions"]])
    assert areas.min() > 0
    assert areas.sum() == pytest.approx(small_island.canvas_size**2, rel=1e-9)
    # Moving every corner by at most d changes the area by at most about perimeter * d.
    d = math.sqrt(2) * half_step(exported[1]["precision"]["coordinate_decimals"])
    perimeter = np.array([_perimeter(small_island.cell_polygon(i)) for i in range(small_island.n_cells)])
    assert np.all(np.abs(areas - small_island.area) <= perimeter * d)


def test_polygons_have_no_repeated_points_and_stay_on_the_canvas(exported, small_island):
    for region in exported[1]["regions"]:
        pts = [tuple(p) for p in region["polygon"]]
        assert len(set(pts)) == len(pts)
        assert all(0.0 <= c <= small_island.canvas_size for p in pts for c in p)


def test_neighbors_are_the_islands_and_symmetric(exported, small_island):
    regions_ = exported[1]["regions"]
    for i, region in enumerate(regions_):
        assert region["neighbors"] == small_island.neighbors(i).tolist()
        for j in region["neighbors"]:
            assert i in regions_[j]["neighbors"]


def _perimeter(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1).sum())


# -- rounding safety ---------------------------------------------------------------------------------


def test_coarse_rounding_raises_precision_until_no_cell_degenerates(small_island):
    # Rounding to hundreds of canvas units would flatten most cells; the writer must refuse that
    # step and take more decimals instead.
    rounded = celltext.round_cells(small_island, coordinate_decimals=-2)
    assert rounded.coordinate_decimals > -2
    counts = np.diff(rounded.polygon_offsets)
    assert counts.min() >= 3
    assert celltext.shoelace_areas(rounded.corners, rounded.polygon_offsets, rounded.polygon_corners).min() > 0


def test_rounding_that_merges_corners_keeps_polygons_valid(small_island):
    rounded = celltext.round_cells(small_island, coordinate_decimals=0)
    assert rounded.coordinate_decimals == 0  # whole units do not flatten 60-unit cells
    assert len(rounded.polygon_corners) < len(small_island.polygon_corners)  # some corners merged
    pts = rounded.corners[rounded.polygon_corners]
    offsets = rounded.polygon_offsets
    nxt = np.arange(1, offsets[-1] + 1)
    nxt[offsets[1:] - 1] = offsets[:-1]  # each ring's last corner is followed by its first
    assert np.all(np.any(pts != pts[nxt], axis=1))
    assert celltext.shoelace_areas(rounded.corners, rounded.polygon_offsets, rounded.polygon_corners).min() > 0


def test_coordinate_precision_follows_the_canvas_size(tmp_path):
    island = islandkit.generate(seed=2, cells=64, lloyd=1, size=1.0)
    doc = json.loads(write_json(island, tmp_path).read_text())
    assert doc["precision"]["coordinate_decimals"] == 6
    assert regions_validator().is_valid(doc)


def test_nan_is_refused_before_anything_is_written(small_island, tmp_path):
    broken = small_island.replace_data(elevation=np.where(np.arange(small_island.n_cells) == 5,
                                                                  np.nan, small_island.elevation))
    with pytest.raises(ExportError, match="NaN"):
        write_json(broken, tmp_path)
    assert list(tmp_path.iterdir()) == []


# -- bytes -------------------------------------------------------------------------------------------


def test_two_exports_are_byte_identical(small_island, exported, tmp_path):
    again = write_json(small_island, tmp_path, meters_per_unit=2.5)
    assert again.read_bytes() == exported[0].read_bytes()


def test_chunked_streaming_gives_the_same_bytes(small_island, exported, tmp_path, monkeypatch):
    monkeypatch.setattr(regions, "CHUNK_CELLS", 7)  # chunk boundaries all over the file
    again = write_json(small_island, tmp_path, meters_per_unit=2.5)
    assert again.read_bytes() == exported[0].read_bytes()


def test_file_is_plain_json_one_region_per_line(exported):
    text = exported[0].read_text(encoding="utf-8")
    assert text.endswith("\n  ]\n}\n")
    lines = [line for line in text.splitlines() if line.startswith('{"id":')]
    assert len(lines) == len(exported[1]["regions"])
    assert "NaN" not in text and "Infinity" not in text and "-0.0," not in text
    # Each line is what the json module itself would write for that region.
    assert json.loads(lines[3].rstrip(",")) == exported[1]["regions"][3]


def test_registry_writes_the_same_file(small_island, exported, tmp_path):
    (path,) = export(small_island, "json", tmp_path, name="island", meters_per_unit=2.5)
    assert path.name == "island.regions.json"
    assert path.read_bytes() == exported[0].read_bytes()


@pytest.mark.parametrize("fixture", ["no_land_island", "all_land_island"])
def test_degenerate_islands_export_and_validate(fixture, request, tmp_path):
    island = request.getfixturevalue(fixture)
    doc = json.loads(write_json(island, tmp_path).read_text())
    errors = list(regions_validator().iter_errors(doc))
    assert errors == [], errors[:3]
    assert doc["summary"]["land_fraction"] == (0.0 if fixture == "no_land_island" else 1.0)
    assert doc["summary"]["freshwater_cells"] == island.is_freshwater.sum()
