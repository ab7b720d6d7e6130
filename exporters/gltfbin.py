"""glTF's binary encoding: the GLB container, the binary buffer and its accessors, and quantized values.

Not a format: :mod:`exporters.gltf` assembles the document (scene, nodes, meshes, materials) and
hands this module the arrays to store.

- :func:`write_glb` / :func:`glb_bytes`: a GLB file, a 12-byte header, the JSON chunk padded with
  spaces and the BIN chunk padded with zeros (glTF 2.0, GLB File Format Specification);
- :class:`GltfBuffer`: the binary buffer under construction, every bufferView on a 4-byte
  boundary; pieces are converted to their stored type chunk by chunk as they are written, never
  held as a second copy of a mesh;
- :func:`snorm`, :func:`unorm`, :func:`centred`, :func:`unit_rows`, :func:`quantized_rows`: the
  conversions of KHR_mesh_quantization (normalised integers) and of normals.
"""
from __future__ import annotations

import json
import struct

import numpy as np

__all__ = [
    "write_glb", "glb_bytes", "json_text", "GltfBuffer", "FLOAT", "UNSIGNED_INT", "BYTE", "SHORT", "UNSIGNED_SHORT",
    "ARRAY_BUFFER", "ELEMENT_ARRAY_BUFFER", "unit_rows", "quantized_rows", "snorm", "unorm", "centred",
]

#: Accessor component types and bufferView targets (glTF 2.0, 5.1.3 and 5.11.4).
FLOAT, UNSIGNED_INT = 5126, 5125
BYTE, SHORT, UNSIGNED_SHORT = 5120, 5122, 5123
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
#: The GLB header's magic and version, and its chunk types.
_GLB_MAGIC, _GLB_VERSION = 0x46546C67, 2
_CHUNK_JSON, _CHUNK_BIN = 0x4E4F534A, 0x004E4942


def write_glb(fh, doc: dict, buffer: GltfBuffer) -> None:
    """Write a GLB container to the binary file ``fh``: 12-byte header, JSON chunk padded with
    spaces, BIN chunk padded with zeros. The buffer goes out piece by piece, never joined in
    memory (a million-cell island's buffer is over a gigabyte)."""
    text = json_text(doc).encode("utf-8")
    text += b" " * (-len(text) % 4)
    length = len(buffer)
    pad = -length % 4
    total = 12 + 8 + len(text) + 8 + length + pad
    fh.write(struct.pack("<III", _GLB_MAGIC, _GLB_VERSION, total))
    fh.write(struct.pack("<II", len(text), _CHUNK_JSON))
    fh.write(text)
    fh.write(struct.pack("<II", length + pad, _CHUNK_BIN))
    buffer.write_to(fh)
    fh.write(b"\0" * pad)


def glb_bytes(doc: dict, buffer: GltfBuffer) -> bytes:
    """The GLB container of :func:`write_glb` as bytes (for small assets and tests)."""
    import io

    out = io.BytesIO()
    write_glb(out, doc, buffer)
    return out.getvalue()


def json_text(doc: dict) -> str:
    """The document as compact JSON text (what the GLB's JSON chunk and a ``.gltf`` file hold)."""
    # allow_nan=False: a NaN would make invalid JSON; better to fail loudly here.
    return json.dumps(doc, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


#: Rows converted at a time when an array piece is written (bounded working memory: a few tens of MB).
_ROW_CHUNK = 1 << 20


class _Converted:
    """An array piece stored as ``dtype``, converted (and optionally transformed) chunk by chunk
    when it is written, so the buffer never holds a converted copy of a mesh array."""

    def __init__(self, source: np.ndarray, dtype, transform=None) -> None:
        self.source = source
        self.dtype = np.dtype(dtype)
        self.transform = transform
        width = int(np.prod(source.shape[1:], dtype=np.int64))
        self.nbytes = len(source) * width * self.dtype.itemsize

    def __len__(self) -> int:
        return len(self.source)

    def chunks(self):
        for lo in range(0, len(self.source), _ROW_CHUNK):
            part = self.source[lo : lo + _ROW_CHUNK]
            if self.transform is not None:
                part = self.transform(part)
            yield np.ascontiguousarray(part, dtype=self.dtype)


class GltfBuffer:
    """The binary buffer under construction: every piece starts on a 4-byte boundary.

    Pieces are kept as they are (bytes, arrays already in their stored dtype, or arrays to be
    converted) and written out one by one by :meth:`write_to`; conversions to the stored dtype
    (float64 to float32, int64 to uint32, ...) happen chunk by chunk while writing, so a
    million-cell mesh adds tens of MB, not a second copy of itself.
    """

    def __init__(self) -> None:
        self._parts: list = []
        self._length = 0

    def __len__(self) -> int:
        return self._length

    def view(self, doc: dict, data, target: int | None = None) -> int:
        """Append ``data`` (bytes, or a C-contiguous array) as a bufferView; returns its index."""
        size = data.nbytes if isinstance(data, (np.ndarray, _Converted)) else len(data)
        pad = -self._length % 4
        if pad:
            self._parts.append(b"\0" * pad)
            self._length += pad
        entry = {"buffer": 0, "byteOffset": self._length, "byteLength": size}
        if target is not None:
            entry["target"] = target
        self._parts.append(data)
        self._length += size
        doc["bufferViews"].append(entry)
        return len(doc["bufferViews"]) - 1

    def write_to(self, fh) -> None:
        for part in self._parts:
            if isinstance(part, _Converted):
                for chunk in part.chunks():
                    fh.write(memoryview(chunk).cast("B"))
            elif isinstance(part, np.ndarray):
                fh.write(memoryview(part).cast("B"))
            else:
                fh.write(part)

    def bytes(self) -> bytes:
        import io

        out = io.BytesIO()
        self.write_to(out)
        return out.getvalue()

    def index16_accessor(self, doc: dict, indices: np.ndarray) -> int:
        """An UNSIGNED_SHORT index accessor of ``indices`` (every value below 65535)."""
        data = np.ascontiguousarray(indices, dtype=np.uint16)
        doc["accessors"].append({"bufferView": self.view(doc, data, ELEMENT_ARRAY_BUFFER), "componentType": UNSIGNED_SHORT,
                                 "count": len(data), "type": "SCALAR"})
        return len(doc["accessors"]) - 1

    def accessor(self, doc: dict, array: np.ndarray, component: int, kind: str, target: int,
                 bounds: bool = False, transform=None) -> int:
        """An accessor of ``array`` stored as float32 (``FLOAT``) or uint32; ``transform``, if
        given, maps a chunk of rows of ``array`` to the values to store (row by row)."""
        dtype = np.dtype(np.float32 if component == FLOAT else np.uint32)
        if not hasattr(array, "shape"):  # anything with shape, dtype and row slices is taken as is
            array = np.asarray(array)
        if (transform is None and isinstance(array, np.ndarray) and array.dtype == dtype
                and array.flags.c_contiguous):
            data = array
        else:
            data = _Converted(array, dtype, transform)
        entry = {"bufferView": self.view(doc, data, target), "componentType": component,
                 "count": len(data), "type": kind}
        if bounds:
            # min/max of the float32 values actually stored, which the validator compares exactly.
            chunks = data.chunks() if isinstance(data, _Converted) else [data]
            lo = hi = None
            for chunk in chunks:
                if len(chunk) == 0:
                    continue
                c_lo, c_hi = chunk.min(axis=0), chunk.max(axis=0)
                lo = c_lo if lo is None else np.minimum(lo, c_lo)
                hi = c_hi if hi is None else np.maximum(hi, c_hi)
            entry["min"] = [float(v) for v in lo]
            entry["max"] = [float(v) for v in hi]
        doc["accessors"].append(entry)
        return len(doc["accessors"]) - 1


def unit_rows(normals: np.ndarray) -> np.ndarray:
    """Every row scaled to unit length (NORMAL must be unit: the validator checks)."""
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def quantized_rows(source, width: int, dtype, convert) -> np.ndarray:
    """(len(source), width) ``dtype`` filled a chunk of rows at a time with ``convert(rows)``."""
    out = np.zeros((len(source), width), dtype=dtype)
    for lo in range(0, len(source), _ROW_CHUNK):
        part = np.asarray(source[lo : lo + _ROW_CHUNK], dtype=np.float64)
        values = convert(part)
        out[lo : lo + len(part), : values.shape[1]] = values
    return out


def snorm(values: np.ndarray, bits: int) -> np.ndarray:
    """Values in [-1, 1] as normalised signed ``bits``-bit integers (still float: rounded, clipped)."""
    top = 2 ** (bits - 1) - 1
    out = values * top  # one new array, rounded and clipped in place
    np.rint(out, out=out)
    return np.clip(out, -top, top, out=out)


def unorm(values: np.ndarray, bits: int) -> np.ndarray:
    """Values in [0, 1] as normalised unsigned ``bits``-bit integers (still float: rounded, clipped)."""
    top = 2**bits - 1
    out = values * top
    np.rint(out, out=out)
    return np.clip(out, 0, top, out=out)


def centred(rows: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """``(rows - centre) / half`` in one new array."""
    out = rows - centre
    out /= half
    return out

