"""The batch's ``index.html``: a thumbnail of every island beside its ``summary.csv`` columns, sortable, linking to its viewer page.

One self-contained page (its style and its few lines of sorting script inline, no network):
a row per island of the manifest, in the order and with the columns of ``summary.csv``
(:func:`~islandkit.batch.outputs._summary_table`), after a thumbnail. Clicking a column's header
sorts by it (numbers as numbers, blanks last; again for the reverse order). An ok island's
thumbnail and name link to its ``NAME.html`` when the batch wrote the ``html`` format. The
thumbnail is the image the batch has: ``NAME.png`` when ``png`` is a format, else the hidden
``.islandkit-thumbs/NAME.png``. Rewritten atomically at the end of a run, only when its bytes change.
"""
from __future__ import annotations

from html import escape
from pathlib import Path
from urllib.parse import quote

from .errors import INDEX_NAME, THUMB_PX, THUMBS_DIR
from .manifest import _write_atomic
from .outputs import _summary_table

__all__ = ["_write_index_html", "index_html"]

_STYLE = """
body { margin: 16px; font: 13px/1.35 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #1d2430; }
h1 { font-size: 18px; margin: 0 0 4px; }
p { margin: 0 0 10px; color: #5a6473; }
.wrap { overflow-x: auto; }
table { border-collapse: collapse; }
th, td { padding: 3px 8px; border-bottom: 1px solid #e3e7ee; text-align: right; white-space: nowrap; }
th { position: sticky; top: 0; background: #f3f5f9; cursor: pointer; user-select: none; }
th.sorted-asc::after { content: " \\25B2"; } th.sorted-desc::after { content: " \\25BC"; }
td.text { text-align: left; }
td.thumb { padding: 2px; }
td.thumb img { display: block; width: %(px)dpx; height: %(px)dpx; image-rendering: auto; }
tr.failed td { background: #fdf0ef; } tr.skipped td { color: #8a93a0; }
""" % {"px": THUMB_PX // 2}

_SCRIPT = """
(function () {
  'use strict';
  const table = document.getElementById('islands');
  const body = table.tBodies[0];
  const headers = Array.from(table.tHead.rows[0].cells);
  function key(cell) {
    const text = cell ? cell.textContent.trim() : '';
    if (text === '') return { blank: true };
    const n = Number(text);
    return Number.isFinite(n) ? { n } : { s: text };
  }
  function compare(a, b) {
    if (a.blank || b.blank) return (a.blank ? 1 : 0) - (b.blank ? 1 : 0);
    if (a.n !== undefined && b.n !== undefined) return a.n - b.n;
    if (a.n !== undefined) return -1;
    if (b.n !== undefined) return 1;
    return a.s < b.s ? -1 : a.s > b.s ? 1 : 0;
  }
  function sortBy(index, descending) {
    const rows = Array.from(body.rows).map((row, i) => ({ row, i, k: key(row.cells[index]) }));
    rows.sort((x, y) => {
      let c = compare(x.k, y.k);
      if (descending && !(x.k.blank || y.k.blank)) c = -c;
      return c || x.i - y.i;
    });
    for (const r of rows) body.appendChild(r.row);
    headers.forEach((h, i) => {
      h.classList.toggle('sorted-asc', i === index && !descending);
      h.classList.toggle('sorted-desc', i === index && descending);
    });
  }
  headers.forEach((h, i) => {
    if (h.dataset.sortable === undefined) return;
    h.addEventListener('click', () => sortBy(i, h.classList.contains('sorted-asc')));
  });
  window.islandIndex = { sortBy, ready: true };
})();
"""


def _href(file_name: str) -> str:
    """A file beside the page as a relative URI reference: percent-encoded, so no name is read as a scheme."""
    return quote(file_name, safe="")


def _thumbnail(out: Path, name: str, from_png: bool) -> str | None:
    """The relative URI of ``name``'s thumbnail, or None when the batch has none."""
    if from_png:
        return _href(f"{name}.png") if (out / f"{name}.png").is_file() else None
    if (out / THUMBS_DIR / f"{name}.png").is_file():
        return f"{THUMBS_DIR}/{_href(name + '.png')}"
    return None


def index_html(out: Path, rows: dict[tuple[int, str], dict], formats: list[str]) -> str:
    """The text of ``index.html`` for the manifest ``rows`` of the batch folder ``out``."""
    header, body = _summary_table(rows)
    from_png, pages = "png" in formats, "html" in formats
    statuses = {(r["seed"], r["name"]): r["status"] for r in rows.values()}
    lines = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             "<title>islandkit batch</title>", '<link rel="icon" href="data:,">', f"<style>{_STYLE}</style>", "</head>", "<body>",
             "<h1>islandkit batch</h1>",
             f"<p>{len(body)} island{'s' if len(body) != 1 else ''}; the columns of summary.csv. "
             "Click a column&#39;s header to sort by it"
             f"{', a thumbnail or a name to open its 3D page' if pages else ''}.</p>",
             '<div class="wrap"><table id="islands">', "<thead><tr><th>island</th>"
             + "".join(f'<th data-sortable data-column="{escape(h)}">{escape(h)}</th>' for h in header)
             + "</tr></thead>", "<tbody>"]
    for values in body:
        seed, name, status = values[0], values[1], values[2]
        ok = statuses.get((seed, name)) == "ok"
        page = _href(f"{name}.html") if pages and ok else None
        thumb = _thumbnail(out, name, from_png) if ok else None
        image = f'<img src="{escape(thumb)}" alt="{escape(name)}" loading="lazy">' if thumb else ""
        if page and image:
            image = f'<a href="{escape(page)}">{image}</a>'
        cells = [f'<td class="thumb">{image}</td>']
        for column, value in zip(header, values):
            text = escape(str(value))
            if column == "name" and page:
                text = f'<a href="{escape(page)}">{text}</a>'
            numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
            cells.append(f"<td>{text}</td>" if numeric else f'<td class="text">{text}</td>')
        lines.append(f'<tr class="{escape(str(status))}" data-seed="{seed}">' + "".join(cells) + "</tr>")
    lines += ["</tbody></table></div>", f"<script>{_SCRIPT}</script>", "</body>", "</html>", ""]
    return "\n".join(lines)


def _write_index_html(out: Path, rows: dict[tuple[int, str], dict], formats: list[str]) -> None:
    _write_atomic(out / INDEX_NAME, index_html(out, rows, formats).encode("utf-8"))
