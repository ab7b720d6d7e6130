"""Progress: library calls report to a callback; the command line shows a bar only on a terminal."""
from __future__ import annotations

import io

import exporters
import islandkit
from islandkit.progress import StderrProgress
from islandkit.cli import main


def test_generate_and_export_report_every_stage_to_the_callback(tmp_path):
    calls = []
    island = islandkit.generate(seed=2, cells=300, lloyd=4, progress=lambda *a: calls.append(a))
    assert [c for c in calls if c[0] == "lloyd"] == [("lloyd", k, 4) for k in range(1, 5)]
    finished = [stage for stage, done, total in calls if done == total]
    assert finished == list(islandkit.STAGE_NAMES)
    exported = []
    exporters.export_many(island, ["json", "png"], tmp_path, "p",
                          exporters.ExportOptions(texture_size=32, heightmap_size=33),
                          progress=lambda *a: exported.append(a))
    # The region list reports the cells it has written, the png writer its images, then each
    # format reports itself done.
    steps = 3 + -(-len(island.biome_names) // 4)  # texture, heightmap, the mask files, the water mask
    assert exported == [("export json", 300, 300), ("export json", 1, 1),
                        *[("export png", k, steps) for k in range(1, steps)], ("export png", 1, 1)]


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_terminal_gets_a_bar_for_lloyd_and_a_log_gets_lines():
    tty = FakeTerminal()
    progress = StderrProgress(tty)
    progress.start -= 10  # as if the run had been going for a while
    for k in range(1, 6):
        progress("lloyd", k, 5)
    progress.close()
    assert "islandkit: lloyd" in tty.getvalue() and "step" in tty.getvalue()

    log = io.StringIO()
    progress = StderrProgress(log)
    progress.start -= 10
    progress._stage_start -= 1  # the stage took a second
    progress("cells", 1, 1)
    progress("land", 1, 1)  # instant: not worth a line
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue(), "no bar drawn into a log"
    assert len(lines) == 1 and lines[0].startswith("islandkit: cells done in")


def test_quiet_prints_nothing_and_verbose_prints_timings(tmp_path, capsys):
    argv = ["export", "-f", "json", "--cells", "300", "--lloyd", "2", "--out", str(tmp_path)]
    assert main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert main([*argv, "--verbose"]) == 0
    err = capsys.readouterr().err
    assert "lloyd" in err and "export json" in err and "total" in err


def test_the_long_export_stages_report_steps_so_a_terminal_shows_a_bar(small_island, tmp_path):
    calls = []
    exporters.export_many(small_island, ["png", "gltf", "usd"], tmp_path, "b",
                          exporters.ExportOptions(texture_size=32, heightmap_size=33),
                          progress=lambda *a: calls.append(a))
    # Each of them reports more than "done": steps a bar can show while it runs (total > 1).
    for stage in ("export png", "mesh", "export usd"):
        steps = [(d, t) for s, d, t in calls if s == stage and t > 1]
        assert len(steps) >= 3 and [d for d, _ in steps] == sorted(d for d, _ in steps), (stage, steps)
    tty = FakeTerminal()
    progress = StderrProgress(tty)
    for call in calls:
        progress(*call)
    progress.close()
    assert "islandkit: export png" in tty.getvalue() and "islandkit: mesh" in tty.getvalue()
