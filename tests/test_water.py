"""Water in 3D and in every file: lakes flat at their level, rivers lying on the terrain, valid in every consumer."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

import exporters
import islandkit
from exporters import ExportOptions
from exporters.heights import elevation_to_metres
from exporters.mesh.water import WATER_OFFSET, build_water
from helpers import gltf_validator_report, read_glb, read_primitives, usd_validate

#: The seed report's pipeline, whose stages these tests measure (the default island is the uplift terrain).
REFERENCE = islandkit.IslandConfig().with_preset("reference")


@pytest.fixture(scope="module")
def wet_island():
    """Hills and hollows (relief) so there are lakes as well as rivers."""
    island = islandkit.generate(REFERENCE, seed=7, cells=1500, lloyd=5, weight=0.7, relief_scale=90.0)
    assert island.rivers and island.lakes
    return island


def _to_canvas(vertices, island):
    s = island.canvas_size
    return np.column_stack([vertices[:, 0] + s / 2, vertices[:, 2] + s / 2])


def test_lakes_are_flat_at_their_level_above_their_cells(wet_island):
    water = build_water(wet_island, ExportOptions())
    lake_v = np.unique(water.faces[water.face_kind == 0])
    assert len(lake_v)
    heights = ExportOptions().spec(exporters.heights.HeightOptions)
    levels = {float(elevation_to_metres(np.array([lake.level]), heights)[0]) + WATER_OFFSET for lake in wet_island.lakes}
    assert set(np.round(water.vertices[lake_v, 1], 9)) <= {round(v, 9) for v in levels}
    terrain = elevation_to_metres(wet_island.elevation, heights)
    for lake in wet_island.lakes:
        level = elevation_to_metres(np.array([lake.level]), heights)[0]
        assert np.all(level >= terrain[lake.cells])


def test_terraced_rivers_lie_on_the_terrace_tops_and_step_at_walls(wet_island):
    options = ExportOptions(mesh_style="terraced")
    water = build_water(wet_island, options)
    heights = options.spec(exporters.heights.HeightOptions)
    terrain = np.maximum(elevation_to_metres(wet_island.elevation, heights), 0.0)  # rivers meet the sea at 0 m
    tree = cKDTree(wet_island.sites)
    spacing = wet_island.canvas_size / np.sqrt(wet_island.n_cells)
    for curve in water.curves:
        xy = _to_canvas(curve.points, wet_island)
        dist, cell = tree.query(xy, k=2)
        # Away from a wall (clearly nearer one site), a centre point sits WATER_OFFSET above its terrace.
        inside = dist[:, 1] - dist[:, 0] > 1e-6 * spacing
        np.testing.assert_allclose(curve.points[inside, 1], terrain[cell[inside, 0]] + WATER_OFFSET, atol=1e-6)
        # On a wall, each point is on one of the two terraces, and the step is vertical (same x, z).
        on_wall = ~inside
        tops = np.stack([terrain[cell[on_wall, 0]], terrain[cell[on_wall, 1]]], axis=1) + WATER_OFFSET
        assert np.all(np.isclose(curve.points[on_wall, 1][:, None], tops, atol=1e-6).any(axis=1))
    assert any((~np.isclose(np.diff(c.points[:, 1]), 0)).any() for c in water.curves)  # some steps exist


def test_smooth_rivers_follow_the_surface(wet_island):
    options = ExportOptions(mesh_style="smooth")
    water = build_water(wet_island, options)
    mesh = exporters.mesh.build_mesh(wet_island, options)
    top = mesh.faces[mesh.face_kind == exporters.mesh.TOP]
    tri = mesh.vertices[top]
    for curve in water.curves[:10]:
        for p in curve.points[::3]:
            # The top triangle under p, by barycentric coordinates in (X, Z).
            a, b, c = tri[:, 0][:, [0, 2]], tri[:, 1][:, [0, 2]], tri[:, 2][:, [0, 2]]
            v0, v1, v2 = b - a, c - a, p[[0, 2]] - a
            den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
            u = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
            v = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
            hit = np.flatnonzero((u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9))
            assert len(hit)
            k = hit[0]
            surface = tri[k, 0, 1] + u[k] * (tri[k, 1, 1] - tri[k, 0, 1]) + v[k] * (tri[k, 2, 1] - tri[k, 0, 1])
            assert p[1] == pytest.approx(max(surface, 0.0) + WATER_OFFSET, abs=1e-6)


def test_water_faces_face_up_except_the_steps_down_terrace_walls(wet_island):
    water = build_water(wet_island, ExportOptions())
    v = water.vertices[water.faces]
    normal = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    area = np.linalg.norm(normal, axis=1)
    real = area > 1e-9
    lakes = water.face_kind == 0
    assert np.all(normal[real & lakes, 1] > 0)  # lakes: every triangle faces up
    # Rivers: a wide river folds on the inside of a sharp bend (the material is double-sided);
    # those folds stay a sliver of the ribbon.
    down = real & (normal[:, 1] < -1e-9 * area)
    assert area[down].sum() <= 0.01 * area[~lakes].sum()
    vertical = real & (np.abs(normal[:, 1]) <= 1e-9 * area)
    assert np.all(water.face_kind[vertical] == 1)  # only river steps stand upright, never a lake


@pytest.mark.parametrize("style", ["terraced", "smooth"])
def test_gltf_water_node_is_valid(wet_island, style, tmp_path):
    (path,) = exporters.export(wet_island, "gltf", tmp_path, "w", mesh_style=style, texture_size=64)
    doc, _ = read_glb(path)
    assert [n["name"] for n in doc["nodes"]] == ["Island", "Water"]
    water = doc["materials"][doc["meshes"][1]["primitives"][0]["material"]]
    assert water["name"] == "Water" and water["alphaMode"] == "BLEND"
    issues = gltf_validator_report(path)["issues"]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]) == (0, 0, 0, 0), \
        [m["code"] for m in issues["messages"]]


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_usd_rivers_are_basis_curves_and_lakes_a_mesh_with_the_water_material(wet_island, up, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, UsdShade

    exporters.export(wet_island, "usd", tmp_path, "w", up_axis=up, texture_size=64)
    stage = Usd.Stage.Open(str(tmp_path / "w.usda"))
    rivers = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Island/Geom/Water/Rivers"))
    assert rivers and rivers.GetTypeAttr().Get() == "linear"
    counts = list(rivers.GetCurveVertexCountsAttr().Get())
    widths = np.array(rivers.GetWidthsAttr().Get())
    assert sum(counts) == len(rivers.GetPointsAttr().Get()) == len(widths) and rivers.GetWidthsInterpolation() == "vertex"
    assert widths.min() > 0 and len(counts) == len([r for r in wet_island.rivers if len(r.points) > 1 or r.joins < 0])
    lakes = UsdGeom.Mesh(stage.GetPrimAtPath("/Island/Geom/Water/Lakes"))
    assert lakes and len(lakes.GetFaceVertexCountsAttr().Get()) > 0
    for prim in (rivers.GetPrim(), lakes.GetPrim()):
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        assert material.GetPath() == "/Island/Looks/Water"
    up_index = 1 if up == "Y" else 2
    points = np.array(rivers.GetPointsAttr().Get())
    assert points[:, up_index].min() > -1.0  # on the land, not under the sea floor
    for layer in ("w.usda", "w/geo.usdc", "w/mtl.usda"):
        errors, _ = usd_validate(tmp_path / layer)
        assert errors == []


def test_geojson_lakes_are_valid_polygons_gdal_reads(wet_island, tmp_path):
    shapely = pytest.importorskip("shapely")
    pyogrio = pytest.importorskip("pyogrio")
    from shapely.geometry import shape

    (path,) = exporters.export(wet_island, "geojson", tmp_path, "w")
    doc = json.loads(path.read_text())
    lakes = [f for f in doc["features"] if f["properties"]["kind"] == "lake"]
    rivers = [f for f in doc["features"] if f["properties"]["kind"] == "river"]
    assert len(lakes) == len(wet_island.lakes) and len(rivers) == len(wet_island.rivers)
    for feature, lake in zip(lakes, wet_island.lakes):
        geometry = shape(feature["geometry"])
        assert geometry.is_valid
        assert geometry.area == pytest.approx(float(wet_island.area[lake.cells].sum()), rel=1e-4)
    assert pyogrio.read_info(path)["features"] == len(doc["features"])


def test_no_hydrology_gives_the_islands_of_before(tmp_path):
    dry = islandkit.generate(REFERENCE, seed=7, cells=600, lloyd=10, enabled=False)
    assert "river" not in dry.cell_data and not dry.products
    paths = exporters.export_many(dry, ["png", "json", "gltf"], tmp_path, "d", ExportOptions(texture_size=64))
    assert not any(p.name.endswith(".water.png") for p in paths)
    doc = json.loads((tmp_path / "d.regions.json").read_text())
    assert "rivers" not in doc and "river" not in doc["regions"][0]
    glb, _ = read_glb(tmp_path / "d.glb")
    assert [n["name"] for n in glb["nodes"]] == ["Island"]


def _water_defects(path) -> tuple[int, int, int]:
    """(triangles, zero-area triangles, triangles whose winding disagrees with their vertex normals)
    of the ``Water`` mesh of the glb at ``path``, read back from the file."""
    doc, blob = read_glb(path)
    mesh = next(i for i, m in enumerate(doc["meshes"]) if m["name"] == "Water")
    prims = read_primitives(doc, blob, mesh)
    v = prims["POSITION"].astype(np.float64)[prims["faces"]]
    geometric = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])  # counter-clockwise front faces (glTF 3.7.2.1)
    area = 0.5 * np.linalg.norm(geometric, axis=1)
    zero = area < 1e-9
    normals = prims["NORMAL"].astype(np.float64)[prims["faces"]]  # (f, 3 corners, 3)
    against = ~zero & np.any(np.einsum("fk,fck->fc", geometric, normals) <= 0, axis=1)
    return len(v), int(zero.sum()), int(against.sum())


@pytest.mark.parametrize("style", ["smooth", "terraced"])
@pytest.mark.parametrize("preset", [None, "reference"])
def test_gltf_water_has_no_zero_area_or_back_wound_triangles(preset, style, tmp_path):
    # The command line's island (seed 1, default cells), as outside consumers measured it: on
    # --preset reference --mesh-style terraced, 18 of 1,896 triangles had no area and 155 faced down.
    config = islandkit.IslandConfig() if preset is None else islandkit.IslandConfig().with_preset(preset)
    island = islandkit.generate(config, seed=1)
    (path,) = exporters.export(island, "gltf", tmp_path, "w", mesh_style=style, texture_size=64)
    triangles, zero, against = _water_defects(path)
    assert triangles > 100
    assert (zero, against) == (0, 0)
    issues = gltf_validator_report(path)["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), [m["code"] for m in issues["messages"]]
