"""Run usd-core's ARKit compliance checker on one usdz and print what it found as JSON.

    <python with usd-core 26.5> tests/tools/usd_arkit_check.py FILE.usdz

``UsdUtils.ComplianceChecker(arkit=True)`` is what ``usdchecker --arkit`` ran before usd-core 26.11
(which no longer ships it): the ARKit rules AR Quick Look applies (prim types, shaders, packaging,
up axis). Prints ``{"version": [0, 26, 5], "errors": [...], "failed": [...], "warnings": [...]}``
and exits 0, or 2 on bad usage.
"""
from __future__ import annotations

import json
import sys
import warnings


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: usd_arkit_check.py FILE.usdz", file=sys.stderr)
        return 2
    from pxr import Usd, UsdUtils

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # 26.5 warns that the checker is going away
        checker = UsdUtils.ComplianceChecker(arkit=True)
    checker.CheckCompliance(argv[0])
    print(json.dumps({"version": list(Usd.GetVersion()), "errors": list(checker.GetErrors()),
                      "failed": list(checker.GetFailedChecks()), "warnings": list(checker.GetWarnings())}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
