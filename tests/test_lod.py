"""--lods N: LOD tiles (no cracks between tiles and levels, triangle targets, validator) and their refusals."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import islandkit
from exporters.tiles import tile_indices
from islandkit.cli import main

from helpers import gltf_validator_report, read_accessor, read_glb

K, LODS, RATIO = 4, 2, 0.5
OPTS = dict(texture_size=64, tiles=K, lods=LODS)


@pytest.fixture(scope="module")
def island():
    return islandkit.generate(seed=7, cells=1500, lloyd=10)


@pytest.fixture(scope="module")
def glb(island, tmp_path_factory):
    import exporters

    path, = exporters.export(island, "gltf", tmp_path_factory.mktemp("lod"), "isl", **OPTS)
    return path


@pytest.fixture(scope="module")
def levels(glb):
    """``{(i, j): [(vertices float32 (v, 3), faces (f, 3), extras), ...]}`` per tile, LOD0 first."""
    doc, blob = read_glb(glb)
    out = {}
    for c in doc["nodes"][0]["children"]:
        tile = doc["nodes"][c]
        assert "mesh" not in tile
        i, j = tile["extras"]["tile"]
        names = [doc["nodes"][n]["name"] for n in tile["children"]]
        assert names == [f"Tile_x{i}_y{j}_LOD{k}" for k in range(LODS + 1)]
        out[(i, j)] = []
        for n in tile["children"]:
            node = doc["nodes"][n]
            prim, = doc["meshes"][node["mesh"]]["primitives"]
            v = read_accessor(doc, blob, prim["attributes"]["POSITION"])
            f = read_accessor(doc, blob, prim["indices"]).astype(np.int64).reshape(-1, 3)
            out[(i, j)].append((v, f, node["extras"]))
    assert sorted(out) == sorted(tile_indices(K))
    return out


def test_lod_glb_is_validator_clean(glb):
    issues = gltf_validator_report(glb)["issues"]
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"], issues["numHints"]) == (0, 0, 0, 0), \
        issues["messages"][:5]


def test_lod0_is_the_tile_without_lods(island, levels, tmp_path):
    import exporters

    path, = exporters.export(island, "gltf", tmp_path, "isl", texture_size=64, tiles=K)
    doc, blob = read_glb(path)
    for c in doc["nodes"][0]["children"]:
        node = doc["nodes"][c]
        prim, = doc["meshes"][node["mesh"]]["primitives"]
        v0, f0, _ = levels[tuple(node["extras"]["tile"])][0]
        assert np.array_equal(read_accessor(doc, blob, prim["attributes"]["POSITION"]), v0)


def _weld(parts):
    """The union of ``[(vertices, faces)]`` welded where positions are equal bit for bit."""
    import trimesh

    v = np.concatenate([p[0] for p in parts])
    off = np.cumsum([0] + [len(p[0]) for p in parts])[:-1]
    f = np.concatenate([p[1] + o for p, o in zip(parts, off)])
    unique, inverse = np.unique(v, axis=0, return_inverse=True)
    return trimesh.Trimesh(unique, inverse.reshape(-1)[f], process=False, validate=False)


@pytest.mark.parametrize("choose", ["all0", "all1", "all2", "checker02", "checker12", "diagonal"])
def test_no_cracks_between_tiles_at_any_mix_of_levels(levels, choose):
    """Any tile at any level beside any other at any level: the island welded from them is
    closed (a crack or a T-junction on a seam leaves edges used once) and consistently wound.
    Equal positions are equal float32 bits, so a seam closes only if its vertices are identical."""
    pick = {"all0": lambda i, j: 0, "all1": lambda i, j: 1, "all2": lambda i, j: 2,
            "checker02": lambda i, j: 2 * ((i + j) % 2), "checker12": lambda i, j: 1 + (i + j) % 2,
            "diagonal": lambda i, j: (i + 2 * j) % 3}[choose]
    solid = _weld([levels[t][pick(*t)][:2] for t in levels])
    assert solid.is_watertight and solid.is_winding_consistent


def test_seam_vertices_identical_across_neighbours_and_levels(levels):
    """The vertices two neighbouring tiles share at LOD0 are in every level of both, bit for bit."""
    def rows(v):
        return {r.tobytes() for r in np.ascontiguousarray(v)}

    checked = 0
    for (a, b) in itertools.combinations(levels, 2):
        if abs(a[0] - b[0]) + abs(a[1] - b[1]) != 1:
            continue
        seam = rows(levels[a][0][0]) & rows(levels[b][0][0])
        assert seam
        for level in range(LODS + 1):
            assert seam <= rows(levels[a][level][0]) and seam <= rows(levels[b][level][0])
        checked += 1
    assert checked == 2 * K * (K - 1)


def test_level_triangle_counts_within_ten_percent_of_target(levels):
    """LOD k aims at RATIO**k of LOD0's surface triangles; the skirt and bottom cap are kept."""
    for tile, per_level in levels.items():
        v0, f0, _ = per_level[0]
        tri = v0[f0].astype(np.float64)
        base = v0[:, 1].min()
        half = np.abs(v0[:, [0, 2]]).max()
        cap = (tri[:, :, 1] == base).all(axis=1)
        skirt = np.zeros(len(f0), dtype=bool)
        for axis in (0, 2):
            for side in (-half, half):
                skirt |= (tri[:, :, axis] == side).all(axis=1)
        kept = int((cap | skirt).sum())
        surface = len(f0) - kept
        for level in range(1, LODS + 1):
            v, f, extras = per_level[level]
            target = round(surface * RATIO ** level) + kept
            assert extras["target_triangles"] == target
            assert abs(len(f) - target) <= 0.1 * target, (tile, level, len(f), target)
            assert len(f) < len(per_level[level - 1][1])


def test_lods_with_quantize_is_refused(tmp_path, capsys):
    code = main(["export", "-f", "gltf", "--cells", "300", "--lloyd", "2", "--tiles", "2", "--lods", "1",
                 "--gltf-quantize", "--texture-size", "64", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "lods" in err[0] and "gltf_quantize" in err[0]
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("layout", ["layered", "single"])
def test_usd_lod_variants(island, levels, tmp_path, layout):
    """Each tile prim has a variantSet "LOD" (LOD0 selected); every variant is a valid mesh whose
    points are that level's glTF positions and whose biome subsets still partition its faces."""
    pytest.importorskip("pxr")
    import exporters
    from helpers import assert_usd_valid
    from pxr import Usd, UsdGeom

    extra = {"usd_layout": "single"} if layout == "single" else {}
    paths = exporters.export(island, "usd", tmp_path, "isl", **OPTS, **extra)
    top = tmp_path / ("isl.usdc" if extra else "isl.usda")
    for p in paths:
        if p.suffix in (".usda", ".usdc"):
            assert_usd_valid(p)
    stage = Usd.Stage.Open(str(top))
    for (i, j), per_level in levels.items():
        prim = stage.GetPrimAtPath(f"/Island/Geom/Tiles/Tile_x{i}_y{j}")
        vset = prim.GetVariantSets().GetVariantSet("LOD")
        assert vset.GetVariantNames() == [f"LOD{k}" for k in range(LODS + 1)]
        assert vset.GetVariantSelection() == "LOD0"
        for level in range(LODS + 1):
            vset.SetVariantSelection(f"LOD{level}")
            mesh = UsdGeom.Mesh(prim)
            points = np.asarray(mesh.GetPointsAttr().Get())
            v, f, _ = per_level[level]
            assert np.array_equal(points, v), level  # +Y up: the same float32 positions as the glTF
            n = len(mesh.GetFaceVertexCountsAttr().Get())
            assert n == len(f)
            lo, hi = np.asarray(mesh.GetExtentAttr().Get())
            assert np.allclose(lo, points.min(axis=0)) and np.allclose(hi, points.max(axis=0))
            assert len(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("cellId").Get()) == n
            subsets = UsdGeom.Subset.GetAllGeomSubsets(mesh)
            faces = np.sort(np.concatenate([np.asarray(s.GetIndicesAttr().Get(), dtype=np.int64) for s in subsets]))
            assert np.array_equal(faces, np.arange(n))
        vset.SetVariantSelection("LOD0")


def test_lods_without_tiles_make_the_island_one_tile(island, tmp_path):
    import exporters

    path, = exporters.export(island, "gltf", tmp_path, "isl", texture_size=64, lods=1)
    doc, _ = read_glb(path)
    tile, = [doc["nodes"][c] for c in doc["nodes"][0]["children"]]
    assert tile["name"] == "Tile_x0_y0"
    assert [doc["nodes"][c]["name"] for c in tile["children"]] == ["Tile_x0_y0_LOD0", "Tile_x0_y0_LOD1"]


def test_gltf_and_usd_share_one_decimation(island, tmp_path, monkeypatch):
    pytest.importorskip("pxr")
    from exporters.mesh import lod
    from islandkit.formats import ExportOptions, export_many

    calls = []
    build = lod._tile_lods
    monkeypatch.setattr(lod, "_tile_lods", lambda *a: calls.append(1) or build(*a))
    export_many(island, ["gltf", "usd"], tmp_path, "isl", ExportOptions(**OPTS))
    assert len(calls) == 1
