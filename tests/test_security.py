"""Files carry no trace of the machine that made them, and names cannot escape the output folder."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest

import exporters
import islandkit
from islandkit import config as config_module


def test_exported_files_hold_no_absolute_paths(small_island, tmp_path):
    out = tmp_path / "deep" / "folder"
    exporters.export(small_island, "all", out, "isle", texture_size=64, heightmap_size=33, sea=True,
                     preview_size=128, scatter_max=500)
    exporters.export(small_island, "gltf", out, "sep", texture_size=64, gltf_separate=True)
    machine = [str(tmp_path), str(Path.home()), str(Path.cwd())]
    texts = {p: p.read_bytes() for p in out.rglob("*") if p.suffix in (".json", ".geojson", ".usda", ".gltf")}
    glb = (out / "isle.glb").read_bytes()
    (json_len,) = struct.unpack_from("<I", glb, 12)
    texts[out / "isle.glb"] = glb[20 : 20 + json_len]
    # regions, geojson, rivers, scatter, three USD text layers, .gltf, the glb JSON chunk, masks and layers sidecars
    assert len(texts) == 11
    for path, data in texts.items():
        text = data.decode("utf-8")
        for place in machine:
            assert place not in text, f"{path.name} mentions {place}"
    gltf = json.loads((out / "sep.gltf").read_text())
    for uri in [b["uri"] for b in gltf["buffers"]] + [i["uri"] for i in gltf["images"]]:
        assert "/" not in uri and ":" not in uri


def test_config_parsing_is_data_only():
    source = Path(config_module.__file__).read_text()
    for forbidden in ("eval(", "exec(", "pickle", "__import__", "yaml.load"):
        assert forbidden not in source


@pytest.mark.parametrize("name", ["../escape", "/abs", "sub/dir", "..", ".", ".hidden", "a\\b", "x\0y", "", " pad"])
def test_names_cannot_point_outside_the_output_folder(small_island, tmp_path, name):
    out = tmp_path / "out"
    with pytest.raises(exporters.ExportOptionError):
        exporters.export(small_island, "json", out, name)
    assert not out.exists() and sorted(tmp_path.iterdir()) == []
