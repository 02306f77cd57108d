#!/usr/bin/env python
"""Headless, public API only: Example 1 in MuJoCo against the exact reference at several dt.

Usage: python scripts/compare_reference.py [--duration S] [--dt S ...] [--json PATH] [--plot FIG]

RK4 is fourth order: halving dt divides the largest difference by about 16. ``--plot FIG``
also draws, with ``mjconsensus compare``, the difference per arm against time on a log scale
for every integrator MuJoCo offers at these dt, and the largest difference against dt.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

import mjconsensus as mc


def compare(scenario: mc.RobotScenario) -> dict:
    """MuJoCo against the exact reference for one robot scenario (the ideal, state-feedback case)."""
    mujoco_run = mc.run(scenario, engine="mujoco")
    reference_run = mc.run(scenario, engine="reference")
    err = np.abs(mujoco_run.trajectory.joints - reference_run.trajectory.joints)
    return {
        "dt": scenario.dt,
        "duration": scenario.duration,
        "status": mujoco_run.trajectory.status,
        "wall_time_s": mujoco_run.wall_time_s,
        "max_err_q_link_rad": float(err[:, :, 0].max()),
        "max_err_q_rotor_rad": float(err[:, :, 2].max()),
        "final_err_rad": float(err[-1][:, [0, 2]].max()),
        "final_q_link": mujoco_run.trajectory.joints[-1, :, 0].tolist(),
        "final_q_rotor": mujoco_run.trajectory.joints[-1, :, 2].tolist(),
        "mujoco_warnings": {k: v for k, v in (mujoco_run.mujoco_warnings or {}).items() if v},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--dt", type=float, nargs="+", default=[0.004, 0.002, 0.001])
    ap.add_argument("--json", help="write the rows as JSON")
    ap.add_argument("--plot", metavar="FIG", help="draw every integrator at these dt (mjconsensus compare --plot)")
    args = ap.parse_args(argv)
    rows = [compare(mc.example1(duration=args.duration, dt=dt)) for dt in args.dt]
    print(f"{'dt [s]':>8} {'max q_link err':>18} {'max q_rotor err':>18} {'final err':>11} {'wall [s]':>9}")
    for r in rows:
        print(
            f"{r['dt']:8.4f} {r['max_err_q_link_rad']:18.3e} {r['max_err_q_rotor_rad']:18.3e} "
            f"{r['final_err_rad']:11.3e} {r['wall_time_s']:9.2f}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    if args.plot:
        from mjconsensus.cli import main as command

        dts = [str(dt) for dt in args.dt]
        return command(["compare", "--duration", str(args.duration), "--dt", *dts, "--plot", args.plot, "--quiet"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
