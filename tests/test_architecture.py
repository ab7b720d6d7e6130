"""The architecture: one-way layering, formats as entry-point plug-ins, a stage and its attributes declared once."""
from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import exporters
import islandkit
from islandkit import pipeline
from islandkit.attributes import Attribute, markdown_table
from islandkit import stages
from islandkit.settings import ConfigError, Settings, setting
from islandkit.stage import Stage

REPO = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    """``exporters/mesh/terrain.py`` -> ``exporters.mesh.terrain``; a package's ``__init__.py`` -> the package."""
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _from_base(path: Path, node: ast.ImportFrom) -> str:
    """The absolute module of ``from X import ...`` in ``path``: ``from .a``, ``from ..b`` resolved
    against the file's package (``level`` 1 is the package itself, 2 its parent, ...)."""
    if not node.level:
        return node.module or ""
    package = list(path.relative_to(REPO).parent.parts)
    package = package[: len(package) - (node.level - 1)]
    return ".".join([*package, node.module] if node.module else package)


def _imports(path: Path) -> set[str]:
    """Every module a file imports (absolute names; relative ones resolved against its package)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _from_base(path, node)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def test_islandkit_never_imports_exporters():
    offenders = {p.name: sorted(m for m in _imports(p) if m == "exporters" or m.startswith("exporters."))
                 for p in (REPO / "islandkit").glob("*.py")}
    assert {k: v for k, v in offenders.items() if v} == {}
    # And textually, so no importlib trick slips through.
    for p in (REPO / "islandkit").glob("*.py"):
        text = p.read_text(encoding="utf-8")
        assert "import exporters" not in text and "from exporters" not in text, p.name


def test_a_format_module_never_imports_another_format_module():
    format_modules = {ep.value.partition(":")[0] for ep in _own_entry_points()}
    # The registry says which modules are formats: every built-in format's is among them.
    assert {exporters.get_format(ep.name).write.__module__ for ep in _own_entry_points()} <= format_modules
    for module in format_modules:
        path = REPO / (module.replace(".", "/") + ".py")
        others = {m for m in _imports(path) if m in format_modules and m != module}
        assert others == set(), f"{module} imports {others}"


def _own_entry_points():
    from importlib.metadata import entry_points

    return [ep for ep in entry_points(group="islandkit.formats") if ep.value.startswith("exporters.")]


def test_every_declared_format_is_registered_through_an_entry_point():
    names = [ep.name for ep in _own_entry_points()]
    assert names and set(names) <= set(exporters.available_formats())
    for name in names:
        fmt = exporters.get_format(name)
        assert fmt.name == name and fmt.suffixes and callable(fmt.write)


# -- a third-party format ------------------------------------------------------------------------------

PLUGIN = '''
"""A tiny islandkit format plug-in: NAME.sites.txt, one cell site per line."""
from dataclasses import dataclass
from pathlib import Path

from islandkit.formats import Format
from islandkit.options import OptionSpec, option


@dataclass(frozen=True)
class TxtOptions(OptionSpec):
    txt_decimals: int = option(2, "decimals of the site coordinates", low=0, high=9, metavar="N")


def write(island, folder, name, options):
    path = Path(folder) / f"{name}.sites.txt"
    d = options.txt_decimals
    path.write_text("".join(f"{x:.{d}f} {y:.{d}f}\\n" for x, y in island.sites.tolist()))
    return [path]


FORMAT = Format("sitestxt", (".sites.txt",), "cell sites as text, one per line", write, options=(TxtOptions,))
'''


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory) -> Path:
    """A distribution on disk (module + dist-info with an entry point), as pip would have installed it."""
    root = tmp_path_factory.mktemp("plugin")
    (root / "islandkit_sitestxt.py").write_text(PLUGIN)
    info = root / "islandkit_sitestxt-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: islandkit-sitestxt\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[islandkit.formats]\nsitestxt = islandkit_sitestxt:FORMAT\n")
    return root


def _cli(args, plugin_path, cwd) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin_path), str(REPO)])}
    return subprocess.run([sys.executable, "-m", "islandkit", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=120)


def test_a_plugin_format_is_listed_exported_and_gets_its_own_flags(plugin_path, tmp_path):
    listing = _cli(["formats"], plugin_path, tmp_path)
    assert listing.returncode == 0, listing.stderr
    assert "sitestxt: cell sites as text" in listing.stdout and "--txt-decimals" in listing.stdout
    assert "--txt-decimals N" in _cli(["export", "--help"], plugin_path, tmp_path).stdout

    run = _cli(["export", "--format", "sitestxt", "--format", "json", "--txt-decimals", "4", "--cells", "64",
                "--lloyd", "1", "--out", "out", "--name", "isle", "--quiet"], plugin_path, tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["out/isle.sites.txt", "out/isle.regions.json"]
    lines = (tmp_path / "out" / "isle.sites.txt").read_text().splitlines()
    assert len(lines) == 64 and all(len(v.split(".")[1]) == 4 for v in lines[0].split())
    # Its options are validated like the built-in ones: one line, exit 2, nothing written.
    bad = _cli(["export", "--format", "sitestxt", "--txt-decimals", "12", "--cells", "64", "--out", "bad"],
               plugin_path, tmp_path)
    assert bad.returncode == 2 and bad.stderr.strip() == \
        "islandkit: error: txt_decimals = 12: must be an integer from 0 to 9", bad.stderr
    assert not (tmp_path / "bad").exists()


def test_a_plugin_whose_module_does_not_import_says_so_and_the_rest_work(plugin_path, tmp_path):
    broken = tmp_path / "broken"
    (broken / "islandkit_broken-1.0.dist-info").mkdir(parents=True)
    (broken / "islandkit_broken-1.0.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: islandkit-broken\nVersion: 1.0\n")
    (broken / "islandkit_broken-1.0.dist-info" / "entry_points.txt").write_text(
        "[islandkit.formats]\nbroken = islandkit_missing_module:FORMAT\n")
    run = _cli(["export", "--format", "broken", "--cells", "64", "--out", "o"], broken, tmp_path)
    assert run.returncode == 1 and "format 'broken' was skipped: it cannot be loaded" in run.stderr
    assert "Traceback" not in run.stderr and run.stderr.count("format 'broken' skipped") == 1
    ok = _cli(["export", "--format", "json", "--cells", "64", "--lloyd", "1", "--out", "o", "-q"], broken, tmp_path)
    assert ok.returncode == 0 and ok.stdout.strip().endswith("island_1.regions.json")


# -- a new stage is one module and one entry -------------------------------------------------------------


@dataclass(frozen=True)
class GlowConfig(Settings):
    group = "glow"
    error = ConfigError

    strength: float = setting(1.0, "how brightly the land glows", low=0.0, high=10.0, unit="lm")


def glow(sites: np.ndarray, size: float, is_land: np.ndarray, settings: GlowConfig, rng) -> np.ndarray:
    """Distance from the canvas centre, on land, times the strength, plus a little noise."""
    d = np.hypot(*(sites - size / 2).T) / size
    return np.where(is_land, settings.strength * d + rng.uniform(0, 1e-3, len(sites)), 0.0)


GLOW = Attribute("glow", "float", "a test attribute", unit="lm", minimum=0.0, maximum=20.0, decimals=4)
GLOW_STAGE = Stage("glow", glow, reads=("sites", "canvas_size", "is_land"), writes=(GLOW,), group="glow",
                   settings=GlowConfig, random=True)


@pytest.fixture
def with_glow(monkeypatch):
    monkeypatch.setattr(stages, "STAGES", (*stages.STAGES, GLOW_STAGE))


def test_a_new_stage_needs_no_edit_anywhere_else(with_glow, tmp_path):
    config = islandkit.IslandConfig.from_dict({"seed": 3, "sites": {"cells": 300, "lloyd_iterations": 3},
                                                "glow": {"strength": 2.0}})
    assert config.glow.strength == 2.0 and config.replace(strength=3.0).glow.strength == 3.0
    with pytest.raises(ConfigError, match=r"glow.strength = 11: must be a finite number in \[0, 10\]"):
        config.replace(strength=11)
    from islandkit.cli import _config_from_args, build_parser

    args = build_parser().parse_args(["export", "-f", "json", "--strength", "4.5", "--cells", "300"])
    assert _config_from_args(args).glow.strength == 4.5  # its flag, named after the setting
    island = islandkit.generate(config)
    assert island.glow.shape == (300,) and island.cell_data.spec("glow").unit == "lm"
    assert "glow" in island.stage_seconds
    paths = exporters.export(island, "all", tmp_path, "g", texture_size=64, heightmap_size=33, preview_size=128,
                             scatter_max=500)
    regions = json.loads((tmp_path / "g.regions.json").read_text())
    assert [r["glow"] for r in regions["regions"]] == np.round(island.glow, 4).tolist()
    features = json.loads((tmp_path / "g.geojson").read_text())["features"]
    assert features[5]["properties"]["glow"] == regions["regions"][5]["glow"]
    from exporters.regions import schema
    import jsonschema

    assert "glow" in schema()["$defs"]["region"]["required"]
    jsonschema.Draft202012Validator(schema()).validate(regions)
    glb = (tmp_path / "g.glb").read_bytes()
    json_len = int.from_bytes(glb[12:16], "little")
    extras = json.loads(glb[20 : 20 + json_len])["asset"]["extras"]
    assert {"name": "glow", "kind": "float", "description": "a test attribute", "unit": "lm"} in extras["cell_attributes"]
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(tmp_path / "g.usda"))
    primvar = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Island/Geom/Terrain")).GetPrimvar("glow")
    assert primvar and primvar.GetInterpolation() == "uniform"
    # Every file is one a format declares, and every format wrote one (the registry, not a count).
    from islandkit.formats import loadable_formats

    written = {p.relative_to(tmp_path).as_posix()[1:] for p in paths}  # "g.png" -> ".png"
    assert written <= {s for fmt in loadable_formats() for s in fmt.suffixes}
    assert all(written & set(fmt.suffixes) for fmt in loadable_formats())
    assert ".water.png" in written  # hydrology is on


@pytest.fixture(scope="module")
def glow_free():
    return islandkit.generate(seed=5, cells=200, lloyd=2)


def test_a_new_random_stage_reshuffles_no_other_stage(glow_free, with_glow):
    with_it = islandkit.generate(seed=5, cells=200, lloyd=2)
    assert list(with_it.cell_data) == [*glow_free.cell_data, "glow"]
    for name, values in glow_free.cell_data.items():
        np.testing.assert_array_equal(with_it.cell_data[name], values)
    np.testing.assert_array_equal(with_it.sites, glow_free.sites)


# -- generated contracts stay in sync ------------------------------------------------------------------


@pytest.mark.parametrize("module", ["regions", "geojson", "rivers"])
def test_shipped_schemas_are_the_generated_ones(module):
    mod = getattr(__import__(f"exporters.{module}"), module)
    shipped = json.loads(mod.SCHEMA_PATH.read_text(encoding="utf-8"))
    assert shipped == mod.schema(), "stale: run python -m islandkit.dev regenerate"


def test_the_attribute_reference_is_the_declared_table():
    """docs/reference/attributes.md holds the declared attribute table in its generated block, and
    the site's navigation publishes that page."""
    page = (REPO / "docs" / "reference" / "attributes.md").read_text(encoding="utf-8")
    table = markdown_table(pipeline.declared_attributes("cell"))
    assert f"<!-- generated: attributes -->\n{table}\n<!-- end generated -->" in page, \
        "stale: run python -m islandkit.dev regenerate"
    assert "reference/attributes.md" in (REPO / "mkdocs.yml").read_text(encoding="utf-8")


def test_generated_doc_blocks_are_current():
    from islandkit.dev import _markdown_files, regenerate_blocks

    for path in _markdown_files(REPO):  # this checkout's docs, wherever islandkit is installed from
        text = path.read_text(encoding="utf-8")
        assert regenerate_blocks(text) == text, f"{path.name} is stale: run python -m islandkit.dev regenerate"


def test_regenerate_check_names_what_is_stale(tmp_path):
    from islandkit.dev import regenerate_blocks

    stale = "intro\n<!-- generated: stages -->\nold table\n<!-- end generated -->\nmore\n"
    fresh = regenerate_blocks(stale)
    assert fresh.startswith("intro\n<!-- generated: stages -->\n| stage |") and fresh.endswith("<!-- end generated -->\nmore\n")
    assert regenerate_blocks(fresh) == fresh
    with pytest.raises(ValueError, match="unknown generated block 'nope'"):
        regenerate_blocks("<!-- generated: nope -->\n<!-- end generated -->")


def test_streams_are_named_and_the_seed_stages_keep_theirs():
    from islandkit.stage import stream_key

    keys = {s.name: stream_key(s) for s in pipeline.STAGES if s.random}
    assert {k: v for k, v in keys.items() if v < 3} == {"sites": 0, "land": 1, "freshwater": 2}
    assert keys["relief"] == stream_key(pipeline.STAGES[[s.name for s in pipeline.STAGES].index("relief")]) >= 1 << 32
    assert stream_key(GLOW_STAGE) >= 1 << 32 and stream_key(GLOW_STAGE) == stream_key(GLOW_STAGE)


# -- the import graph ---------------------------------------------------------------------------------


def _module_graph() -> dict[str, set[str]]:
    """Every islandkit and exporters module -> the modules of those packages it imports, at the top
    or inside a function (a lazy import is still a dependency)."""
    modules = {}
    for package in ("islandkit", "exporters"):
        for path in sorted((REPO / package).rglob("*.py")):  # subpackages too (exporters.mesh.terrain)
            modules[_module_name(path)] = path
    def owner(dotted: str) -> str | None:  # the longest module prefix of "pkg.mod.name"
        parts = dotted.split(".")
        return next((".".join(parts[:k]) for k in range(len(parts), 0, -1) if ".".join(parts[:k]) in modules), None)

    graph = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets.update(owner(alias.name) for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = _from_base(path, node)
                # "from pkg import mod" imports the module; "from pkg import name" the package.
                targets.update(owner(f"{base}.{alias.name}") if f"{base}.{alias.name}" in modules else owner(base)
                               for alias in node.names)
        targets.discard(None)
        targets.discard(name)
        graph[name] = targets
    return graph


def test_the_import_graph_has_no_circles():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = _module_graph()
    names = sorted(graph)
    index = {n: i for i, n in enumerate(names)}
    rows = [index[a] for a in names for b in graph[a]]
    cols = [index[b] for a in names for b in graph[a]]
    matrix = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(names), len(names)))
    _, label = connected_components(matrix, directed=True, connection="strong")
    circles = [sorted(n for n in names if label[index[n]] == k) for k in set(label.tolist())]
    assert [c for c in circles if len(c) > 1] == []


def test_the_import_graph_covers_subpackages_and_resolves_their_relative_imports():
    graph = _module_graph()
    assert {"exporters.mesh", "exporters.mesh.terrain", "exporters.mesh.shared", "exporters.mesh.collision"} <= set(graph)
    # "from ..heights import ..." in exporters/mesh/terrain.py is exporters.heights, not exporters.mesh.heights.
    assert {"exporters.heights", "exporters.mesh.walls"} <= graph["exporters.mesh.terrain"]
    assert "exporters.mesh.terrain" in graph["exporters.gltf"]


def test_the_old_mesh_module_paths_still_import():
    import exporters.collision
    import exporters.mesh
    import exporters.mesh.collision
    import exporters.mesh.shared
    import exporters.mesh.terrain
    import exporters.mesh.water
    import exporters.sharedmesh
    import exporters.watermesh

    assert exporters.sharedmesh.build_shared_mesh is exporters.mesh.shared.build_shared_mesh
    assert exporters.watermesh.build_water is exporters.mesh.water.build_water
    assert exporters.collision.build_collision is exporters.mesh.collision.build_collision
    assert exporters.mesh.build_mesh is exporters.mesh.terrain.build_mesh
    for name in exporters.mesh.__all__:
        assert getattr(exporters.mesh, name) is not None


def test_islandkit_modules_below_the_package_never_import_the_package_itself():
    # The package's __init__ sits above every module (it imports the registry and the pipeline), so
    # a module that imports it would be an import back up.
    offenders = {name for name, targets in _module_graph().items()
                 if name.startswith("islandkit.") and "islandkit" in targets}
    assert offenders == set()


# -- stages say what they refine ----------------------------------------------------------------------


def test_a_stage_that_writes_an_earlier_name_must_declare_it_as_an_update():
    from islandkit.stage import check_stage_list

    first = Stage("first", lambda size: size, reads=("canvas_size",), writes=(GLOW,))
    again = Stage("again", lambda glow: glow, reads=("glow",), writes=(GLOW,))
    with pytest.raises(TypeError, match="stage 'again' writes 'glow' again .* without declaring it in updates"):
        check_stage_list((first, again))
    check_stage_list((first, Stage("again", lambda glow: glow, reads=("glow",), writes=(GLOW,), updates=("glow",))))
    with pytest.raises(TypeError, match="stage 'early' reads 'glow', which no earlier stage writes"):
        check_stage_list((Stage("early", lambda glow: glow, reads=("glow",), writes=("x",)), first))
    with pytest.raises(TypeError, match="updates 'glow', which no earlier stage writes"):
        check_stage_list((Stage("new", lambda s: s, reads=("canvas_size",), writes=(GLOW,), updates=("glow",)),))


def test_islandkit_stages_prints_the_pipeline_with_its_updates(capsys):
    from islandkit.cli import main

    assert main(["stages"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == list(pipeline.STAGE_NAMES)
    assert "relief: sites, is_land, elevation -> ~elevation [relief]" in lines


def test_the_built_in_format_order_is_the_one_each_format_declares():
    own = {ep.name: ep.load() for ep in _own_entry_points()}
    listed = [name for name in exporters.available_formats() if name in own]
    assert listed == sorted(own, key=lambda name: (own[name].order, name))
    assert len({fmt.order for fmt in own.values()}) == len(own)  # no ties among islandkit's own
