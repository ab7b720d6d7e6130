"""NAME.rivers.json: river splines in the glTF frame on the mesh's surface, agreeing with the glb's and USD's water, from the CLI, batch and the API."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import exporters
import islandkit
from exporters import ExportOptions
from exporters.mesh.water import WATER_OFFSET
from helpers import REPO, ajv, read_glb, read_primitives, rivers_validator
from islandkit.cli import main

SCHEMA = REPO / "exporters" / "schemas" / "rivers.schema.json"


@pytest.fixture(scope="module")
def island():
    return islandkit.generate(seed=4, cells=1500, lloyd=5)


@pytest.fixture(scope="module", params=["smooth", "terraced"])
def exported(request, island, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"rivers_{request.param}")
    exporters.export_many(island, ["rivers", "gltf"], folder, "isle",
                          ExportOptions(mesh_style=request.param, texture_size=64, sea=False))
    doc = json.loads((folder / "isle.rivers.json").read_text(encoding="utf-8"))
    return request.param, folder, doc


def test_file_validates_against_its_schema_and_has_every_river(island, exported):
    style, _, doc = exported
    errors = [e.message for e in rivers_validator(reference=style == "smooth").iter_errors(doc)]
    assert errors == []
    assert rivers_validator().is_valid(doc)
    ids = {r["id"] for r in doc["rivers"]}
    assert len(doc["rivers"]) > 10 and ids == {int(r.id) for r in island.products["rivers"]}
    for r in doc["rivers"]:
        assert len(r["points"]) == len(r["width"]) == len(r["discharge"]) == len(r["cell"]) >= 2
        assert r["joins"] == -1 or r["joins"] in ids
    assert doc["frame"]["up_axis"] == "+Y" and doc["frame"]["units"] == "m"


def test_schema_compiles_and_validates_in_ajv_strict_mode(exported, tmp_path):
    _, folder, _ = exported
    run = ajv("validate", "--spec=draft2020", "--strict=true", "-s", str(SCHEMA), "-d", str(folder / "isle.rivers.json"))
    assert run.returncode == 0, run.stderr + run.stdout


def test_every_point_lies_within_a_cell_of_its_rivers_cells(island, exported):
    _, _, doc = exported
    mpu, size = doc["frame"]["meters_per_unit"], doc["frame"]["canvas_size"]
    tree = cKDTree(island.sites)
    offsets, neighbours = island.cells.neighbor_offsets, island.cells.neighbor_cells
    for r in doc["rivers"]:
        own = np.asarray(r["cells"])
        near = set(own.tolist())
        for c in own.tolist():
            near.update(neighbours[offsets[c]:offsets[c + 1]].tolist())
        p = np.asarray(r["points"])
        canvas = np.column_stack([p[:, 0] / mpu + size / 2, p[:, 2] / mpu + size / 2])
        dist, cell = tree.query(canvas)
        assert set(cell.tolist()) <= near, (r["id"], sorted(set(cell.tolist()) - near))
        # the file's cell of each point is its nearest site (to the 0.1 mm rounding: shore points lie on an edge)
        theirs = np.linalg.norm(canvas - island.sites[r["cell"]], axis=1)
        assert (theirs - dist).max() < 1e-3 / mpu, r["id"]


def _surface_height(vertices: np.ndarray, faces: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """The highest glTF mesh triangle (X, Y up, Z) under each (x, z) point: (m,), NaN where none is."""
    tri = vertices[faces]  # (f, 3, 3)
    centres = tri[:, :, [0, 2]].mean(axis=1)
    _, near = cKDTree(centres).query(xz, k=min(48, len(faces)))
    a, b, c = (tri[near, i] for i in range(3))  # (m, k, 3)
    v0, v1, v2 = (b - a)[..., [0, 2]], (c - a)[..., [0, 2]], xz[:, None, :] - a[..., [0, 2]]
    det = v0[..., 0] * v1[..., 1] - v0[..., 1] * v1[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (v2[..., 0] * v1[..., 1] - v2[..., 1] * v1[..., 0]) / det
        v = (v0[..., 0] * v2[..., 1] - v0[..., 1] * v2[..., 0]) / det
        inside = (det != 0) & (u >= -1e-7) & (v >= -1e-7) & (u + v <= 1 + 1e-7)
        y = a[..., 1] + u * (b[..., 1] - a[..., 1]) + v * (c[..., 1] - a[..., 1])  # NaN off degenerate ones
    return np.where(inside, y, -np.inf).max(axis=1)


def test_points_lie_on_the_glb_terrain_surface_plus_the_water_offset(exported):
    style, folder, doc = exported
    gltf, blob = read_glb(folder / "isle.glb")
    island_node = next(n for n in gltf["nodes"] if n["name"] == "Island")
    mesh = read_primitives(gltf, blob, island_node["mesh"])
    points = []
    for r in doc["rivers"]:
        p = np.asarray(r["points"])
        if style == "terraced":
            # Points on a terrace wall have no one height under them: where the river crosses a wall
            # it has two points there, one on each terrace, and a main stem ends on the wall to the
            # sea or lake cell it runs into. Compare the others.
            on_wall = np.zeros(len(p), dtype=bool)
            same = (p[1:, [0, 2]] == p[:-1, [0, 2]]).all(axis=1)
            on_wall[1:] |= same
            on_wall[:-1] |= same
            on_wall[-1] |= r["joins"] < 0
            p = p[~on_wall]
        points.append(p)
    points = np.concatenate(points)
    surface = _surface_height(mesh["POSITION"].astype(np.float64), mesh["faces"], points[:, [0, 2]])
    assert np.isfinite(surface).all(), "a point outside the mesh"
    expected = np.maximum(surface, 0.0) + WATER_OFFSET
    assert np.abs(points[:, 1] - expected).max() < 2e-3, np.abs(points[:, 1] - expected).max()
    assert doc["surface"] == {**doc["surface"], "mesh_style": style, "water_offset": WATER_OFFSET}


def test_width_and_discharge_never_shrink_downstream_and_width_follows_discharge(island, exported):
    _, _, doc = exported
    a, b = island.config.hydrology.width_coefficient, island.config.hydrology.width_exponent
    for r in doc["rivers"]:
        width, q = np.asarray(r["width"]), np.asarray(r["discharge"])
        assert (np.diff(width) >= 0).all() and (np.diff(q) >= 0).all(), r["id"]
        assert (q > 0).all()
        # Hydraulic geometry: width = a Q^b at the cells; between them both are interpolated along
        # the river alike, so a Q^b (concave) is never below the width, and equal at the two ends.
        assert (width <= a * q ** b + 2e-3).all(), r["id"]
        assert np.allclose(width[[0, -1]], a * q[[0, -1]] ** b, rtol=1e-2, atol=2e-3), r["id"]


def test_tributaries_end_on_a_point_of_the_river_they_join_and_main_stems_at_their_mouth(island, exported):
    _, _, doc = exported
    by_id = {r["id"]: r for r in doc["rivers"]}
    tributaries = [r for r in doc["rivers"] if r["joins"] >= 0]
    assert tributaries
    for r in tributaries:
        host = by_id[r["joins"]]
        assert r["points"][-1] == host["points"][r["join_index"]]
        assert r["cells"][-1] in host["cells"]
    for r in doc["rivers"]:
        if r["joins"] < 0:
            assert r["join_index"] == -1 and r["mouth"] in ("sea", "lake")


def test_the_same_polylines_as_the_usd_basis_curves(island, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    exporters.export_many(island, ["rivers", "usd"], tmp_path, "u", ExportOptions(texture_size=32))
    doc = json.loads((tmp_path / "u.rivers.json").read_text())
    stage = Usd.Stage.Open(str(tmp_path / "u.usda"))  # held: its prims die with it
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Island/Geom/Water/Rivers"))
    counts = list(curves.GetCurveVertexCountsAttr().Get())
    assert counts == [len(r["points"]) for r in doc["rivers"]]
    usd_points = np.asarray(curves.GetPointsAttr().Get(), dtype=np.float64)
    ours = np.concatenate([np.asarray(r["points"]) for r in doc["rivers"]])
    assert np.abs(usd_points - ours).max() < 1e-3  # float32 in USD, 0.1 mm in the JSON
    widths = np.asarray(curves.GetWidthsAttr().Get(), dtype=np.float64)
    assert np.abs(widths - np.concatenate([r["width"] for r in doc["rivers"]])).max() < 1e-3


def test_cli_export_and_batch_write_it_and_formats_lists_it(tmp_path, capsys):
    assert main(["export", "-f", "rivers", "--cells", "400", "--lloyd", "2", "--seed", "3", "--out",
                 str(tmp_path / "e"), "-q"]) == 0
    exported = (tmp_path / "e" / "island_3.rivers.json").read_bytes()
    assert rivers_validator().is_valid(json.loads(exported))
    assert main(["batch", "--seeds", "3", "-f", "rivers", "--cells", "400", "--lloyd", "2", "--out",
                 str(tmp_path / "b"), "-q"]) == 0
    assert (tmp_path / "b" / "island_3.rivers.json").read_bytes() == exported  # the same bytes
    capsys.readouterr()
    assert main(["formats"]) == 0
    assert "rivers: river splines" in capsys.readouterr().out


def test_an_island_without_hydrology_gets_an_empty_list(tmp_path):
    dry = islandkit.generate(seed=2, cells=200, lloyd=1, enabled=False)
    (path,) = exporters.export(dry, "rivers", tmp_path)
    doc = json.loads(Path(path).read_text())
    assert doc["rivers"] == [] and rivers_validator().is_valid(doc)
