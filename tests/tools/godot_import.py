"""Import one glTF file with Godot 3's real editor importer and print what the imported scene holds.

    python tests/tools/godot_import.py FILE.glb|FILE.gltf [OUT.json]

Makes a throw-away Godot project in a temporary folder, copies FILE in (a .gltf with the relative
files its URIs name), lets ``godot3-server --path PROJECT -e --quit`` import it, then runs
godot_inspect.gd in that project, which loads the imported scene and reports its MeshInstances
(name, world AABB, per surface vertex/colour/UV counts, mean colour, albedo texture size) and its
StaticBodies with their CollisionShapes (shape class, face count).
Prints that JSON (and writes it to OUT.json if given); the editor's ERROR lines go to stderr.
Env: GODOT (default ``godot3-server``), GODOT_IMPORT_TIMEOUT (seconds, default 120).
Exit status 0 when the scene loaded with at least one MeshInstance, 1 otherwise, 2 on bad usage.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.parse
from pathlib import Path

HERE = Path(__file__).resolve().parent
PROJECT = '; Engine configuration file.\nconfig_version=4\n\n[application]\nconfig/name="islandkit_import"\n'


def side_files(gltf: Path) -> list[str]:
    """Relative URIs (buffers, images) a .gltf names next to itself."""
    doc = json.loads(gltf.read_text())
    uris = [item.get("uri", "") for item in doc.get("buffers", []) + doc.get("images", [])]
    return [urllib.parse.unquote(u) for u in uris if u and not u.startswith("data:") and "://" not in u]


def editor_import(godot: str, project: Path, name: str, timeout: float) -> tuple[str, str]:
    """Run the editor until it has imported ``name``; return (status, log).

    Godot 3.2.3's ``-e --quit`` never exits once the editor is up, so wait for the import's
    outputs (``name.import`` and ``.import/name-<hash>.md5``) and then stop the editor we started."""
    log = project / "editor.log"
    with log.open("w") as sink:
        editor = subprocess.Popen([godot, "--path", str(project), "-e", "--quit"], stdout=sink,
                                  stderr=subprocess.STDOUT, start_new_session=True)
        deadline, status = time.monotonic() + timeout, "timed out"
        while time.monotonic() < deadline:
            if editor.poll() is not None:
                status = f"editor exited with {editor.returncode}"
                break
            if (project / f"{name}.import").exists() and list((project / ".import").glob(f"{name}-*.md5")):
                time.sleep(0.5)  # let it finish writing the .scn it just registered
                status = "imported"
                break
            time.sleep(0.2)
        if editor.poll() is None:
            os.killpg(editor.pid, signal.SIGTERM)  # its own session: the editor and any children
            try:
                editor.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(editor.pid, signal.SIGKILL)
                editor.wait()
    return status, log.read_text(errors="replace")


def inspect(godot: str, project: Path, name: str) -> tuple[dict | None, str]:
    run = subprocess.run([godot, "--path", str(project), "-s", "res://godot_inspect.gd"],
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "GODOT_INSPECT_RES": f"res://{name}"})
    lines = [l for l in run.stdout.splitlines() if l.startswith("GODOT_SUMMARY: ")]
    return (json.loads(lines[-1][len("GODOT_SUMMARY: "):]) if lines else None), run.stdout + run.stderr


def errors_in(log: str) -> list[str]:
    # shutdown noise of every headless run (dummy rasterizer, static frees) is not the importer's
    noise = ("free_static", "memory.cpp", "locale", "translation.cpp", "rasterizer")
    return [l for l in log.splitlines() if ("ERROR" in l or "FATAL" in l) and not any(n in l for n in noise)]


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 2) or not Path(argv[0]).is_file():
        print(__doc__, file=sys.stderr)
        return 2
    src = Path(argv[0]).resolve()
    godot = os.environ.get("GODOT", "godot3-server")
    if shutil.which(godot) is None:
        print(f"{godot} is not on PATH", file=sys.stderr)
        return 2
    os.environ.setdefault("LANG", "C.UTF-8")  # Godot warns about the C locale otherwise
    with tempfile.TemporaryDirectory(prefix="islandkit_godot_") as tmp:
        project = Path(tmp)
        (project / "project.godot").write_text(PROJECT)
        shutil.copy(HERE / "godot_inspect.gd", project / "godot_inspect.gd")
        shutil.copy(src, project / src.name)
        if src.suffix.lower() == ".gltf":
            for rel in side_files(src):
                (project / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(src.parent / rel, project / rel)
        t0 = time.monotonic()
        status, editor_log = editor_import(godot, project, src.name,
                                           float(os.environ.get("GODOT_IMPORT_TIMEOUT", "120")))
        summary, inspect_log = inspect(godot, project, src.name)
    if summary is None:
        summary = {"error": "godot_inspect.gd printed no summary", "log": inspect_log.splitlines()[-20:]}
    summary["import_status"] = status
    summary["import_errors"] = errors_in(editor_log)
    summary["seconds"] = round(time.monotonic() - t0, 2)
    for line in summary["import_errors"]:
        print(line, file=sys.stderr)
    text = json.dumps(summary, indent=1)
    print(text)
    if len(argv) == 2:
        Path(argv[1]).write_text(text)
    return 0 if summary.get("error") is None else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
