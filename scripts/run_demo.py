#!/usr/bin/env python
"""Headless demo through the public API: run a scenario (Example 1 in MuJoCo by default) and
write its summary, figure and, if asked, its rerun recording.

Usage: python scripts/run_demo.py [SCENARIO] [--duration S] [--engine mujoco|reference]
                                  [--out FOLDER] [--rrd]

The same as ``mjconsensus run example1 --summary out/example1.json --plot out/example1.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mjconsensus as mc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))  # the first paragraph
    ap.add_argument("scenario", nargs="?", default="example1", help="a shipped name or a scenario .toml file")
    ap.add_argument("--duration", type=float, help="simulated time (default: the scenario's)")
    ap.add_argument("--engine", choices=("mujoco", "reference"), help="default: mujoco for arms, else reference")
    ap.add_argument("--out", type=Path, default=Path("out"), help="folder for the outputs (default out/)")
    ap.add_argument("--rrd", action="store_true", help="also write a rerun recording")
    args = ap.parse_args(argv)

    try:
        scenario = mc.load(args.scenario, duration=args.duration)
    except mc.ScenarioError as e:
        print(f"run_demo: {e}", file=sys.stderr)
        return 2
    result = mc.run(scenario, engine=args.engine)
    s = mc.summary(result)
    print(f"{s['scenario']} on {s['engine']}: {s['status']} at t = {s['time_reached']:g}, spread {s['spread']:.3e}")
    if "final_q_link" in s:
        print("final link angles [rad]:", ", ".join(f"{q:.6f}" for q in s["final_q_link"]))
    args.out.mkdir(parents=True, exist_ok=True)
    written = [
        mc.write_summary(result, args.out / f"{scenario.name}.json"),
        mc.write_figure(result, args.out / f"{scenario.name}.png"),
    ]
    if args.rrd:
        written.append(mc.write_recording(result, args.out / f"{scenario.name}.rrd"))
    for path in written:
        print(f"written: {path}")
    return 0 if s["status"] == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
