"""Crash safety and concurrency, with real processes: kill -9 mid-export, Ctrl-C, two exports at once."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import read_glb
from islandkit.publish import _HOOK_STAGE_STALL

REPO = Path(__file__).resolve().parents[1]
BIG = ["--cells", "40000", "--lloyd", "2", "--texture-size", "1024"]


def _default_sigint() -> None:
    """In the child before exec: Ctrl-C as a terminal gives it, even when pytest runs as a shell
    background job (which starts with SIGINT ignored, and children inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def islandkit(*args: str, env: dict | None = None, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "islandkit", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, preexec_fn=_default_sigint, **kwargs)


def wait_for_staged_file(out: Path, timeout: float = 120.0) -> None:
    """Block until an export has written at least one file into its staging folder."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for stage in out.glob(".islandkit-staging-*"):
            if any(p.is_file() for p in stage.rglob("*")):
                return
        time.sleep(0.02)
    raise AssertionError("the export never started writing")


def final_files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and not any(part.startswith(".islandkit-staging-") for part in p.parts)}


def test_sigkill_mid_export_leaves_old_files_whole_and_no_truncated_ones(tmp_path):
    out = tmp_path / "out"
    first = islandkit("export", "-f", "all", "--seed", "1", "--cells", "300", "--lloyd", "2",
                      "--texture-size", "64", "--preview-size", "128", "--scatter-max", "500", "--out", str(out),
                      "--name", "isle", "-q")
    assert first.wait(timeout=120) == 0, first.stderr.read()
    before = final_files(out)
    # Held by the test hook with three formats staged, so the kill lands mid-export every time.
    victim = islandkit("export", "-f", "all", "--seed", "2", "--cells", "300", "--lloyd", "2", "--texture-size", "64",
                       "--preview-size", "128", "--scatter-max", "500", "--out", str(out), "--name", "isle", "-q",
                       env={_HOOK_STAGE_STALL: "3"})
    line = victim.stderr.readline()
    assert "stalled after 3 formats" in line, line
    wait_for_staged_file(out)
    victim.send_signal(signal.SIGKILL)
    assert victim.wait(timeout=30) == -signal.SIGKILL
    assert final_files(out) == before, "every final file is the earlier complete version"
    # The dead process's staging folder is cleared by the next export into the folder.
    assert list(out.glob(".islandkit-staging-*"))
    again = islandkit("export", "-f", "json", "--cells", "300", "--lloyd", "1", "--out", str(out),
                      "--name", "other", "-q")
    assert again.wait(timeout=120) == 0
    assert not list(out.glob(".islandkit-staging-*"))


def test_ctrl_c_exits_130_promptly_cleanly_and_without_traceback(tmp_path):
    out = tmp_path / "out"
    proc = islandkit("export", "-f", "all", *BIG, "--out", str(out), "-q")
    wait_for_staged_file(out)
    proc.send_signal(signal.SIGINT)
    start = time.monotonic()
    code = proc.wait(timeout=30)
    assert code == 130
    assert time.monotonic() - start < 10
    err = proc.stderr.read()
    assert "Traceback" not in err and "interrupted" in err
    assert final_files(out) == {} and not list(out.glob(".islandkit-staging-*"))


def _seed_of_every_file(out: Path, name: str) -> set[int]:
    from PIL import Image

    seeds = {json.loads((out / f"{name}.regions.json").read_text())["seed"]}
    seeds.add(int(Image.open(out / f"{name}.png").text["islandkit:seed"]))
    seeds.add(read_glb(out / f"{name}.glb")[0]["asset"]["extras"]["seed"])
    from pxr import Sdf

    layer = Sdf.Layer.OpenAsAnonymous(str(out / f"{name}.usda"))
    seeds.add(int(layer.customLayerData["islandkit"]["config"]["seed"]))
    return seeds


def test_two_exports_of_one_name_at_once_give_one_whole_export(tmp_path):
    out = tmp_path / "out"
    common = ["export", "-f", "png", "-f", "json", "-f", "gltf", "-f", "usd", "--cells", "3000", "--lloyd", "2",
              "--texture-size", "256", "--out", str(out), "--name", "same", "-q"]
    a = islandkit(*common, "--seed", "11")
    b = islandkit(*common, "--seed", "12")
    assert a.wait(timeout=300) == 0 and b.wait(timeout=300) == 0, (a.stderr.read(), b.stderr.read())
    assert len(_seed_of_every_file(out, "same")) == 1, "never a mix of the two exports"


def test_two_exports_of_different_names_at_once_both_land(tmp_path):
    out = tmp_path / "out"
    common = ["export", "-f", "json", "-f", "png", "--cells", "3000", "--lloyd", "2", "--texture-size", "256",
              "--out", str(out), "-q"]
    a = islandkit(*common, "--seed", "11", "--name", "a")
    b = islandkit(*common, "--seed", "12", "--name", "b")
    assert a.wait(timeout=300) == 0 and b.wait(timeout=300) == 0
    assert _json_seed(out / "a.regions.json") == 11 and _json_seed(out / "b.regions.json") == 12


def _json_seed(path: Path) -> int:
    return json.loads(path.read_text())["seed"]
