"""Screenshot an islandkit viewer page (NAME.html) in headless chromium once it has drawn the island.

    python samples/viewer_screenshot.py PAGE.html OUT.png [--fragment 'relief=2&cell=9330'] [--size 1280x800]

Drives Debian's chromium over the DevTools protocol with the tests' client (tests/chromium.py,
needs websocket-client from the test extras) and waits for the page to say it is ready, which
``chromium --screenshot`` cannot (it shoots after a fixed time, loaded or not).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from chromium import Browser, chromium_path  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--fragment", default="", help="the page's #fragment: layer=, relief=, cell=")
    parser.add_argument("--size", default="1280x800", help="viewport WIDTHxHEIGHT")
    args = parser.parse_args()
    executable = chromium_path()
    if executable is None:
        print("viewer_screenshot: chromium is not installed", file=sys.stderr)
        return 1
    width, height = (int(v) for v in args.size.split("x"))
    from PIL import Image

    with Browser(executable, width, height) as browser:
        page = browser.page()
        url = args.page.resolve().as_uri() + (f"#{args.fragment}" if args.fragment else "")
        page.navigate(url)
        page.wait_for("window.islandViewer && (window.islandViewer.ready || window.islandViewer.error) "
                      "&& window.islandViewer.frames > 0", timeout=120)
        error = page.evaluate("window.islandViewer.error")
        if error or page.errors:
            print(f"viewer_screenshot: {error or page.errors}", file=sys.stderr)
            return 1
        Image.fromarray(page.screenshot()).save(args.out, optimize=True)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
