"""The limits every setting is checked against: cell counts, seeds and config file sizes, with why each is what it is."""
from __future__ import annotations

__all__ = ["MIN_CELLS", "MAX_CELLS", "PEAK_BYTES_PER_CELL", "MAX_SEED", "MAX_TOML_BYTES", "MIN_CANVAS"]

#: Fewer cells than this cannot hold a coast, an interior and a sea around it.
MIN_CELLS = 16
#: More than this does not fit the memory budget of one process (see PEAK_BYTES_PER_CELL).
MAX_CELLS = 5_000_000
#: Peak memory of generating and exporting every format, per cell (benchmarks/bench_export.py
#: measured about 3 kB at 1,000,000 cells); used to refuse impossible requests up front.
PEAK_BYTES_PER_CELL = 3_000
#: Largest seed accepted: 2**53 - 1, the largest integer every JSON reader keeps exactly (JavaScript
#: numbers are doubles), so the seed a file records is the seed that made it, in any consumer.
MAX_SEED = 2**53 - 1
#: Upper bound of the file size read by :meth:`islandkit.IslandConfig.from_toml`: configs are a few
#: hundred bytes (every setting of every group with a comment each is under 20 kB), and tomllib
#: takes minutes over a pathological file of a few hundred kB (one 100,000-part dotted key).
MAX_TOML_BYTES = 64 * 1024
#: Smallest canvas side, in canvas units (1 unit is meters_per_unit metres in 3D files). A sanity
#: bound far above what breaks: cell areas are squares of lengths, and below about 1e-150 units
#: they underflow and Qhull refuses to scale the points (measured at 100 and 5000 cells).
MIN_CANVAS = 1e-3
