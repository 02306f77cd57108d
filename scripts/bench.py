#!/usr/bin/env python
"""Benchmark: raw MuJoCo physics vs the controlled run, recording, reference and N-arm scaling.

The benchmark is a command, not part of the Python API: this script is ``mjconsensus bench``;
e.g. ``python scripts/bench.py --json out/bench.json`` (docs/performance.md).
"""

import sys

from mjconsensus.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
