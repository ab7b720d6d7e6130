"""PNG files written directly: every row "Up"-filtered in numpy, one zlib stream, text chunks; lossless and deterministic.

The writer behind every PNG islandkit makes (the png format's texture, masks, water mask,
heightmap and normal map, the preview, the textures glTF and USD embed). Pillow's encoder tries
all five PNG filters on every row and deflates at level 6; on a 2048 px texture and its six RGBA
mask files that was most of the png format's time. Here every row takes PNG filter 2 ("Up": each
byte minus the byte above it, modulo 256), one vectorised subtraction, and zlib compresses the
filtered rows with a strategy and level measured on the real files (docs/benchmarks.md, "PNG
encoding"):

- :data:`RUNS` (``zlib.Z_RLE``) for images made of flat areas (the texture, the masks, the water
  mask) and for the normal map: after the Up filter they are long runs of one byte, which
  run-length matching finds at the speed of level 1 in files about as small as level 6's;
- level :data:`SMOOTH_LEVEL` with the default strategy for the 16-bit heightmap, whose filtered
  rows are small varying numbers that run-length matching cannot shorten.

The same image and text give the same bytes (no timestamp, fixed zlib parameters); zlib releases
the GIL, so several files encode in parallel threads. Text chunks follow Pillow's rule: ``tEXt``
when the value is Latin-1, else an uncompressed ``iTXt`` (UTF-8).
"""
from __future__ import annotations

import struct
import zlib

import numpy as np

__all__ = ["encode_png", "RUNS", "DEFAULT", "SMOOTH_LEVEL", "RUNS_LEVEL"]

#: zlib strategies by name: run-length matching (distance 1 only) and zlib's default.
RUNS = zlib.Z_RLE
DEFAULT = zlib.Z_DEFAULT_STRATEGY
#: The level given with :data:`RUNS` (zlib's run-length matcher does not look at it beyond 0 / not 0).
RUNS_LEVEL = 1
#: The heightmap's level: size and time of levels 1..9 are in docs/benchmarks.md.
SMOOTH_LEVEL = 4

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# PNG colour types by channel count: gray, gray + alpha, RGB, RGBA.
_COLOUR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))


def text_chunk(key: str, value: str) -> bytes:
    """One text chunk as Pillow's ``PngInfo.add_text`` writes it: ``tEXt`` for Latin-1, else ``iTXt``."""
    k = key.encode("latin-1", "strict")
    try:
        return _chunk(b"tEXt", k + b"\0" + value.encode("latin-1", "strict"))
    except UnicodeEncodeError:
        return _chunk(b"iTXt", k + b"\0\0\0" + b"\0" + b"\0" + value.encode("utf-8", "strict"))


def filtered_rows(image: np.ndarray) -> np.ndarray:
    """The scanlines of ``image`` as a PNG stream before compression: (h, 1 + row bytes) uint8,
    a filter-type byte 2 ("Up") then each byte minus the byte above it (row 0: minus zero)."""
    h = image.shape[0]
    if image.dtype == np.uint16:
        image = image.astype(">u2")  # PNG samples are big-endian
    rows = np.ascontiguousarray(image).view(np.uint8).reshape(h, -1)
    out = np.empty((h, rows.shape[1] + 1), dtype=np.uint8)
    out[:, 0] = 2
    if h:
        out[0, 1:] = rows[0]
        np.subtract(rows[1:], rows[:-1], out=out[1:, 1:])  # uint8 arithmetic wraps: modulo 256
    return out


#: Rows per independently deflated stretch of a run-length stream (:func:`_deflate_runs`); fixed,
#: so the bytes never depend on the machine.
SEGMENT_ROWS = 32
_ADLER = 65521


def _repeats_row_above(image: np.ndarray) -> np.ndarray:
    """(h,) bool: whether each row equals the one above it (row 0: whether it is all zero), i.e.
    whether its Up-filtered bytes are all zero."""
    rows = np.ascontiguousarray(image).view(np.uint8).reshape(image.shape[0], -1)
    same = np.empty(len(rows), dtype=bool)
    same[0] = not rows[0].any()
    same[1:] = ~(rows[1:] != rows[:-1]).any(axis=1)
    return same


def _deflate_runs(raw: np.ndarray, same: np.ndarray, level: int) -> bytes:
    """The zlib stream of ``raw`` ((h, 1 + row bytes) filtered rows) deflated with run-length
    matching, stretch by stretch of :data:`SEGMENT_ROWS` rows, each ended by a full flush.

    Run-length matches reach one byte back, so cutting the stream at full flushes (where the
    deflater forgets its history) costs a few bytes per stretch; in exchange a stretch of rows
    that all repeat the row above (all zero after the Up filter: the sea in a mask, the blank
    rows of the water mask) is deflated once per call and its bytes reused, and its share of the
    Adler-32 checksum computed in closed form. Most of a mask file is such stretches."""
    h, width = raw.shape
    deflate = zlib.compressobj(level, zlib.DEFLATED, -15, 8, RUNS)
    out = [b"\x78\x01"]  # zlib header: deflate, 32 kB window, "fastest" level flags
    a, b = 1, 0  # Adler-32 of the data so far
    blank = None
    for r0 in range(0, h, SEGMENT_ROWS):
        r1 = min(r0 + SEGMENT_ROWS, h)
        if r1 - r0 == SEGMENT_ROWS and same[r0:r1].all():
            if blank is None:
                stretch = zlib.compressobj(level, zlib.DEFLATED, -15, 8, RUNS)
                blank = stretch.compress(memoryview(raw[r0:r1]).cast("B")) + stretch.flush(zlib.Z_FULL_FLUSH)
            out.append(blank)
            # The stretch is SEGMENT_ROWS rows of a filter byte 2 and zeros.
            k, length = SEGMENT_ROWS, SEGMENT_ROWS * width
            a, b = (a + 2 * k) % _ADLER, (b + length * a + 2 * (k * length - width * k * (k - 1) // 2)) % _ADLER
            continue
        chunk = memoryview(raw[r0:r1]).cast("B")
        out.append(deflate.compress(chunk) + deflate.flush(zlib.Z_FULL_FLUSH))
        adler = zlib.adler32(chunk, (b << 16) | a)
        a, b = adler & 0xFFFF, adler >> 16
    out.append(deflate.flush(zlib.Z_FINISH))
    out.append(struct.pack(">I", (b << 16) | a))
    return b"".join(out)


def encode_png(image: np.ndarray, text: dict[str, str] | None = None, *, level: int = RUNS_LEVEL,
               strategy: int = RUNS) -> bytes:
    """``image`` as PNG bytes: IHDR, one text chunk per ``text`` item, one IDAT, IEND.

    Parameters
    ----------
    image : (h, w) or (h, w, c) uint8 or uint16, c in 1..4 (gray, gray + alpha, RGB, RGBA)
    text : key -> value, written in this order
    level : zlib level, 0..9
    strategy : :data:`RUNS` or :data:`DEFAULT` (or another ``zlib.Z_*`` strategy)

    Returns
    -------
    bytes, a complete PNG file
    """
    image = np.asarray(image)
    channels = 1 if image.ndim == 2 else (image.shape[2] if image.ndim == 3 else 0)
    if image.dtype not in (np.uint8, np.uint16) or channels not in _COLOUR_TYPE or 0 in image.shape[:2]:
        raise ValueError(f"encode_png: cannot encode a {image.shape} {image.dtype} array")
    h, w = image.shape[:2]
    depth = 8 * image.dtype.itemsize
    raw = filtered_rows(image)
    if strategy == RUNS:
        data = _deflate_runs(raw, _repeats_row_above(image), level)
    else:
        deflate = zlib.compressobj(level, zlib.DEFLATED, 15, 8, strategy)
        # compress() takes the array's buffer without a copy and runs outside the GIL.
        data = deflate.compress(memoryview(raw).cast("B")) + deflate.flush()
    out = [_SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, _COLOUR_TYPE[channels], 0, 0, 0))]
    out.extend(text_chunk(key, value) for key, value in (text or {}).items())
    out.append(_chunk(b"IDAT", data))
    out.append(_chunk(b"IEND", b""))
    return b"".join(out)
