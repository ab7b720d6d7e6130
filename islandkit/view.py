"""``islandkit view``: serve a folder of islandkit pages on 127.0.0.1 and open one in the browser.

A page opened from ``file://`` cannot read the files beside it (Chromium refuses ``fetch`` of
file URLs), so the viewer page of a large island (``NAME.html`` with ``NAME.viewer.glb`` beside
it) and the batch's ``index.html`` are best opened through a local server: this one is Python's
``http.server`` bound to the loopback address only, on a free port, serving one folder read-only
until Ctrl-C.
"""
from __future__ import annotations

import functools
import sys
import webbrowser
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import quote

__all__ = ["page_of", "make_server", "serve"]

HOST = "127.0.0.1"


class ViewError(ValueError):
    """A path ``islandkit view`` cannot show (exit 2)."""


def page_of(path: str | Path) -> tuple[Path, str]:
    """The folder to serve and the page in it to open (relative, ``""`` for the folder's listing).

    A file is served from its folder; a folder opens its ``index.html``, else its only ``.html``
    page, else its listing.
    """
    p = Path(path)
    if p.is_file():
        return p.resolve().parent, p.name
    if p.is_dir():
        folder = p.resolve()
        if (folder / "index.html").is_file():
            return folder, "index.html"
        pages = sorted(q.name for q in folder.glob("*.html") if q.is_file())
        return folder, pages[0] if len(pages) == 1 else ""
    raise ViewError(f"{str(path)!r}: no such file or folder (give an islandkit page, NAME.html, or its folder)")


class _Handler(SimpleHTTPRequestHandler):
    """Static files, quietly, with glTF's media type, never cached (pages are rewritten in place)."""

    extensions_map = {**SimpleHTTPRequestHandler.extensions_map, ".glb": "model/gltf-binary",
                      ".gltf": "model/gltf+json", ".bin": "application/octet-stream"}

    def end_headers(self) -> None:
        self.send_header("Cache-Control", "no-store")
        super().end_headers()

    def log_message(self, format: str, *args) -> None:  # noqa: A002 - http.server's name
        pass


def make_server(folder: Path, port: int = 0) -> ThreadingHTTPServer:
    """A server of ``folder`` on 127.0.0.1 (``port`` 0: a free one); call ``serve_forever``."""
    handler = functools.partial(_Handler, directory=str(folder))
    return ThreadingHTTPServer((HOST, port), handler)


def serve(path: str | Path, *, open_browser: bool = True, port: int = 0, out=None) -> int:
    """Serve the folder of ``path`` and open its page; print the page's URL; return 0 at Ctrl-C."""
    out = sys.stdout if out is None else out
    folder, page = page_of(path)
    try:
        server = make_server(folder, port)
    except OSError as exc:
        raise ViewError(f"cannot listen on {HOST}:{port}: {exc.strerror or exc}") from None
    url = f"http://{HOST}:{server.server_address[1]}/{quote(page)}"
    print(url, file=out, flush=True)
    print(f"islandkit: serving {folder} at http://{HOST}:{server.server_address[1]}/ (Ctrl-C stops)",
          file=sys.stderr, flush=True)
    if open_browser:
        webbrowser.open(url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0
