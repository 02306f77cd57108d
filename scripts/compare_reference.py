#!/usr/bin/env python
"""Headless: Example 1 (or another robot scenario) in MuJoCo against the exact reference.

Every integrator MuJoCo offers at several time steps; prints the largest link-angle
difference per case and each integrator's observed order, and with ``--plot FIG`` draws the
difference per arm against time on a log scale (RK4's fourth order shows in the last panel).
The same as ``mjconsensus compare``; e.g.::

    python scripts/compare_reference.py --plot docs/mujoco-vs-reference.png
"""

from __future__ import annotations

import sys

from mjconsensus.cli import main

if __name__ == "__main__":
    sys.exit(main(["compare", *sys.argv[1:]]))
