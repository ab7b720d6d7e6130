"""``python -m islandkit``: the same command as ``islandkit``."""
import sys

from .cli import main

sys.exit(main())
