"""The batch's closing outputs: ``summary.csv`` (one row per manifest island) and ``contact_sheet.png`` (a thumbnail per ok island).

Both are rewritten atomically at the end of a run, and only when their bytes change.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from .errors import CONTACT_SHEET_MAX, CONTACT_SHEET_NAME, SUMMARY_NAME, THUMB_PX, THUMBS_DIR
from .manifest import _write_atomic

__all__ = ["_summary_table", "_write_summary_csv", "_write_contact_sheet"]


def _summary_table(rows: dict[tuple[int, str], dict]) -> tuple[list[str], list[list]]:
    """The header and the rows of ``summary.csv`` (and of ``index.html``): one row per island, by
    seed and name; the summary fields are every field any island has, in first-seen order."""
    fields: dict[str, None] = {}
    for key in sorted(rows):
        for field in (rows[key].get("summary") or {}):
            fields.setdefault(field)
    header = ["seed", "name", "status", "error", "reason", "seconds", "peak_rss_bytes", "files", *fields]
    body = []
    for key in sorted(rows):
        row = rows[key]
        summ = row.get("summary") or {}
        body.append([row["seed"], row["name"], row["status"], row.get("error") or "", row.get("reason") or "",
                     "" if row.get("seconds") is None else row["seconds"],
                     "" if row.get("peak_rss_bytes") is None else row["peak_rss_bytes"],
                     len(row.get("files") or []), *("" if summ.get(f) is None else summ[f] for f in fields)])
    return header, body


def _write_summary_csv(out: Path, rows: dict[tuple[int, str], dict]) -> None:
    header, body = _summary_table(rows)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(body)
    _write_atomic(out / SUMMARY_NAME, buf.getvalue().encode("utf-8"))


def _write_contact_sheet(out: Path, rows: list[dict], from_png: bool) -> None:
    from PIL import Image, ImageDraw

    chosen = [r for r in rows if r["status"] == "ok"][:CONTACT_SHEET_MAX]
    if not chosen:
        return
    label_h = 14
    columns = max(1, math.ceil(math.sqrt(len(chosen))))
    lines = math.ceil(len(chosen) / columns)
    cell_w, cell_h = THUMB_PX + 4, THUMB_PX + label_h + 4
    sheet = Image.new("RGB", (columns * cell_w, lines * cell_h), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for index, row in enumerate(chosen):
        source = out / f"{row['name']}.png" if from_png else out / THUMBS_DIR / f"{row['name']}.png"
        x, y = (index % columns) * cell_w + 2, (index // columns) * cell_h + 2
        try:
            with Image.open(source) as image:
                thumb = image.convert("RGB").resize((THUMB_PX, THUMB_PX), Image.Resampling.LANCZOS)
        except OSError:
            continue
        sheet.paste(thumb, (x, y))
        draw.text((x + 2, y + THUMB_PX + 1), f"seed {row['seed']}", fill=(0, 0, 0))
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    _write_atomic(out / CONTACT_SHEET_NAME, buf.getvalue())
