"""NAME.geojson: a FeatureCollection GIS tools open, one closed counter-clockwise polygon per cell."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import islandkit
from exporters import ExportOptions, export
from exporters import geojson as geojson_writer
from exporters import regions
from helpers import geojson_validator, shoelace


def write_geojson(island, folder, name="island", **options):
    (path,) = geojson_writer.write(island, folder, name, ExportOptions(**options))
    return path


@pytest.fixture(scope="module")
def exported(small_island, tmp_path_factory):
    """small_island as GeoJSON and as regions.json, side by side: (geojson path, geojson doc, regions doc)."""
    folder = tmp_path_factory.mktemp("geojson")
    path = write_geojson(small_island, folder)
    (rpath,) = regions.write(small_island, folder, "island", ExportOptions())
    return path, json.loads(path.read_text(encoding="utf-8")), json.loads(rpath.read_text(encoding="utf-8"))


# -- validators ----------------------------------------------------------------------------------


#: jsonschema-rs validates the suite's files; jsonschema, the reference implementation, must agree.
VALIDATORS = pytest.mark.parametrize("reference", [False, True], ids=["jsonschema-rs", "jsonschema"])


@VALIDATORS
def test_export_validates_against_the_shipped_geojson_schema(exported, reference):
    errors = list(geojson_validator(reference).iter_errors(exported[1]))
    assert errors == [], errors[:3]


BREAKAGES = {
    "not a FeatureCollection": lambda d: d.update(type="GeometryCollection"),
    "missing islandkit member": lambda d: d.pop("islandkit"),
    "deprecated crs member": lambda d: d.update(crs={"type": "name", "properties": {"name": "EPSG:3857"}}),
    "MultiPolygon geometry": lambda d: d["features"][0]["geometry"].update(type="MultiPolygon"),
    "ring of three positions": lambda d: d["features"][0]["geometry"].update(
        coordinates=[d["features"][0]["geometry"]["coordinates"][0][:3]]),
    "a hole": lambda d: d["features"][0]["geometry"]["coordinates"].append(
        d["features"][0]["geometry"]["coordinates"][0]),
    "missing property": lambda d: d["features"][0]["properties"].pop("biome_id"),
    "elevation out of range": lambda d: d["features"][0]["properties"].update(elevation=-2.0),
    "biome name does not match id": lambda d: d["features"][0]["properties"].update(biome="desert"),
}


@VALIDATORS
@pytest.mark.parametrize("breakage", list(BREAKAGES))
def test_schema_rejects_broken_documents(exported, breakage, reference):
    doc = copy.deepcopy(exported[1])
    doc["features"] = doc["features"][:16]
    assert geojson_validator(reference).is_valid(doc)
    BREAKAGES[breakage](doc)
    assert not geojson_validator(reference).is_valid(doc)


def test_geojson_package_says_valid_and_catches_an_open_ring(exported):
    geojson = pytest.importorskip("geojson", reason="the geojson package (test extra) is the RFC 7946 checker")
    text = exported[0].read_text(encoding="utf-8")
    collection = geojson.loads(text)
    assert collection.is_valid, collection.errors()
    doc = json.loads(text)
    doc["features"][5]["geometry"]["coordinates"][0].pop()  # no longer closed
    assert not geojson.loads(json.dumps(doc)).is_valid


def test_gdal_reads_every_feature_with_typed_fields(exported, small_island):
    pyogrio = pytest.importorskip("pyogrio", reason="pyogrio (test extra) bundles GDAL's GeoJSON driver, as QGIS uses")
    shapely = pytest.importorskip("shapely", reason="shapely (test extra) checks polygon validity (OGC rules)")
    from pyogrio.raw import read

    info = pyogrio.read_info(exported[0])
    assert info["layer_name"] == "island"
    n_water = len(small_island.rivers) + len(small_island.lakes)
    assert info["geometry_type"] == "Unknown"  # cell polygons and river lines in one layer
    assert info["features"] == small_island.n_cells + n_water
    assert tuple(info["total_bounds"]) == (0.0, 0.0, small_island.canvas_size, small_island.canvas_size)
    types = dict(zip(info["fields"], info["dtypes"]))
    assert {k: types[k] for k in ("kind", "id", "area", "is_land", "is_freshwater", "elevation", "moisture", "biome",
                                  "biome_id", "neighbors", "river", "flow")} == {
        "kind": "object", "id": "int32", "area": "float64", "is_land": "bool", "is_freshwater": "bool",
        "elevation": "float64", "moisture": "float64", "biome": "object", "biome_id": "int32",
        "neighbors": "list(int32)", "river": "bool", "flow": "float64"}
    _, _, wkb, fields = read(exported[0])
    fields = [f[: small_island.n_cells] for f in fields]
    geometries = shapely.from_wkb(wkb)
    assert (shapely.get_type_id(geometries[small_island.n_cells:]) != 3).sum() >= len(small_island.rivers)
    polygons = geometries[: small_island.n_cells]
    assert shapely.is_valid(polygons).all()
    assert shapely.is_ccw(shapely.get_exterior_ring(polygons)).all()
    assert shapely.area(polygons).sum() == pytest.approx(small_island.canvas_size**2, rel=1e-9)
    by_name = dict(zip(info["fields"], fields))
    assert np.array_equal(by_name["biome_id"], small_island.biome)
    assert np.array_equal(by_name["is_land"], small_island.is_land)


# -- content -------------------------------------------------------------------------------------


def test_one_feature_per_cell_in_id_order_then_the_water(exported, small_island):
    features = exported[1]["features"]
    n = small_island.n_cells
    assert [f["properties"]["kind"] for f in features[n:]] == ["river"] * len(small_island.rivers) + \
        ["lake"] * len(small_island.lakes)
    assert [f["id"] for f in features[n:]] == list(range(n, len(features)))
    features = features[:n]
    assert len(features) == small_island.n_cells
    assert [f["id"] for f in features] == list(range(small_island.n_cells))
    assert [f["properties"]["id"] for f in features] == list(range(small_island.n_cells))


def test_rings_are_closed_counter_clockwise_and_the_regions_polygons(exported):
    _, doc, regions_doc = exported
    for feature, region in zip(doc["features"], regions_doc["regions"]):
        (ring,) = feature["geometry"]["coordinates"]
        assert ring[0] == ring[-1]
        assert ring[:-1] == region["polygon"]
        assert shoelace(ring)[0] > 0  # RFC 7946 3.1.6: exterior rings counter-clockwise


def test_properties_are_the_regions_attributes(exported):
    _, doc, regions_doc = exported
    attributes = [k for k in regions_doc["regions"][0] if k not in ("id", "site", "polygon", "neighbors", "area")]
    keys = ["kind", "id", "area", *attributes, "neighbors"]
    assert {"is_land", "elevation", "biome", "biome_id", "river", "flow", "watershed"} <= set(attributes)
    for feature, region in zip(doc["features"], regions_doc["regions"]):
        assert list(feature["properties"]) == keys and feature["properties"]["kind"] == "cell"
        assert {k: v for k, v in feature["properties"].items() if k != "kind"} == {k: region[k] for k in keys[1:]}


def test_the_file_says_its_frame_is_local_and_not_wgs84(exported, small_island):
    doc = exported[1]
    assert "crs" not in doc
    assert doc["bbox"] == [0.0, 0.0, small_island.canvas_size, small_island.canvas_size]
    meta = doc["islandkit"]
    assert meta["format"] == "islandkit.geojson" and meta["format_version"] == 2
    assert meta["islandkit_version"] == islandkit.__version__
    assert meta["seed"] == small_island.seed and meta["config"] == small_island.config.to_dict()
    frame = meta["coordinate_frame"]
    assert (frame["type"], frame["x_axis"], frame["y_axis"]) == ("local", "right", "down")
    assert "Not WGS84" in frame["note"]


def test_two_exports_are_byte_identical_whatever_the_chunking(small_island, exported, tmp_path, monkeypatch):
    (tmp_path / "again").mkdir()
    (tmp_path / "chunked").mkdir()
    assert write_geojson(small_island, tmp_path / "again").read_bytes() == exported[0].read_bytes()
    monkeypatch.setattr(geojson_writer, "CHUNK_CELLS", 5)  # chunk boundaries all over the file
    assert write_geojson(small_island, tmp_path / "chunked").read_bytes() == exported[0].read_bytes()


def test_registry_writes_the_same_file(small_island, exported, tmp_path):
    (path,) = export(small_island, "geojson", tmp_path, name="island")
    assert path.name == "island.geojson"
    assert path.read_bytes() == exported[0].read_bytes()


@pytest.mark.parametrize("fixture", ["no_land_island", "all_land_island"])
def test_degenerate_islands_export_and_validate(fixture, request, tmp_path):
    island = request.getfixturevalue(fixture)
    path = write_geojson(island, tmp_path)
    doc = json.loads(path.read_text(encoding="utf-8"))
    errors = list(geojson_validator().iter_errors(doc))
    assert errors == [], errors[:3]
    cells = [f for f in doc["features"] if f["properties"]["kind"] == "cell"]
    assert {f["properties"]["is_land"] for f in cells} == {fixture == "all_land_island"}
    geojson = pytest.importorskip("geojson", reason="the geojson package (test extra) is the RFC 7946 checker")
    assert geojson.loads(path.read_text(encoding="utf-8")).is_valid
