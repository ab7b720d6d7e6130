"""islandkit export: what it writes, what it refuses, and that a failure leaves nothing half-written."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

import exporters
from islandkit.cli import main

SMALL = ["--seed", "7", "--cells", "300", "--lloyd", "3", "--texture-size", "64", "--heightmap-size", "33"]


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_export_writes_the_named_files_and_prints_them(tmp_path, capsys):
    out = tmp_path / "new" / "folder"  # created on demand
    assert main(["export", "--format", "json", "--format", "png", "--out", str(out), *SMALL]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in printed) == sorted(
        ["island_7.regions.json", "island_7.png", "island_7.height.png",
         *[f"island_7.masks{k}.png" for k in range(6)],  # 22 biomes in the default island's table
         "island_7.water.png", "island_7.normal.png"]
    )
    assert all(Path(p).is_file() for p in printed)
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "no staging folder is left behind"


def test_export_name_option(tmp_path, capsys):
    assert main(["export", "-f", "json", "--out", str(tmp_path), "--name", "reef", *SMALL]) == 0
    assert (tmp_path / "reef.regions.json").is_file()


def test_available_formats_and_all():
    formats = exporters.available_formats()
    for fmt in ("png", "json", "geojson", "gltf", "usd", "usdz"):
        assert fmt in formats
    assert exporters.resolve_formats(["all", "png"]) == formats


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--format", "fbx"], "unknown format 'fbx'; available: png, preview, json"),
        (["--format", "png", "--texture-size", "0"], "texture_size = 0"),
        (["--format", "png", "--texture-size", "-5"], "texture_size = -5"),
        (["--format", "png", "--heightmap-size", "1000"], "heightmap_size = 1000: must be 2^k + 1"),
        (["--format", "png", "--heightmap-size", "5000"], "heightmap_size = 5000"),
        (["--format", "gltf", "--height-scale", "0"], "height_scale = 0"),
        (["--format", "gltf", "--height-scale", "nan"], "height_scale = nan"),
        (["--format", "gltf", "--mesh-style", "blobby"], "mesh_style = 'blobby'"),
        (["--format", "usd", "--up-axis", "X"], "up_axis = 'X'"),
        (["--format", "png", "--name", "a/b"], "name 'a/b'"),
        (["--format", "png", "--name", ".."], "name '..'"),
        (["--format", "png", "--name", ""], "name ''"),
        (["--format", "png", "--name", "a\0b"], "name 'a\\x00b'"),
    ],
)
def test_bad_export_arguments_exit_2_and_write_nothing(tmp_path, extra, needle, capsys):
    out = tmp_path / "out"
    argv = ["export", *extra, "--out", str(out), "--seed", "7", "--cells", "300", "--lloyd", "3"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_output_path_that_is_a_file_exits_2(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me")
    assert main(["export", "-f", "json", "--out", str(target), *SMALL]) == 2
    assert "is a file" in capsys.readouterr().err
    assert target.read_text() == "keep me"


def test_output_folder_below_a_file_exits_2_before_any_work(tmp_path, capsys, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    import islandkit.pipeline

    def no_work(*args, **kwargs):
        raise AssertionError("the island was generated before the output folder was checked")

    monkeypatch.setattr(islandkit.pipeline, "generate", no_work)
    assert main(["export", "-f", "json", "--out", str(blocker / "sub" / "deeper"), *SMALL]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a file, so no folder can be made below it" in err and "Traceback" not in err


def test_output_folder_that_cannot_be_made_exits_1(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who may write anywhere (root): the folder cannot be made unwritable")
        assert main(["export", "-f", "json", "--out", str(locked / "sub"), *SMALL]) == 1
    finally:
        locked.chmod(0o700)
    err = capsys.readouterr().err
    assert "cannot write to output folder" in err and "Traceback" not in err


def test_a_writer_failing_half_way_leaves_nothing_and_keeps_the_old_file(tmp_path, small_island):
    exporters.export(small_island, "json", tmp_path, "isle")
    old = (tmp_path / "isle.regions.json").read_bytes()

    def broken_writer(island, folder, name, options):
        (folder / f"{name}.regions.json").write_text('{"truncated": ')
        raise OSError(28, "No space left on device")

    exporters.register_format(exporters.Format("broken", (".regions.json",), "always fails", broken_writer))
    try:
        with pytest.raises(exporters.ExportError, match="No space left"):
            exporters.export_many(small_island, ["json", "broken"], tmp_path, "isle")
    finally:
        exporters.unregister_format("broken")
    assert (tmp_path / "isle.regions.json").read_bytes() == old
    assert listing(tmp_path) == ["isle.regions.json"]
