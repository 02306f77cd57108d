#!/usr/bin/env python
"""Headless: run Example 1 in MuJoCo and compare it with the exact reference at several dt.

Usage: python scripts/compare_reference.py [--duration S] [--dt S ...] [--json PATH]
       python scripts/compare_reference.py --observer [FILE] [--duration S] [--dt S ...] [--json PATH]

``--observer``: the output-feedback case of docs/robots.md instead (default FILE:
examples/robots/output_feedback.toml): MuJoCo's arms and observers against the reference ODE
(DOP853), with the consensus value, the time to agreement and the largest difference.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import mjconsensus as mc
from mjconsensus.outputs.summary import AGREEMENT_TOL_RAD
from mjconsensus.scenarios import examples as scenarios
from mjconsensus.simulation import reference
from mjconsensus.simulation.mujoco_engine import simulate_mujoco
from mjconsensus.simulation.trajectory import time_to_agreement

OUTPUT_FEEDBACK = Path(__file__).resolve().parents[1] / "examples" / "robots" / "output_feedback.toml"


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


def compare_observers(path: Path, duration: float | None, dts: list[float]) -> list[dict]:
    """The arms with link-angle observers: MuJoCo at each dt against one reference run (DOP853)."""
    sc = mc.load(path, duration=duration)
    t0 = time.perf_counter()
    ref = reference.simulate(sc, dt=min(dts))
    ref_wall = time.perf_counter() - t0
    rows = []
    for dt in dts:
        t0 = time.perf_counter()
        traj, warnings = simulate_mujoco(sc, dt=dt)
        wall = time.perf_counter() - t0
        every = int(round(dt / min(dts)))
        r = ref.joints[::every]
        err = np.abs(traj.joints - r)
        est = np.abs(traj.estimates - ref.estimates[::every])
        rows.append(
            {
                "scenario": sc.name,
                "dt": dt,
                "duration": sc.duration,
                "status": traj.status,
                "wall_time_s": wall,
                "reference_wall_time_s": ref_wall,
                "max_err_q_link_rad": float(err[:, :, 0].max()),
                "max_err_q_rotor_rad": float(err[:, :, 2].max()),
                "max_err_estimate": float(est.max()),
                "final_err_rad": float(err[-1][:, [0, 2]].max()),
                "consensus_q_link_mujoco": float(traj.joints[-1, :, 0].mean()),
                "consensus_q_link_reference": float(r[-1, :, 0].mean()),
                "final_link_spread_mujoco": float(np.ptp(traj.joints[-1, :, 0])),
                "time_to_agreement_mujoco_s": time_to_agreement(traj.times, traj.joints[:, :, 0], AGREEMENT_TOL_RAD),
                "time_to_agreement_reference_s": time_to_agreement(ref.times[::every], r[:, :, 0], AGREEMENT_TOL_RAD),
                "mujoco_warnings": {k: v for k, v in warnings.items() if v},
            }
        )
    return rows


def _print_observer_rows(rows: list[dict]) -> None:
    r0 = rows[0]
    print(
        f"{r0['scenario']}: consensus link angle {r0['consensus_q_link_reference']:.9g} rad (reference), "
        f"time to agreement (spread < {AGREEMENT_TOL_RAD:g} rad) {r0['time_to_agreement_reference_s']} s; "
        f"reference {r0['reference_wall_time_s']:.1f} s wall"
    )
    print(
        f"{'dt [s]':>8} {'max q_link err':>15} {'max q_rotor err':>16} {'max est err':>12} {'final err':>10} "
        f"{'consensus (MuJoCo)':>19} {'agreement [s]':>14} {'wall [s]':>9}"
    )
    for r in rows:
        print(
            f"{r['dt']:8.5f} {r['max_err_q_link_rad']:15.3e} {r['max_err_q_rotor_rad']:16.3e} "
            f"{r['max_err_estimate']:12.3e} {r['final_err_rad']:10.3e} {r['consensus_q_link_mujoco']:19.9g} "
            f"{r['time_to_agreement_mujoco_s']!s:>14} {r['wall_time_s']:9.2f}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, help="simulated seconds (default: 60, or the observer file's)")
    ap.add_argument(
        "--dt", type=float, nargs="+", help="time steps (default: 0.004 0.002 0.001, observers: 0.001 0.0005)"
    )
    ap.add_argument("--json", help="write the rows as JSON")
    ap.add_argument(
        "--observer",
        nargs="?",
        const=str(OUTPUT_FEEDBACK),
        metavar="FILE",
        help="compare the output-feedback case (arms with link-angle observers) of this scenario file",
    )
    args = ap.parse_args(argv)
    if args.observer:
        rows = compare_observers(Path(args.observer), args.duration, args.dt or [0.001, 0.0005])
        _print_observer_rows(rows)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(rows, f, indent=2)
        return 0
    rows = [compare(args.duration or 60.0, dt) for dt in args.dt or [0.004, 0.002, 0.001]]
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
