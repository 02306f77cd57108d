#!/usr/bin/env python
"""Make the figures in docs/ from runs of the shipped scenarios, through the public API.

Usage: python scripts/make_docs_figures.py [--out docs] [--duration S]

docs/example1.png: Example 1 in MuJoCo (RK4, dt = 1 ms, 60 s), the paper's Fig. 3.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mjconsensus as mc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs")
    ap.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's 60 s)")
    args = ap.parse_args(argv)
    result = mc.run("example1", duration=args.duration)
    print(f"example1 on {result.engine}: {result.trajectory.status}, spread {mc.summary(result)['spread_q_link']:.2e}")
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"written: {mc.write_figure(result, args.out / 'example1.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
