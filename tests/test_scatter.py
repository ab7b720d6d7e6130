"""The scatter format: Poisson-disc placements per species, per-biome densities, rules, and the same points in CSV, JSON, glb (three.js, Blender) and USD."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

import exporters
import islandkit
from exporters import ExportOptions
from exporters.mesh import TOP, build_mesh
from exporters.scatter import COLUMNS, SCHEMA_PATH, schema
from exporters.scatterpoints import SPECIES, Species, poisson_disc, scatter_points
from helpers import ajv, bpy_summary, gltf_validator_report, read_accessor, read_glb, three_summary, usd_validate
from islandkit.cli import main
from islandkit.formats import shared_work

CELLS = 3000


@pytest.fixture(scope="module")
def island():
    return islandkit.generate(seed=3, cells=CELLS)


@pytest.fixture(scope="module")
def written(island, tmp_path_factory):
    """One export of scatter, glTF and the USD asset with the instancer: the files and the placements."""
    out = tmp_path_factory.mktemp("scatter")
    options = ExportOptions(texture_size=64, usd_scatter=True)
    with shared_work():
        exporters.export_many(island, ["scatter", "usd"], out, "s", options)
        placements = scatter_points(island, options)
    rows = list(csv.DictReader((out / "s.scatter.csv").open(encoding="utf-8")))
    return out, placements, rows, options


def test_the_same_island_gives_the_same_placements_and_a_species_never_moves_another(island, written):
    _, placements, _, options = written
    again = scatter_points(island, options)  # outside an export: computed afresh
    for name in ("xyz", "yaw", "scale", "species_index", "biome", "cell"):
        assert np.array_equal(getattr(placements, name), getattr(again, name)), name
    # Without the conifers, the rocks are where they were (each species has its own stream).
    alone = scatter_points(island, options.replace(scatter_species="rock"))
    rock = [s.name for s in placements.species].index("rock")
    assert np.array_equal(alone.xyz, placements.xyz[placements.species_index == rock])
    assert len(alone) > 0


def test_densities_per_biome_are_within_10_percent_of_the_configured_ones(written):
    _, p, _, _ = written
    checked = 0
    for k, sp in enumerate(p.species):
        for biome, per_ha in sp.densities().items():
            expected = p.eligible_area[k, biome] * per_ha / 1e4
            if expected < 300:  # too few for a 10 % test (binomial noise alone is ~6 % at 300)
                continue
            count = int(np.sum((p.species_index == k) & (p.biome == biome)))
            assert abs(count / expected - 1) < 0.10, (sp.name, biome, count, expected)
            checked += 1
    assert checked >= 4, "the island has too few species-biome pairs to test"


def _surface_oracle(mesh, cell: int, x: float, y: float) -> tuple[float, float]:
    """Height and slope (deg) of the glTF mesh's top face over (x, y) of the +Z-up frame, by brute
    force over the faces of the cell (the mesh's own triangles, not the scatter's search)."""
    faces = np.nonzero((mesh.cell_of_face == cell) & (mesh.face_kind == TOP))[0]
    tri = mesh.vertices[mesh.faces[faces]]  # glTF frame: (X, height, Z) with Z = -y
    px, pz = x, -y
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    den = (b[:, 2] - c[:, 2]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 2] - c[:, 2])
    w1 = ((b[:, 2] - c[:, 2]) * (px - c[:, 0]) + (c[:, 0] - b[:, 0]) * (pz - c[:, 2])) / den
    w2 = ((c[:, 2] - a[:, 2]) * (px - c[:, 0]) + (a[:, 0] - c[:, 0]) * (pz - c[:, 2])) / den
    w3 = 1 - w1 - w2
    inside = np.nonzero((w1 >= -1e-6) & (w2 >= -1e-6) & (w3 >= -1e-6))[0]
    assert len(inside), (cell, x, y)
    i = inside[0]
    z = w1[i] * a[i, 1] + w2[i] * b[i, 1] + w3[i] * c[i, 1]
    n = np.cross(b[i] - a[i], c[i] - a[i])
    return float(z), math.degrees(math.acos(abs(n[1]) / np.linalg.norm(n)))


def test_placements_sit_on_the_gltf_terrain_surface_on_land_below_their_slope_limit(island, written):
    _, p, _, options = written
    mesh = build_mesh(island, options)
    lake = np.asarray(island.cell_data["lake"])
    assert np.asarray(island.is_land)[p.cell].all() and (lake[p.cell] < 0).all()
    # The cell column is the nearest site (the Voronoi cell) of (x, y).
    canvas = np.column_stack([p.xyz[:, 0] + 750.0, 750.0 - p.xyz[:, 1]])
    assert np.array_equal(cKDTree(island.sites).query(canvas)[1], p.cell)
    rng = np.random.default_rng(0)
    for i in rng.choice(len(p), 150, replace=False).tolist():
        z, slope = _surface_oracle(mesh, int(p.cell[i]), *p.xyz[i, :2])
        assert abs(p.xyz[i, 2] - z) < 2e-3, (i, p.xyz[i], z)  # rounded to 1 mm
        assert slope <= p.species[p.species_index[i]].max_slope + 0.05
        assert z >= p.species[p.species_index[i]].min_height - 1e-3


def test_no_placement_on_a_river_or_closer_to_water_than_its_rule(island, written):
    from exporters.water import river_paths

    _, p, _, _ = written
    paths = river_paths(island)
    assert paths, "the test island has rivers"
    # Distance from each placement to the rivers' centre lines (segments), in metres.
    seg_a = np.concatenate([r.points[:-1] for r in paths]) - 750.0
    seg_b = np.concatenate([r.points[1:] for r in paths]) - 750.0
    half_width = np.concatenate([0.5 * (r.width[:-1] + r.width[1:]) for r in paths]) / 2
    xy = np.column_stack([p.xyz[:, 0], -p.xyz[:, 1]])
    near = cKDTree(0.5 * (seg_a + seg_b)).query(xy, k=min(8, len(seg_a)))[1].reshape(len(xy), -1)
    a, b = seg_a[near], seg_b[near]
    t = np.clip(np.einsum("ijk,ijk->ij", xy[:, None] - a, b - a) / np.maximum(np.einsum("ijk,ijk->ij", b - a, b - a), 1e-12), 0, 1)
    dist = np.linalg.norm(xy[:, None] - (a + t[..., None] * (b - a)), axis=2) - half_width[near]
    rule = np.array([s.min_water_distance for s in p.species])[p.species_index]
    # The rule is measured on a raster of 1500 m / 1024 px: allow one pixel and a half.
    assert (dist.min(axis=1) >= rule - 2.3).all()


def test_poisson_disc_minimum_distance_holds_per_species(written):
    _, p, _, _ = written
    for k, sp in enumerate(p.species):
        xy = p.xyz[p.species_index == k, :2]
        if len(xy) < 2:
            continue
        d, _ = cKDTree(xy).query(xy, k=2)
        assert d[:, 1].min() >= sp.spacing - 2e-3, sp.name  # positions rounded to 1 mm


def test_poisson_disc_fills_the_plane_evenly():
    grid = np.ones((200, 200), dtype=bool)
    points = poisson_disc(grid, 1 / math.sqrt(2), np.random.default_rng(5))
    d, _ = cKDTree(points).query(points, k=2)
    assert d[:, 1].min() >= 1.0
    assert 0.55 < len(points) / (200 / math.sqrt(2)) ** 2 < 0.68  # points per r², below a maximal pattern


def test_csv_json_glb_and_usd_hold_the_same_placements(written):
    out, p, rows, _ = written
    doc = json.loads((out / "s.scatter.json").read_text(encoding="utf-8"))
    assert doc["columns"] == list(COLUMNS) and doc["count"] == len(rows) == len(p) > 1000
    table = np.array(doc["placements"], dtype=np.float64)
    csv_xyz = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in rows])
    assert np.array_equal(table[:, :3], csv_xyz) and np.array_equal(csv_xyz, p.xyz)
    names = [s["name"] for s in doc["species"]]
    assert [names[int(k)] for k in table[:, 5]] == [r["species"] for r in rows]
    assert [s["count"] for s in doc["species"]] == p.counts().tolist()
    gl, blob = read_glb(out / "s.scatter.glb")
    assert gl["extensionsRequired"] == ["EXT_mesh_gpu_instancing"]
    for node in gl["nodes"][1:]:
        ext = node["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]
        t = read_accessor(gl, blob, ext["TRANSLATION"])
        k = names.index(node["name"])
        mine = p.xyz[p.species_index == k]
        assert np.allclose(t, np.column_stack([mine[:, 0], mine[:, 2], -mine[:, 1]]), atol=1e-4)
        q = read_accessor(gl, blob, ext["ROTATION"])
        assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6)
        for acc in ext.values():
            assert "target" not in gl["bufferViews"][gl["accessors"][acc]["bufferView"]]
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out / "s.usda"))
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/Island/Scatter/Instances"))
    positions = np.array(inst.GetPositionsAttr().Get())
    assert len(positions) == len(rows)
    assert np.allclose(positions, np.column_stack([p.xyz[:, 0], p.xyz[:, 2], -p.xyz[:, 1]]), atol=1e-4)  # +Y up
    assert list(inst.GetProtoIndicesAttr().Get()) == p.species_index.tolist()
    assert [t.name for t in inst.GetPrototypesRel().GetTargets()] == names


def test_usd_instancer_is_valid_and_kept_out_of_usdz(island, written, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd

    out, p, _, options = written
    for layer in ("s.usda", "s/geo.usdc"):
        errors, _ = usd_validate(out / layer)
        assert errors == [], errors
    (usdz,) = exporters.export_many(island, ["usdz"], tmp_path, "ar", options)
    stage = Usd.Stage.Open(str(usdz))
    assert stage.GetPrimAtPath("/Island/Geom").IsValid() and not stage.GetPrimAtPath("/Island/Scatter").IsValid()


def test_glb_is_validator_clean_and_three_js_builds_instanced_meshes(written):
    out, p, _, _ = written
    report = gltf_validator_report(out / "s.scatter.glb")
    issues = report["issues"]
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"][:5]
    # Validator 2.0.0-dev.3.10 does not know the extension: it says so, and so cannot see that the
    # instance accessors are used; nothing else.
    codes = {m["code"] for m in issues["messages"]}
    assert codes <= {"UNSUPPORTED_EXTENSION", "UNUSED_OBJECT"}, codes
    three = three_summary(out / "s.scatter.glb")
    counts = {o["name"]: o["count"] for o in three["objects"] if o["instanced"]}
    assert counts == {sp.name: int(n) for sp, n in zip(p.species, p.counts()) if n}
    first = next(o for o in three["objects"] if o["instanced"])
    k = [s.name for s in p.species].index(first["name"])
    x, y, z = p.xyz[p.species_index == k][0]
    assert np.allclose(first["first"], [x, z, -y], atol=1e-3)


@pytest.mark.importer
def test_blender_imports_every_instance(island, tmp_path):
    # A sparse scatter, so Blender (which makes an object per instance) stays quick.
    exporters.export(island, "scatter", tmp_path, "b", scatter_density=0.03, texture_size=32)
    rows = list(csv.DictReader((tmp_path / "b.scatter.csv").open(encoding="utf-8")))
    summary = bpy_summary(tmp_path / "b.scatter.glb")
    meshes = [m for m in summary["meshes"] if m["faces"] > 0]
    assert len(meshes) == len(rows) > 20
    per_species = {}
    for m in meshes:
        per_species[m["materials"][0]] = per_species.get(m["materials"][0], 0) + 1
    expected = {}
    for r in rows:
        expected[r["species"]] = expected.get(r["species"], 0) + 1
    assert per_species == expected


def test_json_matches_its_schema_in_ajv_strict_mode_and_the_shipped_schema_is_current(written):
    out, _, _, _ = written
    assert json.loads(SCHEMA_PATH.read_text(encoding="utf-8")) == schema()
    run = ajv("validate", "--spec=draft2020", "--strict=true", "-s", str(SCHEMA_PATH), "-d", str(out / "s.scatter.json"))
    assert run.returncode == 0, run.stderr + run.stdout


def test_density_masks_are_8_bit_and_zero_in_the_sea(island, written):
    from PIL import Image

    out, p, _, _ = written
    doc = json.loads((out / "s.scatter.json").read_text(encoding="utf-8"))
    for sp in doc["species"]:
        image = Image.open(out / sp["mask"])
        assert image.mode == "L" and image.size == (1024, 1024)
        a = np.asarray(image)
        if sp["count"]:
            assert a.max() == 255
        assert a[0, 0] == 0  # the canvas corner is sea


def test_rules_files_change_species_and_bad_ones_are_one_line(tmp_path, capsys):
    rules = tmp_path / "rules.toml"
    rules.write_text('[conifer]\nmax_slope = 4\n[conifer.density]\n"temperate seasonal forest" = 200\n'
                     '[fern]\nshape = "tuft"\nspacing = 1.5\ndensity = {"temperate seasonal forest" = 300}\n')
    args = ["export", "-f", "scatter", "--cells", "600", "--lloyd", "2", "--out", str(tmp_path), "-q",
            "--scatter-rules", str(rules), "--scatter-species", "conifer", "--scatter-species", "fern"]
    assert main(args) == 0
    doc = json.loads((tmp_path / "island_1.scatter.json").read_text(encoding="utf-8"))
    assert [s["name"] for s in doc["species"]] == ["conifer", "fern"]
    assert doc["species"][0]["max_slope"] == 4.0 and doc["species"][1]["count"] > 0
    for bad, needle in [('[conifer]\nmax_slope = 95\n', "max_slope = 95"),
                        ('[conifer]\nheight_m = 3\n', "unknown key 'height_m'"),
                        ('[conifer]\ndensity = {atlantis = 3}\n', "unknown biome 'atlantis'"),
                        ('[conifer]\ndensity = {taiga = 9000}\n', "more than")]:
        rules.write_text(bad)
        capsys.readouterr()
        assert main([*args[:-2], "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err.strip()
        assert needle in err and len(err.splitlines()) == 1, err
        assert not (tmp_path / "bad").exists()


def test_built_in_species_are_valid_and_their_densities_physical():
    for sp in SPECIES:
        assert isinstance(sp, Species) and sp.densities()
        assert max(sp.densities().values()) <= 1500  # per hectare


def test_batch_writes_the_scatter_of_every_island(tmp_path):
    assert main(["batch", "--seeds", "1-2", "-f", "scatter", "--cells", "200", "--lloyd", "1", "--workers", "1",
                 "--scatter-density", "0.1", "--scatter-raster-size", "256", "--out", str(tmp_path), "-q"]) == 0
    for seed in (1, 2):
        doc = json.loads((tmp_path / f"island_{seed}.scatter.json").read_text(encoding="utf-8"))
        assert doc["seed"] == seed and doc["count"] > 0 and doc["density_factor"] == 0.1
