"""The islandkit command, called in-process: help, version, summaries and exit codes."""
from __future__ import annotations

import pytest

import islandkit
from islandkit.cli import main


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"islandkit {islandkit.__version__}"


def test_help_lists_the_commands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "generate" in out and "export" in out


#: What the launcher must not import for --version and --help (issue 23: start-up).
HEAVY_MODULES = ("numpy", "scipy", "trimesh", "pxr", "PIL")


def test_version_and_help_import_nothing_heavy():
    """The installed command's entry point, in a fresh interpreter: after ``--version`` and
    ``--help`` none of the heavy packages is in ``sys.modules``."""
    import subprocess
    import sys

    script = ("import sys\nfrom islandkit_launch import main\n"
              "for argv in (['--version'], ['--help']):\n"
              "    sys.argv = ['islandkit', *argv]\n"
              "    assert main() == 0, argv\n"
              f"print('loaded:', *[m for m in {HEAVY_MODULES!r} if m in sys.modules])\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "loaded:", done.stdout.splitlines()[-1]
    assert done.stdout.startswith(f"islandkit {islandkit.__version__}\n")


def test_help_built_lazily_is_the_full_parsers_help():
    """The top-level help and each command's help read the same whether the other commands'
    flags were built (the full parser) or not (what ``main`` builds)."""
    from islandkit.cli import _ISLAND_COMMANDS, build_parser

    def commands(parser):
        return parser._subparsers._group_actions[0].choices

    full = build_parser()
    assert build_parser(None, only=True).format_help() == full.format_help()
    for name, _ in _ISLAND_COMMANDS:
        assert commands(build_parser(name, only=True))[name].format_help() == commands(full)[name].format_help()


def test_generate_prints_a_summary(capsys):
    assert main(["generate", "--seed", "7", "--cells", "300", "--lloyd", "3"]) == 0
    out = capsys.readouterr().out
    assert "seed 7, 300 cells" in out and "land" in out and "ocean" in out and "lloyd" in out
    assert " 0.0 %" not in out  # only the biomes the island has
    assert len(out.splitlines()) <= 24, "one screen"


def test_generate_reads_a_config_file_and_flags_override_it(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("seed = 3\n[sites]\ncells = 250\nlloyd_iterations = 2\n")
    assert main(["generate", "--config", str(cfg), "--cells", "200", "--set", "fraction=0.5"]) == 0
    assert "seed 3, 200 cells" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["generate", "--cells", "3"], "sites.cells = 3"),
        (["generate", "--cells", "-10"], "sites.cells = -10"),
        (["generate", "--cells", "ten"], "--cells: invalid int value"),
        (["generate", "--lloyd", "-1"], "sites.lloyd_iterations"),
        (["generate", "--canvas-size", "0"], "canvas.size"),
        (["generate", "--canvas-size", "inf"], "canvas.size = inf"),
        (["generate", "--threshold", "nan"], "land.threshold = nan"),
        (["generate", "--set", "fraction=2"], "water.fraction = 2"),
        (["generate", "--set", "colour=red"], "unknown setting 'colour'"),
        (["generate", "--set", "novalue"], "expected KEY=VALUE"),
        (["generate", "--config", "/nonexistent/island.toml"], "config file '/nonexistent/island.toml': cannot read it"),
        (["generate", "--sampling", "grid"], "sites.sampling = 'grid': must be one of uniform, poisson, hex"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_usage_and_config_errors_exit_2_with_one_line(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert err.startswith("islandkit: error:") and err.count("\n") == 1 and "Traceback" not in err


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "generate" in capsys.readouterr().out


def test_a_reader_that_stops_early_gets_no_error_message(monkeypatch, capsys):
    class ClosedPipe:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr("sys.stdout", ClosedPipe())
    assert main(["stages"]) == 141  # SIGPIPE's status, as other command-line tools give
    assert capsys.readouterr().err == ""  # was "islandkit: error: [Errno 32] Broken pipe"
