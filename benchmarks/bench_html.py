"""The html format's viewer page: time to write it, its bytes per cell, and (with chromium) time until it is drawn.

    python benchmarks/bench_html.py                   # --preset uplift, seed 4: 5000 and 20,000 cells, 3 runs
    python benchmarks/bench_html.py --sizes 5000 100000 --preset large
    python benchmarks/bench_html.py --quick           # 1000 cells, one run (what CI runs)

For each size: the median wall time of ``exporters.export(island, "html", ...)`` (the viewer glb,
the cell values and the page; the island generated once, outside the timing), the files and their
bytes, and, where Debian's chromium and websocket-client are installed, the median time from
navigation until the page has drawn its first frame, in headless chromium with software WebGL
(from the file when embedded, else through ``islandkit view``'s server).
"""
from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

import exporters  # noqa: E402
import islandkit  # noqa: E402

READY = ("window.islandViewer && (window.islandViewer.ready || window.islandViewer.error) "
         "&& window.islandViewer.frames > 0")


def draw_seconds(page_path: Path, repeat: int) -> list[float] | None:
    """Seconds from navigation to the first frame, ``repeat`` times; None without chromium."""
    try:
        import websocket  # noqa: F401

        from chromium import Browser, chromium_path
    except ImportError:
        return None
    executable = chromium_path()
    if executable is None:
        return None
    server = None
    url = page_path.as_uri()
    if (page_path.parent / f"{page_path.stem}.viewer.glb").is_file():
        server = subprocess.Popen([sys.executable, "-m", "islandkit", "view", str(page_path), "--no-open"],
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO)
        url = server.stdout.readline().strip()
    try:
        with Browser(executable) as browser:
            times = []
            for _ in range(repeat):
                page = browser.page()
                start = time.perf_counter()
                page.navigate(url)
                page.wait_for(READY, timeout=300)
                times.append(time.perf_counter() - start)
                if page.evaluate("window.islandViewer.error"):
                    raise SystemExit(f"the page failed: {page.evaluate('window.islandViewer.error')}")
                page.close()
            return times
    finally:
        if server is not None:
            server.terminate()
            server.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[5000, 20000], metavar="CELLS")
    parser.add_argument("--preset", default="uplift")
    parser.add_argument("--seed", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="1000 cells, one run")
    args = parser.parse_args()
    sizes, repeat = ([1000], 1) if args.quick else (args.sizes, args.repeat)
    print(f"islandkit {islandkit.__version__}, Python {platform.python_version()}, {platform.machine()}; "
          f"--preset {args.preset} --seed {args.seed}; medians of {repeat} run(s)")
    for cells in sizes:
        island = islandkit.generate(islandkit.IslandConfig().with_preset(args.preset).replace(seed=args.seed,
                                                                                              cells=cells))
        with tempfile.TemporaryDirectory(prefix="bench-html-") as tmp:
            times = []
            for k in range(repeat):
                start = time.perf_counter()
                written = exporters.export(island, "html", Path(tmp) / str(k), "isle")
                times.append(time.perf_counter() - start)
            total = sum(p.stat().st_size for p in written)
            files = ", ".join(f"{p.name} {p.stat().st_size / 1e6:.2f} MB" for p in written)
            drawn = draw_seconds(written[0], repeat)
            browser = f"drawn in {statistics.median(drawn):.2f} s" if drawn else "chromium not installed: no draw time"
            print(f"{cells:>8} cells: write {statistics.median(times):.2f} s; {files}; "
                  f"{total / cells:.0f} bytes a cell; {browser}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
