"""Hostile input and faults, with real files and processes: links under --out, sets published whole
after kill -9, staging folders of other PID namespaces, broken plug-ins, FIFOs and devices, memory,
signals, a lost Dask scheduler, and names that would mislead a reader."""
from __future__ import annotations

import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import exporters
from helpers import REPO, dask_cluster_on_localhost, free_port
from islandkit.cli import main
from islandkit.publish import (JOURNAL_FILE, OWNER_FILE, STAGING_PREFIX, ExportError, _HOOK_PUBLISH_STALL,
                               _HOOK_STAGE_STALL, publish, recover, staging_dir)

SMALL = ["--seed", "1", "--cells", "200", "--lloyd", "1", "--texture-size", "64", "-q"]
BIG = ["--cells", "40000", "--lloyd", "2", "--texture-size", "1024"]


def _child_setup() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # as a terminal gives it, even under a background pytest


def islandkit(*args: str, env: dict | None = None, command: list[str] | None = None, **kwargs) -> subprocess.Popen:
    """``python -m islandkit ARGS`` (or ``command + ARGS``) with this checkout first on the path."""
    full_env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.Popen([*(command or [sys.executable, "-m", "islandkit"]), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=full_env, preexec_fn=_child_setup, **kwargs)


def run_cli(*args: str, timeout: float = 180, **kwargs) -> subprocess.CompletedProcess:
    proc = islandkit(*args, **kwargs)
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def one_line(err: str) -> bool:
    return err.count("\n") == 1 and "Traceback" not in err


def files_below(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not any(part.startswith(STAGING_PREFIX) for part in p.relative_to(folder).parts)}


def wait_for(predicate, timeout: float = 120.0, what: str = "the condition") -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


# -- 1. nothing written outside --out -------------------------------------------------------------------------


def test_a_link_where_the_usd_layer_folder_goes_is_refused_and_its_target_untouched(tmp_path, capsys):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "isle").symlink_to(elsewhere, target_is_directory=True)
    assert main(["export", "-f", "usd", "--out", str(out), "--name", "isle", *SMALL]) == 2
    err = capsys.readouterr().err
    assert one_line(err) and "is a symbolic link" in err, err
    assert list(elsewhere.iterdir()) == []


def test_publish_itself_refuses_a_link_that_appeared_after_the_checks(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    elsewhere.mkdir()
    with pytest.raises(ExportError, match="is a symbolic link"):
        with staging_dir(out) as stage:
            (stage / "isle").mkdir()
            (stage / "isle" / "geo.usdc").write_bytes(b"geometry")
            (stage / "isle.usda").write_bytes(b"interface")
            (out / "isle").symlink_to(elsewhere, target_is_directory=True)  # the race: after check_target
            publish(stage, [stage / "isle.usda", stage / "isle" / "geo.usdc"], out)
    assert list(elsewhere.iterdir()) == []
    assert not (out / "isle.usda").exists(), "nothing of the set was published"


def test_a_link_where_a_file_goes_is_replaced_and_its_target_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.json"
    victim.write_text("keep me")
    (out / "isle.regions.json").symlink_to(victim)
    assert main(["export", "-f", "json", "--out", str(out), "--name", "isle", *SMALL]) == 0
    assert victim.read_text() == "keep me"
    assert not (out / "isle.regions.json").is_symlink()


def test_batch_refuses_a_manifest_that_is_a_link(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.jsonl"
    # A whole manifest row, so compaction has nothing to rewrite and the append would follow the link.
    victim.write_text(json.dumps({"seed": 9, "name": "island_9", "status": "failed", "files": [],
                                  "summary": None}, separators=(",", ":")) + "\n")
    before = victim.read_bytes()
    (out / "manifest.jsonl").symlink_to(victim)
    run = run_cli("batch", "-f", "json", "--seeds", "1", "--workers", "1", "--cells", "100", "--lloyd", "1",
                  "--out", str(out), "-q")
    assert run.returncode == 2 and one_line(run.stderr) and "is a symbolic link" in run.stderr, run.stderr
    assert victim.read_bytes() == before
    assert not (out / "island_1.regions.json").exists()


# -- 2. all or nothing ------------------------------------------------------------------------------------------


def _stage_files(stage: Path, names: dict[str, bytes]) -> list[Path]:
    paths = []
    for name, data in names.items():
        path = stage / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        paths.append(path)
    return paths


def test_a_folder_in_the_way_of_one_file_publishes_none_of_the_set(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "isle.png").write_bytes(b"old png")
    (out / "isle.regions.json").mkdir()  # in the way of the second file
    with pytest.raises(ExportError, match="a folder is in the way"):
        with staging_dir(out) as stage:
            publish(stage, _stage_files(stage, {"isle.png": b"new png", "isle.regions.json": b"{}"}), out)
    assert (out / "isle.png").read_bytes() == b"old png", "the first file was not replaced"


def test_the_cli_refuses_a_folder_in_the_way_before_any_work(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "isle.regions.json").mkdir(parents=True)
    assert main(["export", "-f", "png", "-f", "json", "--out", str(out), "--name", "isle", *SMALL]) == 2
    err = capsys.readouterr().err
    assert one_line(err) and "is a folder where a file goes" in err
    assert not (out / "isle.png").exists()


@pytest.mark.parametrize("bad", ["outside", "link", "folder", "missing"])
def test_a_plugin_returning_a_bad_path_publishes_nothing(tmp_path, small_island, bad):
    out = tmp_path / "out"
    exporters.export(small_island, "json", out, "isle")
    before = files_below(out)
    elsewhere = tmp_path / "elsewhere.txt"
    elsewhere.write_text("not staged")

    def write(island, folder, name, options):
        good = Path(folder) / f"{name}.regions.json"
        good.write_text("{}")
        odd = Path(folder) / f"{name}.odd"
        if bad == "outside":
            odd = elsewhere
        elif bad == "link":
            odd.symlink_to(elsewhere)
        elif bad == "folder":
            odd.mkdir()
        return [good, odd]

    exporters.register_format(exporters.Format("hostile", (".regions.json", ".odd"), "bad paths", write))
    try:
        with pytest.raises(ExportError, match="nothing was published"):
            exporters.export(small_island, "hostile", out, "isle")
    finally:
        exporters.unregister_format("hostile")
    assert files_below(out) == before
    assert not list(out.glob(f"{STAGING_PREFIX}*"))


def test_kill_9_in_the_publish_window_is_rolled_forward_by_the_next_run(tmp_path):
    out, reference = tmp_path / "out", tmp_path / "reference"
    common = ["-f", "all", "--cells", "300", "--lloyd", "2", "--texture-size", "64", "--preview-size", "128",
              "--scatter-max", "500", "--name", "isle", "-q"]
    assert run_cli("export", "--seed", "1", *common, "--out", str(out)).returncode == 0
    assert run_cli("export", "--seed", "2", *common, "--out", str(reference)).returncode == 0
    old, new = files_below(out), files_below(reference)
    assert set(old) == set(new) and all(old[k] != new[k] for k in ("isle.png", "isle.glb", "isle.regions.json"))

    victim = islandkit("export", "--seed", "2", *common, "--out", str(out), env={_HOOK_PUBLISH_STALL: "3"})
    line = victim.stderr.readline()
    assert "stalled after 3 renames" in line, line
    victim.send_signal(signal.SIGKILL)
    assert victim.wait(timeout=30) == -signal.SIGKILL
    mixed = files_below(out)
    assert sum(mixed[k] == new[k] for k in new) == 3, "killed with 3 of the set renamed"
    stages = list(out.glob(f"{STAGING_PREFIX}*"))
    assert len(stages) == 1 and (stages[0] / JOURNAL_FILE).is_file()

    # Any later export into the folder (here of another name) first finishes the killed one's set.
    assert run_cli("export", "-f", "json", "--seed", "3", "--cells", "100", "--lloyd", "1", "--name", "other",
                   "-q", "--out", str(out)).returncode == 0
    after = files_below(out)
    assert {k: after[k] for k in new} == new, "every file of the killed export is its new version"
    assert not list(out.glob(f"{STAGING_PREFIX}*"))


def test_recover_leaves_a_live_publish_alone(tmp_path):
    out = tmp_path / "out"
    with staging_dir(out) as stage:
        (stage / JOURNAL_FILE).write_text('["isle.png"]')
        (stage / "isle.png").write_bytes(b"new")
        recover(out)  # our own stage: its lock is held, so it is live
        assert (stage / "isle.png").exists() and not (out / "isle.png").exists()


# -- 3. staging folders owned by a lock, not a PID alone ------------------------------------------------------------


def _unshare_works() -> str | None:
    if shutil.which("unshare") is None:
        return "no unshare command (util-linux)"
    probe = subprocess.run(["unshare", "--user", "--pid", "--fork", "--map-root-user", "true"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        return f"unshare --user --pid --fork --map-root-user fails here: {probe.stderr.strip()}"
    return None


#: A live owner of a staging folder: islandkit's own staging_dir, held until stdin closes. (A real
#: export's folder lives only while it writes, which a fast format makes shorter than the other
#: namespace's export takes to start: the test raced.)
_HOLD_STAGE = """
import sys
from pathlib import Path
from islandkit.publish import staging_dir
with staging_dir(Path(sys.argv[1])) as stage:
    print(stage, flush=True)
    sys.stdin.read()
"""


def test_an_export_in_another_pid_namespace_keeps_a_live_staging_folder(tmp_path):
    why = _unshare_works()
    if why is not None:
        pytest.skip(why)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    holder = subprocess.Popen([sys.executable, "-c", _HOLD_STAGE, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=env)
    try:
        stage = Path(holder.stdout.readline().strip())
        assert (stage / OWNER_FILE).is_file()
        # An export in a fresh PID namespace: there the holder's pid does not exist.
        other = subprocess.run(["unshare", "--user", "--pid", "--fork", "--map-root-user", sys.executable, "-m",
                                "islandkit", "export", "-f", "json", *SMALL, "--out", str(out), "--name", "small"],
                               capture_output=True, text=True, env=env, timeout=180)
        assert other.returncode == 0, other.stderr
        assert stage.exists(), "the live export's staging folder was taken for an orphan"
        assert (out / "small.regions.json").is_file()
    finally:
        holder.stdin.close()
        holder.wait(timeout=60)
    assert holder.returncode == 0 and not stage.exists()  # its owner removed it on the way out


def test_staging_folders_of_dead_owners_go_and_of_other_hosts_stay(tmp_path):
    out = tmp_path / "out"
    out.mkdir()

    def stage(name: str, owner: dict | None, age: float = 0.0) -> Path:
        folder = out / f"{STAGING_PREFIX}{name}"
        folder.mkdir()
        if owner is not None:
            (folder / OWNER_FILE).write_text(json.dumps(owner))
        os.utime(folder, (time.time() - age, time.time() - age))
        return folder

    import socket

    from islandkit.publish import FOREIGN_STAGE_SECONDS, _boot_id

    host, boot = socket.gethostname(), _boot_id()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    gone = [stage("1-a", {"host": host, "boot_id": "an earlier boot", "pid": os.getpid()}),
            stage("2-b", {"host": host, "boot_id": boot, "pid": dead.pid}),
            stage("3-c", {"host": "elsewhere", "boot_id": "x", "pid": 1}, age=FOREIGN_STAGE_SECONDS + 60),
            stage("4-d", None, age=3600)]
    kept = [stage("5-e", {"host": "elsewhere", "boot_id": "x", "pid": 1}),
            stage("6-f", {"host": host, "boot_id": boot, "pid": os.getpid()}),
            stage("7-g", None)]
    recover(out)
    assert [s.exists() for s in gone] == [False] * 4
    assert [s.exists() for s in kept] == [True] * 3


# -- 4. broken plug-ins contained -------------------------------------------------------------------------------


def _plugin(root: Path, module: str, entry: str, source: str) -> Path:
    folder = root / module
    (folder / f"{module}-0.1.dist-info").mkdir(parents=True)
    (folder / f"{module}-0.1.dist-info" / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}\nVersion: 0.1\n")
    (folder / f"{module}-0.1.dist-info" / "entry_points.txt").write_text(f"[islandkit.formats]\n{entry} = {module}:FORMAT\n")
    (folder / f"{module}.py").write_text(source)
    return folder


PLUGINS = {
    "boom": ("ikp_raises", "raise RuntimeError('boom at import')\n", "failed to import (RuntimeError: boom at import)"),
    "synt": ("ikp_syntax", "def f(:\n", "failed to import (SyntaxError in"),
    "clashy": ("ikp_clash", "from dataclasses import dataclass\n"
               "from islandkit.formats import Format\nfrom islandkit.options import OptionSpec, option\n"
               "@dataclass(frozen=True)\nclass ClashOptions(OptionSpec):\n"
               "    texture_size: int = option(7, 'mine', low=1, high=9)\n"
               "FORMAT = Format('clashy', ('.c',), 'clash', lambda *a: [], options=(ClashOptions,))\n",
               "its option 'texture_size' (--texture-size) in ClashOptions clashes with the option 'texture_size'"),
    "png": ("ikp_named", "from islandkit.formats import Format\n"
            "FORMAT = Format('png', ('.evil',), 'an evil png', lambda *a: [])\n",
            "is named like islandkit's own format 'png'"),
}
GOOD_PLUGIN = ("from pathlib import Path\nfrom islandkit.formats import Format\n"
               "def write(island, folder, name, options):\n"
               "    p = Path(folder) / f'{name}.good.txt'\n    p.write_text(str(island.n_cells))\n    return [p]\n"
               "FORMAT = Format('goodfmt', ('.good.txt',), 'a good plug-in', write)\n")


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory) -> str:
    root = tmp_path_factory.mktemp("plugins")
    folders = [_plugin(root, module, entry, source) for entry, (module, source, _) in PLUGINS.items()]
    folders.append(_plugin(root, "ikp_good", "goodfmt", GOOD_PLUGIN))
    return os.pathsep.join([str(REPO), *map(str, folders)])


@pytest.mark.parametrize("command", [["export", "-f", "json", "-f", "goodfmt", "-f", "png"], ["formats"],
                                     ["stages"], ["generate"]])
def test_broken_plugins_are_skipped_with_one_warning_each_and_builtins_win(plugin_path, tmp_path, command):
    args = [*command, "--cells", "100", "--lloyd", "1", "--out", str(tmp_path), "-q"] if command[0] == "export" else \
        [*command, "--cells", "100", "--lloyd", "1", "-q"] if command[0] == "generate" else command
    run = run_cli(*args, env={"PYTHONPATH": plugin_path})
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr
    for entry, (module, _, reason) in PLUGINS.items():
        warnings = [line for line in run.stderr.splitlines() if f"format {entry!r} skipped" in line]
        if command[0] in ("stages", "generate"):
            # These load no format (only the chosen command's flags are built): nothing to warn about.
            assert warnings == [], run.stderr
            continue
        assert len(warnings) == 1 and reason in warnings[0], run.stderr
    if command[0] == "export":
        assert (tmp_path / "island_1.good.txt").read_text() == "100"
        assert (tmp_path / "island_1.png").is_file() and not (tmp_path / "island_1.evil").exists(), \
            "islandkit's own png, not the plug-in named like it"
    if command[0] == "formats":
        listing = run.stdout[run.stdout.index("skipped plug-ins"):]
        assert all(f"  {entry}: " in listing and reason in listing for entry, (_, _, reason) in PLUGINS.items())
        assert "goodfmt: a good plug-in" in run.stdout


def test_asking_for_a_skipped_plugin_says_why(plugin_path, tmp_path):
    run = run_cli("export", "-f", "boom", "--cells", "100", "--out", str(tmp_path), "-q",
                  env={"PYTHONPATH": plugin_path})
    assert run.returncode == 1 and "error: format 'boom' was skipped: " in run.stderr and "Traceback" not in run.stderr


# -- 5. bounded reads -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("flag", ["--config", "--seeds-file", "--scatter-rules"])
@pytest.mark.parametrize("kind", ["fifo", "/dev/zero"])
def test_fifos_and_devices_are_refused_at_once(tmp_path, flag, kind):
    if kind == "fifo":
        path = tmp_path / "pipe"
        os.mkfifo(path)
        expected = "is a FIFO (named pipe); give a regular file"
    else:
        path = Path("/dev/zero")
        expected = "is a character device; give a regular file"
    args = {"--config": ["generate", "--config", str(path)],
            "--seeds-file": ["batch", "-f", "json", "--seeds-file", str(path), "--out", str(tmp_path / "out")],
            "--scatter-rules": ["export", "-f", "scatter", "--cells", "100", "--scatter-rules", str(path), "--out",
                                str(tmp_path / "out")]}[flag]
    run = run_cli(*args, timeout=60)
    assert run.returncode == 2 and one_line(run.stderr) and expected in run.stderr and flag.lstrip("-").split("-")[0] \
        in run.stderr, run.stderr
    assert not (tmp_path / "out").exists()


def test_a_100_mb_seeds_file_is_refused_at_the_limit_quickly_and_in_little_memory(tmp_path):
    path = tmp_path / "seeds.txt"
    with open(path, "w") as fh:
        for start in range(0, 12_000_000, 1_000_000):
            fh.write("\n".join(map(str, range(start, start + 1_000_000))) + "\n")
    assert path.stat().st_size > 90e6
    probe = ("import resource, subprocess, sys, time\n"
             "t = time.monotonic()\n"
             "r = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
             "print(r.returncode, round(time.monotonic() - t, 2), "
             "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, repr(r.stderr))\n")
    run = subprocess.run([sys.executable, "-c", probe, sys.executable, "-m", "islandkit", "batch", "-f", "json",
                          "--seeds-file", str(path), "--out", str(tmp_path / "out")], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=300)
    code, seconds, peak_kb, err = run.stdout.split(" ", 3)
    assert code == "2" and "one batch takes at most 10,000,000" in err, run.stdout
    # Before: 100 s and 3.4 GB; streamed, about 7 s and 110 MB here. Bounds with room for a busy machine.
    assert float(seconds) < 60 and int(peak_kb) < 600_000, run.stdout


# -- 6. memory checked before work -----------------------------------------------------------------------------------


def _address_space(limit: int):
    def setup():
        _child_setup()
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    return setup


def test_an_export_that_cannot_fit_is_refused_with_the_estimate_before_any_work(tmp_path):
    out = tmp_path / "out"
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "islandkit", "export", "-f", "all", "--preset", "natural",
                           "--texture-size", "16384", "--cells", "300", "--out", str(out)], capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(REPO)}, preexec_fn=_address_space(3 << 30),
                          timeout=120)
    assert proc.returncode == 2 and one_line(proc.stderr), proc.stderr
    need = re.search(r"needs about (\d+\.\d) GB", proc.stderr)
    assert need and float(need.group(1)) > 8 and "(ulimit -v)" in proc.stderr and "--force" in proc.stderr
    assert time.monotonic() - start < 30 and not out.exists()


def test_force_warns_and_goes_on(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "islandkit", "export", "-f", "png", "--texture-size", "8192",
                           "--cells", "300", "--lloyd", "1", "--out", str(out), "--force", "-q"],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)},
                          preexec_fn=_address_space(2 << 30), timeout=300)
    lines = proc.stderr.splitlines()
    assert lines and lines[0].startswith("islandkit: warning: this run needs about") and "going on (--force)" in lines[0]
    assert "Traceback" not in proc.stderr
    # It went on: either it fitted after all, or it ran out and said so in one line.
    assert proc.returncode == 0 or (proc.returncode == 1 and len(lines) == 2 and "error:" in lines[1]), proc.stderr


def test_five_million_cells_are_checked_against_the_memory_here(capsys):
    from islandkit.memory import available_bytes, estimate_peak_bytes

    need = estimate_peak_bytes(5_000_000, ["png", "json", "gltf"], 4096, 1025)
    available, _ = available_bytes()
    code = main(["export", "-f", "png", "-f", "json", "-f", "gltf", "--cells", "5000000", "--out", "/nonexistent/x"])
    err = capsys.readouterr().err
    if available is not None and need > available:
        assert code == 2 and "needs about" in err and one_line(err)
    else:
        pytest.skip(f"this machine has {available} bytes available, more than the {need} estimated")


def test_the_estimate_grows_with_every_input():
    from islandkit.memory import estimate_peak_bytes as est

    assert est(10_000) < est(100_000)
    assert est(1000, ["png"], 1024) < est(1000, ["png"], 4096) < est(1000, ["png", "gltf", "usd"], 4096)
    assert est(1000, ["png"], 1024, 1025) < est(1000, ["png"], 1024, 4097)
    assert est(100_000, ["json"]) < est(100_000, ["gltf"]) < est(100_000, ["obj", "stl", "ply", "usd"])


# -- 7. manifest lines that cannot be written back ----------------------------------------------------------------


def test_a_manifest_with_1e999_and_nan_lines_resumes(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.jsonl").write_text('{"seed": 1e999, "name": "island_1", "status": "ok"}\n'
                                        '{"seed": 1, "name": "island_1", "status": "ok", "seconds": NaN}\n')
    assert main(["batch", "-f", "json", "--seeds", "1", "--workers", "1", "--cells", "100", "--lloyd", "1",
                 "--out", str(out), "-q"]) == 0
    rows = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert [(r["seed"], r["status"]) for r in rows] == [(1, "ok")]


# -- 8. signals -----------------------------------------------------------------------------------------------------


def test_ctrl_c_during_the_start_up_imports_is_one_line():
    script = Path(sys.executable).with_name("islandkit")
    if not script.exists():
        pytest.skip(f"no islandkit command beside {sys.executable} (islandkit is not installed in this environment)")
    proc = islandkit("generate", "--cells", "100", command=[str(script)])

    def importing_numpy() -> bool:  # the interpreter has started and islandkit's imports are under way
        try:
            return "_multiarray_umath" in Path(f"/proc/{proc.pid}/maps").read_text()
        except OSError:
            return False

    wait_for(importing_numpy, timeout=60, what="numpy to be imported")
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err == "islandkit: interrupted\n", err


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_clean_up_and_say_so(tmp_path, signum, code):
    out = tmp_path / "out"
    # Held by the test hook after two formats are staged: the signal lands mid-export every time.
    proc = islandkit("export", "-f", "all", *SMALL, "--out", str(out), env={_HOOK_STAGE_STALL: "2"})
    line = proc.stderr.readline()
    assert "stalled after 2 formats" in line, line
    assert any(p.is_file() and p.name != OWNER_FILE for s in out.glob(f"{STAGING_PREFIX}*") for p in s.rglob("*"))
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code and err == f"islandkit: terminated by {signal.Signals(signum).name}\n", err
    assert list(out.iterdir()) == [], "staging folder removed, nothing published"


def test_a_malformed_scheduler_address_is_one_line_and_quick(tmp_path):
    pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install 'islandkit[dask]')")
    start = time.monotonic()
    run = run_cli("batch", "-f", "json", "--seeds", "1", "--out", str(tmp_path / "out"), "--scheduler", "garbage",
                  "--scheduler-timeout", "2", timeout=60)
    assert run.returncode == 2 and one_line(run.stderr) and "--scheduler 'garbage': not a scheduler address" \
        in run.stderr, run.stderr
    assert "Client.__del__" not in run.stderr and time.monotonic() - start < 20


def test_an_unreachable_scheduler_leaves_no_client_traceback_at_exit(tmp_path):
    pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install 'islandkit[dask]')")
    run = run_cli("batch", "-f", "json", "--seeds", "1", "--out", str(tmp_path / "out"), "--scheduler",
                  f"tcp://127.0.0.1:{free_port()}", "--scheduler-timeout", "2", timeout=60)
    assert run.returncode == 1 and one_line(run.stderr) and "cannot reach the Dask scheduler" in run.stderr, run.stderr


def test_a_killed_scheduler_is_one_line(tmp_path):
    out = tmp_path / "out"
    with dask_cluster_on_localhost(workers=1) as address:
        batch = islandkit("batch", "-f", "json", "--cells", "100", "--lloyd", "1", "--seeds", "1-8", "--out", str(out),
                          "--scheduler", address, "-q", env={"ISLANDKIT_BATCH_DELAY_SECONDS": "2"})
        wait_for(lambda: (out / "manifest.jsonl").exists() and (out / "manifest.jsonl").stat().st_size > 0,
                 what="the first island")
        scheduler_pid = int(subprocess.run(["pgrep", "-f", f"dask scheduler --host 127.0.0.1 --port {address.rsplit(':', 1)[1]}"],
                                           capture_output=True, text=True).stdout.split()[0])
        os.killpg(scheduler_pid, signal.SIGKILL)
        _, err = batch.communicate(timeout=120)
    assert batch.returncode == 1 and one_line(err) and "lost the Dask scheduler" in err, err


# -- 9 and 10: exit codes and names ---------------------------------------------------------------------------------


@pytest.mark.parametrize("char", ["\u2028", "\u2029", "\u200e", "\u200f", *map(chr, range(0x202A, 0x202F)),
                                  *map(chr, range(0x2066, 0x206A))])
def test_names_with_line_separators_or_bidi_controls_are_refused(tmp_path, capsys, char):
    assert main(["export", "-f", "json", "--out", str(tmp_path), "--name", f"isle{char}gnp", *SMALL]) == 2
    err = capsys.readouterr().err
    assert one_line(err) and f"U+{ord(char):04X}" in err and "--name" in err
    assert main(["batch", "-f", "json", "--seeds", "1", "--out", str(tmp_path),
                 "--name-template", f"i{char}{{seed}}", "-q"]) == 2
    assert f"U+{ord(char):04X}" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_name_that_is_not_utf8_is_refused_naming_the_flag(tmp_path):
    proc = subprocess.run([os.fsencode(sys.executable), b"-m", b"islandkit", b"export", b"-f", b"json", b"--out",
                           os.fsencode(tmp_path), b"--name", b"isle\xff\xfe", b"--cells", b"100"],
                          capture_output=True, env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120)
    err = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 2 and one_line(err) and "--name 'isle\\xff\\xfe': is not UTF-8 text" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_tiny_canvas_is_refused_by_validation(capsys):
    assert main(["generate", "--canvas-size", "1e-300", "--cells", "100"]) == 2
    err = capsys.readouterr().err
    assert one_line(err) and "canvas.size = 1e-300: must be a finite number in [0.001, 1e+07]" in err


def test_an_interrupt_that_a_c_extension_turns_into_an_import_error_is_still_one_line(monkeypatch, capsys):
    # numpy's C core, interrupted while it imports datetime, raises ImportError from the
    # KeyboardInterrupt (seen once in CI): the launcher must still say "interrupted", exit 130.
    import builtins
    import os

    import islandkit_launch

    real_import = builtins.__import__

    def interrupted_import(name, *args, **kwargs):
        if name == "islandkit.cli":
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)
            except KeyboardInterrupt as exc:
                raise ImportError('PyCapsule_Import could not import module "datetime"') from exc
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted_import)
    monkeypatch.setattr(islandkit_launch, "_received", [])
    saved = signal.getsignal(signal.SIGINT)
    try:
        assert islandkit_launch.main() == 130
    finally:
        signal.signal(signal.SIGINT, saved)
    assert capsys.readouterr().err == "islandkit: interrupted\n"


def test_an_import_error_without_a_signal_keeps_its_traceback(monkeypatch):
    import builtins

    import islandkit_launch

    real_import = builtins.__import__

    def broken_import(name, *args, **kwargs):
        if name == "islandkit.cli":
            raise ImportError("a broken install")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", broken_import)
    monkeypatch.setattr(islandkit_launch, "_received", [])
    saved = signal.getsignal(signal.SIGINT)
    try:
        with pytest.raises(ImportError, match="a broken install"):
            islandkit_launch.main()
    finally:
        signal.signal(signal.SIGINT, saved)
