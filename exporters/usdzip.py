"""The usdz archive: stored (uncompressed) zip entries with their data aligned to 64 bytes, streamed from files.

A usdz package is a zip file whose entries are stored, not compressed, each entry's data starting
at a multiple of 64 bytes, the root layer first (the USD specification's "Usdz file format";
``Sdf.ZipFileWriter`` writes them). :func:`write_usdz` writes the layout that writer writes, byte
for byte: local headers of version 10, no flags, the fixed date 1980-01-01 00:00 (what an
islandkit usdz always carried, so the archive is the same from run to run), the alignment padding
in an extra field of id ``0x1986``, a central directory of version-made-by 0 and no attributes.
It copies each file in chunks while it computes the CRC-32 (zlib's), instead of the writer's
byte-at-a-time CRC loop over a memory map, which took most of a million-cell usdz export.

Zip32 only, as ``Sdf.ZipFileWriter``: entries and the archive must stay under 4 GiB.
"""
from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

__all__ = ["write_usdz", "ALIGNMENT", "padding_size"]

#: Entry data starts at a multiple of this many bytes (usdz requires 64).
ALIGNMENT = 64
#: The extra-field id of the padding (what ``Sdf.ZipFileWriter`` uses: unreserved).
_PADDING_ID = 0x1986
#: MS-DOS time and date of every entry: 00:00:00 on 1980-01-01, the zip epoch.
_DOS_TIME, _DOS_DATE = 0, (0 << 9) | (1 << 5) | 1
_LOCAL = struct.Struct("<IHHHHHIIIHH")
_CENTRAL = struct.Struct("<IHHHHHHIIIHHHHHII")
_END = struct.Struct("<IHHHHIIH")
_ZIP32 = 0xFFFFFFFF
_CHUNK = 1 << 24
#: Offset of the CRC-32 field in a local file header.
_CRC_AT = 14


def padding_size(offset: int) -> int:
    """Extra-field bytes (4-byte header included) that move data at ``offset`` to the next
    multiple of :data:`ALIGNMENT`: 0 when already aligned, never 1 to 3 (no room for the header)."""
    pad = -offset % ALIGNMENT
    return pad + ALIGNMENT if 0 < pad < 4 else pad


def _padding(size: int) -> bytes:
    return b"" if size == 0 else struct.pack("<HH", _PADDING_ID, size - 4) + bytes(size - 4)


def write_usdz(target: str | Path, members: list[tuple[str | Path, str]]) -> Path:
    """Write the usdz archive ``target`` holding ``members``, ``(file on disk, name in the archive)``
    in order (the root layer first); return ``target``.

    Raises
    ------
    OSError
        When a file cannot be read or the archive written, or an entry or the archive would pass
        the Zip32 limit of 4 GiB.
    """
    target = Path(target)
    records = []
    with open(target, "wb") as out:
        for path, name in members:
            encoded = name.encode("utf-8")
            size = os.path.getsize(path)
            offset = out.tell()
            extra = _padding(padding_size(offset + _LOCAL.size + len(encoded)))
            if size > _ZIP32 or offset > _ZIP32:
                raise OSError(f"{name}: a usdz entry must stay under 4 GiB")
            header = [0x04034B50, 10, 0, 0, _DOS_TIME, _DOS_DATE, 0, size, size, len(encoded), len(extra)]
            out.write(_LOCAL.pack(*header) + encoded + extra)
            crc, copied = 0, 0
            with open(path, "rb") as src:
                buffer = bytearray(min(_CHUNK, max(size, 1)))
                view = memoryview(buffer)
                while (got := src.readinto(buffer)) > 0:
                    crc = zlib.crc32(view[:got], crc)
                    out.write(view[:got])
                    copied += got
            if copied != size:
                raise OSError(f"{path} changed while it was packed")
            end = out.tell()
            out.seek(offset + _CRC_AT)
            out.write(struct.pack("<I", crc))
            out.seek(end)
            records.append((encoded, extra, crc, size, offset))
        start = out.tell()
        for encoded, extra, crc, size, offset in records:
            out.write(_CENTRAL.pack(0x02014B50, 0, 10, 0, 0, _DOS_TIME, _DOS_DATE, crc, size, size,
                                    len(encoded), len(extra), 0, 0, 0, 0, offset) + encoded + extra)
        end = out.tell()
        if end > _ZIP32:
            raise OSError(f"{target.name}: a usdz archive must stay under 4 GiB")
        out.write(_END.pack(0x06054B50, 0, 0, len(records), len(records), end - start, start, 0))
    return target
