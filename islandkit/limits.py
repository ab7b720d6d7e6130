"""The limits every setting is checked against: cell counts, seeds and config file sizes, with why each is what it is."""
from __future__ import annotations

__all__ = ["MIN_CELLS", "MAX_CELLS", "PEAK_BYTES_PER_CELL", "MAX_SEED", "MAX_TOML_BYTES"]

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
#: Upper bound of the file size read by :meth:`islandkit.IslandConfig.from_toml`; configs are a few hundred bytes.
MAX_TOML_BYTES = 1_000_000
