#!/usr/bin/env python
"""Headless: run Example 1 in MuJoCo and compare it with the exact reference at several dt.

Usage: python scripts/compare_reference.py [--duration S] [--dt S ...] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from mjconsensus import reference, scenarios
from mjconsensus.simulation.mujoco_engine import simulate_mujoco


def compare(duration: float, dt: float) -> dict:
    sc = scenarios.example1(duration=duration, dt=dt)
    t0 = time.perf_counter()
    traj, warnings = simulate_mujoco(sc)
    wall = time.perf_counter() - t0
    ref = reference.simulate(sc)
    err = np.abs(traj.joints - ref.joints)
    return {
        "dt": dt,
        "duration": duration,
        "status": traj.status,
        "wall_time_s": wall,
        "max_err_q_link_rad": float(err[:, :, 0].max()),
        "max_err_q_rotor_rad": float(err[:, :, 2].max()),
        "final_err_rad": float(err[-1][:, [0, 2]].max()),
        "final_q_link": traj.joints[-1, :, 0].tolist(),
        "final_q_rotor": traj.joints[-1, :, 2].tolist(),
        "mujoco_warnings": {k: v for k, v in warnings.items() if v},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--dt", type=float, nargs="+", default=[0.004, 0.002, 0.001])
    ap.add_argument("--json", help="write the rows as JSON")
    args = ap.parse_args(argv)
    rows = [compare(args.duration, dt) for dt in args.dt]
    print(f"{'dt [s]':>8} {'max q_link err':>18} {'max q_rotor err':>18} {'final err':>11} {'wall [s]':>9}")
    for r in rows:
        print(
            f"{r['dt']:8.4f} {r['max_err_q_link_rad']:18.3e} {r['max_err_q_rotor_rad']:18.3e} "
            f"{r['final_err_rad']:11.3e} {r['wall_time_s']:9.2f}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
