"""Run a real third-party importer (Blender, Blender-as-a-module, Godot) on a file; return its summary.

Each function runs one driver from tests/tools/ in its own process and returns the JSON summary it
wrote (see tests/tools/blender_summary.py and tests/tools/godot_import.py for the fields). When the
program is not installed the calling test is skipped, saying what is missing; when it is installed
but the import fails, the test fails with the importer's own error and the end of its log.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TOOLS = REPO / "tests" / "tools"
BPY_VENV_PYTHON = REPO / ".tools" / "bpyvenv" / "bin" / "python"
TIMEOUT = 300  # seconds; imports take 1-3 s here, a first start on a cold disk can take much longer


def _blender_driver(command: list[str], path: Path) -> dict:
    with tempfile.TemporaryDirectory(prefix="islandkit_blender_") as tmp:
        out = Path(tmp) / "summary.json"
        run = subprocess.run([*command, str(path), str(out)], capture_output=True, text=True, timeout=TIMEOUT)
        log = (run.stdout + run.stderr)[-3000:]
        if not out.exists():
            pytest.fail(f"{command[0]} wrote no summary for {path.name} (exit {run.returncode}):\n{log}")
        summary = json.loads(out.read_text())
    if summary["error"] is not None:
        pytest.fail(f"{command[0]} could not import {path.name}: {summary['error']}\n"
                    + "\n".join(summary.get("traceback", [])) + f"\n{log}")
    return summary


def blender_summary(path: Path) -> dict:
    """What the ``blender`` executable on PATH (glTF importer) makes of ``path``."""
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("blender is not on PATH (Debian: apt-get install blender python3-numpy)")
    return _blender_driver([blender, "-b", "--factory-startup", "--python-exit-code", "1",
                            "--python", str(TOOLS / "blender_summary.py"), "--"], path)


def bpy_python() -> Path | None:
    """The Python with PyPI ``bpy``: env BPY_PYTHON, else <repo>/.tools/bpyvenv/bin/python."""
    candidate = Path(os.environ["BPY_PYTHON"]) if os.environ.get("BPY_PYTHON") else BPY_VENV_PYTHON
    return candidate if candidate.exists() else None


def bpy_summary(path: Path) -> dict:
    """What Blender-as-a-module (PyPI ``bpy``, built with USD support) makes of ``path``."""
    python = bpy_python()
    if python is None and os.environ.get("BPY_PYTHON"):
        pytest.skip(f"BPY_PYTHON={os.environ['BPY_PYTHON']} does not exist")
    if python is None:
        pytest.skip(f"no Python with bpy: set BPY_PYTHON, or python3 -m venv {REPO / '.tools' / 'bpyvenv'} "
                    f"&& {BPY_VENV_PYTHON} -m pip install 'bpy==4.5.*'")
    return _blender_driver([str(python), str(TOOLS / "blender_summary.py")], path)


def godot_summary(path: Path) -> dict:
    """What Godot 3's editor importer (``godot3-server`` on PATH, or env GODOT) makes of ``path``."""
    godot = os.environ.get("GODOT", "godot3-server")
    if shutil.which(godot) is None:
        pytest.skip(f"{godot} is not on PATH (Debian: apt-get install godot3-server)")
    run = subprocess.run([sys.executable, str(TOOLS / "godot_import.py"), str(path)],
                         capture_output=True, text=True, timeout=TIMEOUT, env={**os.environ, "GODOT": godot})
    try:
        summary, _ = json.JSONDecoder().raw_decode(run.stdout)
    except json.JSONDecodeError:
        pytest.fail(f"godot_import.py printed no summary for {path.name} (exit {run.returncode}):\n"
                    f"{(run.stdout + run.stderr)[-3000:]}")
    if summary.get("error") is not None:
        pytest.fail(f"Godot could not import {path.name}: {summary['error']} ({summary.get('import_status')})\n"
                    + "\n".join(summary.get("import_errors", []) + summary.get("log", [])))
    return summary
