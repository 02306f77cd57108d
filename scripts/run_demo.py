#!/usr/bin/env python
"""Headless demo: Example 1 in MuJoCo, with the summary (and any outputs) written to out/.

Equivalent to ``mjconsensus run example1 --summary out/example1.json`` plus any extra
options given here, which are passed through to the command (e.g. ``--rrd out/example1.rrd``).
"""

import sys

from mjconsensus.cli import main

if __name__ == "__main__":
    sys.exit(main(["run", "example1", "--summary", "out/example1.json", *sys.argv[1:]]))
