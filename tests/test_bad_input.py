"""The bad-input contract, as one table: every entry point refuses bad input with one line naming
what was wrong and what is allowed, exit code 2 (usage/config) or 1 (runtime), no traceback, and
nothing left in the output folder."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import exporters
import islandkit
from islandkit.cli import main

REPO = Path(__file__).resolve().parents[1]

# option -> the values it must refuse, and the text the message must contain
NUMERIC_OPTIONS = {
    "--seed": (["-1", "nan", "inf", "1e300", "abc", str(2**64)], "seed"),
    "--cells": (["0", "-1", "nan", "inf", "1e300", "abc", "15"], "cells"),
    "--lloyd": (["-1", "nan", "inf", "1e300", "abc", "1001"], "lloyd"),
    "--canvas-size": (["0", "-1", "nan", "inf", "1e300", "abc"], "size"),
    "--threshold": (["nan", "inf", "-inf", "1e300", "abc"], "threshold"),
    "--texture-size": (["0", "-1", "nan", "inf", "1e300", "abc", "100000"], "texture"),
    "--heightmap-size": (["0", "-1", "nan", "inf", "1e300", "abc", "1024"], "heightmap"),
    "--height-scale": (["0", "-1", "nan", "inf", "1e300", "abc"], "height"),
    "--depth-scale": (["0", "-1", "nan", "inf", "1e300", "abc"], "depth"),
    "--meters-per-unit": (["0", "-1", "nan", "inf", "1e300", "abc"], "meters"),
}
SET_FIELDS = {
    "noise_scale": ["0", "-1", "nan", "inf", "1e300", '"abc"'],
    "octaves": ["0", "-1", "nan", "inf", "1e300", '"abc"', "17"],
    "persistence": ["-1", "nan", "inf", "1e300", '"abc"', "1.5"],
    "lacunarity": ["0", "-1", "nan", "inf", "1e300", '"abc"'],
    "noise_amplitude": ["-1", "nan", "inf", "1e300", '"abc"'],
    "falloff": ["0", "-1", "nan", "inf", "1e300", '"abc"'],
    "target_elevation": ["-1", "nan", "inf", "1e300", '"abc"', "2"],
    "tolerance": ["-1", "nan", "inf", "1e300", '"abc"', "2"],
    "fraction": ["-1", "nan", "inf", "1e300", '"abc"', "2"],
}
ROWS = (
    [([opt, value], needle) for opt, (values, needle) in NUMERIC_OPTIONS.items() for value in values]
    + [(["--set", f"{field}={value}"], field) for field, values in SET_FIELDS.items() for value in values]
    + [
        (["--format", "fbx"], "unknown format 'fbx'"),
        (["--mesh-style", "blobby"], "mesh_style"),
        (["--up-axis", "X"], "up_axis"),
        (["--usd-layout", "flat"], "usd_layout"),
        (["--name", "a/b"], "name 'a/b'"),
        (["--name", ".."], "name '..'"),
        (["--name", "a\0b"], "name"),
        (["--name", ""], "name ''"),
        (["--set", "colour=1"], "unknown setting 'colour'"),
        (["--cells", "1000000000"], "memory"),
    ]
)


def _ids(rows):
    return [" ".join(args).replace("\0", "NUL") for args, _ in rows]


@pytest.mark.parametrize("args, needle", ROWS, ids=_ids(ROWS))
def test_cli_refuses_bad_input(args, needle, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["export", "--format", "png", "--cells", "200", "--lloyd", "1", "--out", str(out)]
    if "--format" in args:
        argv.remove("--format"), argv.remove("png")
    start = time.monotonic()
    code = main([*argv, *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert time.monotonic() - start < 5, "refused before any work"
    assert err.startswith("islandkit: error:") and err.count("\n") == 1, err
    assert "Traceback" not in err and needle in err
    assert not out.exists(), "nothing written"


def test_a_billion_cells_is_refused_with_a_memory_estimate(capsys):
    assert main(["generate", "--cells", "1000000000"]) == 2
    err = capsys.readouterr().err
    assert "GB of memory" in err and "5000000" in err


TOML_FILES = [
    ("unknown_key.toml", b"colour = 3\n", "unknown key 'colour'"),
    ("unknown_nested.toml", b"[land]\nthreshhold = 0.3\n", "unknown key land.'threshhold'"),
    ("mistyped.toml", b'[sites]\ncells = "5000"\n', "sites.cells = '5000'"),
    ("mistyped_section.toml", b"land = 0.3\n", "[land] must be a table"),
    ("binary.toml", bytes(range(256)) * 4, "not UTF-8"),
    ("latin1.toml", "seed = 1 # caf\xe9\n".encode("latin-1"), "not UTF-8"),
    ("truncated.toml", b"[sites]\ncells = 50", None),  # a valid prefix: loads (50 cells)
    ("truncated_table.toml", b"[sit", "not valid TOML"),
    ("huge.toml", b"# " + b"x" * 2_000_000 + b"\n", "larger than 65,536 bytes"),
    ("just_over_64k.toml", b"# " + b"x" * 65_535 + b"\n", "larger than 65,536 bytes"),
    ("deep_array.toml", b"a = " + b"[" * 20_000 + b"]" * 20_000 + b"\n", "nested too deeply"),
    ("deep_inline.toml", b"a = " + b"{b = " * 10_000 + b"1" + b"}" * 10_000 + b"\n", "nested too deeply"),
    ("long_dotted_key.toml", b"a" + b".a" * 30_000 + b" = 1\n", "30001 dotted parts"),
    ("nan.toml", b"[canvas]\nsize = nan\n", "canvas.size = nan"),
]


@pytest.mark.parametrize("name, content, needle", TOML_FILES, ids=[t[0] for t in TOML_FILES])
def test_config_files(name, content, needle, tmp_path, capsys):
    path = tmp_path / name
    path.write_bytes(content)
    out = tmp_path / "out"
    code = main(["export", "-f", "json", "--config", str(path), "--lloyd", "1", "--out", str(out), "-q"])
    err = capsys.readouterr().err
    if needle is None:
        assert code == 0, err
        return
    assert code == 2 and needle in err and str(path) in err and err.count("\n") == 1, err
    assert not out.exists()


def test_empty_config_file_means_the_defaults(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_bytes(b"")
    assert islandkit.IslandConfig.from_toml(path) == islandkit.IslandConfig()


def test_unwritable_output_folder_exits_1_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    # Tests run as root here, for whom permissions do not bite; simulate the refusal instead.
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    out = tmp_path / "out"
    out.mkdir()
    # -q: a slow stage on a busy machine may print its progress line, which is not the point here.
    assert main(["export", "-f", "json", "--cells", "200", "--lloyd", "1", "-q", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "cannot write to output folder" in err and "Permission denied" in err and err.count("\n") == 1
    assert list(out.iterdir()) == []


def test_full_disk_exits_1_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    from exporters import regions

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(regions, "write_streamed", full)
    out = tmp_path / "out"
    assert main(["export", "-f", "png", "-f", "json", "--cells", "200", "--lloyd", "1", "--texture-size", "32",
                 "--heightmap-size", "33", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "Traceback" not in err
    assert list(out.iterdir()) == []


def test_python_api_raises_named_errors(small_island, tmp_path):
    with pytest.raises(islandkit.ConfigError, match="sites.cells = -1"):
        islandkit.generate(cells=-1)
    with pytest.raises(islandkit.ConfigError, match="unknown setting 'cels'"):
        islandkit.generate(cels=10)
    with pytest.raises(exporters.UnknownFormatError, match="available: png"):
        exporters.export(small_island, "fbx", tmp_path)
    with pytest.raises(exporters.ExportOptionError, match="texture_size = 0"):
        exporters.export(small_island, "png", tmp_path, texture_size=0)
    with pytest.raises(exporters.ExportOptionError, match="unknown export option 'size'"):
        exporters.export(small_island, "png", tmp_path, size=3)
    with pytest.raises(exporters.ExportOptionError, match="name '../x'"):
        exporters.export(small_island, "png", tmp_path, "../x")
    assert list(tmp_path.iterdir()) == []


SUBPROCESS_ROWS = [
    (["generate", "--cells", "-5"], 2, "sites.cells = -5"),
    (["export", "--format", "fbx"], 2, "unknown format 'fbx'"),
    (["export", "-f", "png", "--heightmap-size", "1000"], 2, "heightmap_size = 1000"),
    (["generate", "--cells", "1000000000"], 2, "GB of memory"),
    (["generate", "--config", "/nonexistent.toml"], 2, "cannot read it"),
]


@pytest.mark.parametrize("argv, code, needle", SUBPROCESS_ROWS, ids=[" ".join(r[0]) for r in SUBPROCESS_ROWS])
def test_real_process_exit_codes_and_one_line_errors(argv, code, needle, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    run = subprocess.run([sys.executable, "-m", "islandkit", *argv], capture_output=True, text=True,
                         cwd=tmp_path, env=env, timeout=60)
    assert run.returncode == code
    assert needle in run.stderr and run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert list(tmp_path.iterdir()) == []
