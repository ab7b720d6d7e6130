"""Work shared between the formats of one export: each product built once, and kept only while a
format still to run reads it (``Format.uses``), so big exports give the mesh's memory back."""
from __future__ import annotations

import gc
import importlib.util
import weakref

import numpy as np
import pytest

import exporters
from exporters import ExportOptions
from islandkit import formats
from islandkit.formats import Format, memoized, release


class Product:
    """A stand-in for a shared product (weakly referenceable, so a test sees when it is freed)."""


@pytest.fixture
def recorder():
    """Formats registered for one test: each writes nothing and records, when it runs, which
    products are alive and how often each was built."""
    built: dict[str, int] = {}
    alive: dict[str, weakref.ref] = {}
    seen: list[tuple[str, dict[str, bool]]] = []
    names: list[str] = []

    def make(name: str, reads: tuple[str, ...], uses, done_with: tuple[str, ...] = ()):
        def write(island, folder, stem, options):
            seen.append((name, {k: ref() is not None for k, ref in alive.items()}))
            for product in reads:
                def compute(product=product):
                    built[product] = built.get(product, 0) + 1
                    obj = Product()
                    alive[product] = weakref.ref(obj)
                    return obj
                memoized(island, (product, "spec"), compute)
            for product in done_with:
                release(product)
            gc.collect()
            seen.append((name + " after release", {k: ref() is not None for k, ref in alive.items()}))
            return []

        formats.register_format(Format(name, (f".{name}",), "test format", write, uses=uses))
        names.append(name)

    yield make, built, seen
    for name in names:
        formats.unregister_format(name)


def _state(seen, label):
    return dict(seen)[label]


def test_a_product_lives_while_a_later_format_reads_it_and_is_dropped_after_the_last(recorder, small_island, tmp_path):
    make, built, seen = recorder
    make("t_first", ("big", "small"), uses=("big", "small"))
    make("t_second", ("big",), uses=("big",))
    make("t_third", (), uses=())
    exporters.export_many(small_island, ["t_first", "t_second", "t_third"], tmp_path, "x")
    assert built == {"big": 1, "small": 1}, "each product is built once"
    # "small" is read by no format after t_first: dropped as soon as t_first is done.
    assert _state(seen, "t_second") == {"big": True, "small": False}
    assert _state(seen, "t_third") == {"big": False, "small": False}


def test_a_format_that_does_not_say_what_it_reads_keeps_every_product_until_it_has_run(recorder, small_island,
                                                                                       tmp_path):
    make, built, seen = recorder
    make("t_first", ("big",), uses=("big",))
    make("t_unknown", (), uses=None)
    make("t_last", (), uses=())
    exporters.export_many(small_island, ["t_first", "t_unknown", "t_last"], tmp_path, "x")
    assert _state(seen, "t_unknown") == {"big": True}
    assert _state(seen, "t_last") == {"big": False}


def test_release_drops_a_product_mid_format_unless_a_later_format_reads_it(recorder, small_island, tmp_path):
    make, built, seen = recorder
    make("t_done_early", ("mesh", "arrays"), uses=("mesh", "arrays"), done_with=("mesh",))
    make("t_reads_arrays", ("arrays",), uses=("arrays",))
    exporters.export_many(small_island, ["t_done_early", "t_reads_arrays"], tmp_path, "x")
    assert _state(seen, "t_done_early after release") == {"mesh": False, "arrays": True}
    assert built == {"mesh": 1, "arrays": 1}

    seen.clear(), built.clear()
    make("t_reads_mesh", ("mesh",), uses=("mesh",))
    exporters.export_many(small_island, ["t_done_early", "t_reads_mesh"], tmp_path, "y")
    assert _state(seen, "t_done_early after release") == {"mesh": True, "arrays": True}
    assert built == {"mesh": 1, "arrays": 1}, "the later format reuses the mesh it was kept for"


def test_uses_may_depend_on_the_options(recorder, small_island, tmp_path):
    make, built, seen = recorder
    make("t_first", ("mesh",), uses=("mesh",))
    make("t_maybe", (), uses=lambda options: ("mesh",) if options.sea else ())
    make("t_end", (), uses=())
    exporters.export_many(small_island, ["t_first", "t_maybe", "t_end"], tmp_path, "a", ExportOptions(sea=True))
    assert _state(seen, "t_maybe") == {"mesh": True}
    seen.clear()
    exporters.export_many(small_island, ["t_first", "t_maybe", "t_end"], tmp_path, "b", ExportOptions(sea=False))
    assert _state(seen, "t_maybe") == {"mesh": False}


def test_outside_an_export_release_and_memoized_keep_nothing_and_drop_nothing(small_island):
    calls = []
    for _ in range(2):
        memoized(small_island, ("p",), lambda: calls.append(1))
    release("p")
    assert len(calls) == 2


# -- the USD formats ---------------------------------------------------------------------------------

needs_pxr = pytest.mark.skipif(importlib.util.find_spec("pxr") is None,
                               reason="usd-core is not installed (pip install usd-core)")


def _watch_products(monkeypatch):
    """Record every IslandMesh and USD terrain built in this test, weakly."""
    from exporters import _usdgeometry
    from exporters.mesh import terrain as mesh_module

    made = {"mesh": [], "terrain": []}
    build_mesh, build_geometry = mesh_module._build_mesh, _usdgeometry._build_geometry

    def counted_mesh(*args):
        result = build_mesh(*args)
        made["mesh"].append(weakref.ref(result))
        return result

    def counted_geometry(*args):
        result = build_geometry(*args)
        made["terrain"].append(weakref.ref(result))
        return result

    monkeypatch.setattr(mesh_module, "_build_mesh", counted_mesh)
    monkeypatch.setattr(_usdgeometry, "_build_geometry", counted_geometry)
    return made


@needs_pxr
def test_usd_then_usdz_build_the_mesh_and_the_usd_terrain_once_and_free_the_mesh_before_writing(
        monkeypatch, small_island, tmp_path):
    made = _watch_products(monkeypatch)
    mesh_alive_while_writing = []
    from exporters import _usdlayers

    original = _usdlayers.author_geometry

    def spying(stage, *args):
        gc.collect()
        mesh_alive_while_writing.append([ref() is not None for ref in made["mesh"]])
        return original(stage, *args)

    monkeypatch.setattr(_usdlayers, "author_geometry", spying)
    exporters.export_many(small_island, ["usd", "usdz"], tmp_path, "isle", ExportOptions(texture_size=64, sea=True))
    assert len(made["mesh"]) == 1 and len(made["terrain"]) == 1, "usdz reuses the usd format's terrain"
    # The layers are authored from the terrain's Vt arrays: the mesh is gone by then (usd and usdz).
    assert mesh_alive_while_writing == [[False], [False]]
    gc.collect()
    assert made["terrain"][0]() is None, "nothing outlives the export"


@needs_pxr
def test_the_mesh_stays_for_a_later_format_that_reads_it(monkeypatch, small_island, tmp_path):
    made = _watch_products(monkeypatch)
    # usd Z up, then usdz: always Y up, so a terrain of its own, from the mesh the usd format kept.
    exporters.export_many(small_island, ["usd", "usdz"], tmp_path, "isle", ExportOptions(texture_size=64, up_axis="Z"))
    assert len(made["mesh"]) == 1 and len(made["terrain"]) == 2


@needs_pxr
def test_usd_layers_exported_one_by_one_still_validate(small_island, tmp_path):
    from helpers import assert_usd_valid

    paths = exporters.export_many(small_island, ["usd", "usdz"], tmp_path, "isle",
                                  ExportOptions(texture_size=64, collision=True, tiles=2))
    for path in paths:
        if path.suffix in (".usda", ".usdc", ".usdz"):
            assert_usd_valid(path)
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(tmp_path / "isle.usda"))
    tiles = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh) and "/Tiles/" in str(p.GetPath())]
    assert len(tiles) == 4 and stage.GetPrimAtPath("/Island/Geom/Collision").IsValid()
    faces = sum(len(UsdGeom.Mesh(p).GetFaceVertexCountsAttr().Get()) for p in tiles)
    ids = np.concatenate([np.array(UsdGeom.PrimvarsAPI(p).GetPrimvar("cellId").Get()) for p in tiles])
    assert len(ids) == faces and set(ids.tolist()) == set(range(-1, small_island.n_cells))


# -- the JSON formats ---------------------------------------------------------------------------------


def test_json_and_geojson_format_each_cell_once_and_keep_nothing_for_formats_that_do_not_read_it(
        monkeypatch, small_island, tmp_path):
    from exporters import celltext

    calls = []
    original = celltext.record_columns

    def counted(island, rounded, lo, hi, closed):
        calls.append((lo, hi))
        return original(island, rounded, lo, hi, closed)

    from exporters import geojson, regions

    monkeypatch.setattr(celltext, "record_columns", counted)
    for module in (regions, geojson):  # several chunks
        monkeypatch.setattr(module, "CHUNK_CELLS", 128)
    kept = []
    # A format after them that does not say what it reads (uses=None) must not keep the texts alive.
    formats.register_format(Format("t_after", (".t",), "test", lambda *a: kept.append(
        sorted({key[1][0] for key in formats._scope.get()})) or [], uses=None))
    try:
        exporters.export_many(small_island, ["json", "geojson", "t_after"], tmp_path, "a")
        chunks = -(-small_island.n_cells // 128)
        assert len(calls) == chunks, "the GeoJSON reuses the region list's texts"
        assert kept == [[]], "nothing of theirs outlives the last format that names it"
        calls.clear()
        exporters.export_many(small_island, ["geojson"], tmp_path, "b")
        assert len(calls) == chunks
    finally:
        formats.unregister_format("t_after")
    # And the files are what each format writes alone.
    for suffix in (".regions.json", ".geojson"):
        alone = tmp_path / "alone"
        exporters.export_many(small_island, ["json" if suffix == ".regions.json" else "geojson"], alone, "a")
        assert (alone / f"a{suffix}").read_bytes() == (tmp_path / f"a{suffix}").read_bytes()
