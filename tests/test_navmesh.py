"""--navmesh: no triangle over water or steeper than --walkable-slope, the budget, walkable.png, Godot's import."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from scipy.spatial import cKDTree

import islandkit

from helpers import gltf_validator_report, read_accessor, read_glb

OPTS = dict(texture_size=256, navmesh=True)


@pytest.fixture(scope="module")
def island():
    return islandkit.generate(seed=7, cells=1500, lloyd=10)


@pytest.fixture(scope="module")
def written(island, tmp_path_factory):
    import exporters

    return exporters.export(island, "gltf", tmp_path_factory.mktemp("nav"), "isl", **OPTS)


def _navmesh(path):
    doc, blob = read_glb(path)
    node = next(n for n in doc["nodes"] if n["name"] == "IslandNavmesh-navmesh")
    prim, = doc["meshes"][node["mesh"]]["primitives"]
    assert set(prim["attributes"]) == {"POSITION"} and "material" not in prim
    v = read_accessor(doc, blob, prim["attributes"]["POSITION"]).astype(np.float64)
    f = read_accessor(doc, blob, prim["indices"]).astype(np.int64).reshape(-1, 3)
    return doc, v, f


def test_navmesh_files_and_validator(written):
    assert [p.name for p in written] == ["isl.glb", "isl.walkable.png"]
    issues = gltf_validator_report(written[0])["issues"]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]) == (0, 0, 0, 0), \
        issues["messages"][:5]


def test_no_navmesh_triangle_over_water_or_too_steep(island, written):
    from exporters.mesh.water import build_water
    from islandkit.formats import ExportOptions

    _, v, f = _navmesh(written[0])
    assert 100 < len(f) <= 50_000
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    slope = np.degrees(np.arccos(n[:, 1] / np.linalg.norm(n, axis=1)))
    assert slope.max() <= 35.0 + 1e-3  # float32 positions; every face faces up
    # Sea and lake cells: no corner, edge midpoint (each moved 1 % towards the centroid: on a coast
    # they lie on the land cell's border) or centroid in one (the nearest site's cell).
    s = float(island.canvas_size)
    wet = ~island.is_land | (island.cell_data["lake"] >= 0)
    sites = cKDTree(island.sites)
    xy = tri[:, :, [0, 2]] + s / 2
    centroid = xy.mean(axis=1, keepdims=True)
    probes = np.concatenate([xy, (xy + np.roll(xy, -1, axis=1)) / 2], axis=1)
    probes = np.concatenate([centroid + 0.99 * (probes - centroid), centroid], axis=1)
    assert not wet[sites.query(probes.reshape(-1, 2))[1]].any()
    # Rivers: no triangle overlaps a river's centre line buffered by 0.8 of its narrowest half width.
    from shapely.geometry import LineString, Polygon
    from shapely.ops import unary_union

    ground = unary_union([Polygon(t) for t in xy - s / 2])
    curves = build_water(island, ExportOptions(**OPTS)).curves
    assert curves
    for c in curves:
        line = LineString(np.asarray(c.points)[:, [0, 2]])
        assert ground.intersection(line.buffer(0.4 * float(np.min(c.widths)))).area < 1e-6


def test_walkable_png_is_the_navmesh_from_above(island, written):
    _, v, f = _navmesh(written[0])
    image = np.asarray(Image.open(written[1]))
    assert image.shape == (256, 256) and image.dtype == np.uint8 and set(np.unique(image)) <= {0, 255}
    s = float(island.canvas_size)
    # the pixel under the centroid of every navmesh triangle whose inradius passes 0.75 px is
    # walkable (its centre, within 0.71 px of the centroid, is inside); every sea pixel is not
    tri = v[f][:, :, [0, 2]] + s / 2
    u, w = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]) / 2
    perimeter = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2).sum(axis=1)
    big = 2 * area / perimeter > 0.75 * s / 256
    c = np.floor(tri[big].mean(axis=1) / s * 256).astype(int)
    got = image[c[:, 1], c[:, 0]]
    assert big.sum() > 10 and (got == 255).all(), (int((got != 255).sum()), int(big.sum()))
    from exporters.raster import cell_of_pixel

    cells = cell_of_pixel(island, 256)
    assert (image[~island.is_land[cells]] == 0).all()


def test_navmesh_budget_and_slope_are_obeyed(island):
    from exporters.mesh.navmesh import build_navmesh
    from islandkit.formats import ExportOptions

    nav = build_navmesh(island, ExportOptions(navmesh=True, navmesh_triangles=400, walkable_slope=20.0))
    v, f = nav.vertices, nav.faces
    assert 0 < len(f) <= 400
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.degrees(np.arccos(n[:, 1] / np.linalg.norm(n, axis=1))).max() <= 20.0 + 1e-3


@pytest.mark.importer
def test_godot_makes_a_navigation_mesh_of_the_navmesh_node(written):
    from helpers import godot_summary

    summary = godot_summary(written[0])
    assert summary["import_errors"] == []
    _, _, f = _navmesh(written[0])
    navs = summary["navigation_meshes"]
    # the importer strips "-navmesh" and names the node after the rest ("Island-navmesh" gave
    # "Island2", "Island" being the terrain's node)
    assert len(navs) == 1 and navs[0]["name"] == "IslandNavmesh"
    assert 0 < navs[0]["polygons"] <= len(f)
    assert "IslandNavmesh-navmesh" not in {m["name"] for m in summary["mesh_instances"]}
