#!/usr/bin/env python
"""Headless, public API only: Example 1 in MuJoCo against the exact reference at several dt.

Usage: python scripts/compare_reference.py [--duration S] [--dt S ...] [--json PATH] [--plot FIG]
       python scripts/compare_reference.py --observer [FILE] [--duration S] [--dt S ...] [--json PATH]

RK4 is fourth order: halving dt divides the largest difference by about 16. ``--plot FIG``
also draws, with ``mjconsensus compare``, the difference per arm against time on a log scale
for every integrator MuJoCo offers at these dt, and the largest difference against dt.

``--observer``: the output-feedback case of docs/robots.md instead (default FILE:
examples/robots/output_feedback.toml): the arms and their link-angle observers in MuJoCo against the
reference engine's ODE of arms and observers (DOP853), with the consensus value, the time to agreement
and the largest differences.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import mjconsensus as mc

OUTPUT_FEEDBACK = Path(__file__).resolve().parents[1] / "examples" / "robots" / "output_feedback.toml"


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


def compare_observers(path: Path, duration: float | None, dts: list[float]) -> list[dict]:
    """Arms with link-angle observers: MuJoCo at each dt against one reference run at the smallest dt."""
    finest = min(dts)
    ref = mc.run(mc.load(path, duration=duration, dt=finest), engine="reference")
    ref_summary = mc.summary(ref)
    rows = []
    for dt in dts:
        res = mc.run(mc.load(path, duration=duration, dt=dt), engine="mujoco")
        s = mc.summary(res)
        every = int(round(dt / finest))
        r = ref.trajectory.joints[::every]
        err = np.abs(res.trajectory.joints - r)
        est = np.abs(res.trajectory.estimates - ref.trajectory.estimates[::every])
        rows.append(
            {
                "scenario": res.scenario.name,
                "dt": dt,
                "duration": res.duration,
                "status": res.trajectory.status,
                "wall_time_s": res.wall_time_s,
                "reference_wall_time_s": ref.wall_time_s,
                "max_err_q_link_rad": float(err[:, :, 0].max()),
                "max_err_q_rotor_rad": float(err[:, :, 2].max()),
                "max_err_estimate": float(est.max()),
                "final_err_rad": float(err[-1][:, [0, 2]].max()),
                "consensus_q_link_mujoco": float(np.mean(s["final_q_link"])),
                "consensus_q_link_reference": float(np.mean(ref_summary["final_q_link"])),
                "final_link_spread_mujoco_rad": s["spread_q_link"],
                "final_link_spread_reference_rad": ref_summary["spread_q_link"],
                "time_to_agreement_mujoco_s": s["time_to_agreement_s"],
                "time_to_agreement_reference_s": ref_summary["time_to_agreement_s"],
                "time_to_agreement_tol_rad": s["time_to_agreement_tol_rad"],
                "mujoco_warnings": {k: v for k, v in (res.mujoco_warnings or {}).items() if v},
            }
        )
    return rows


def _print_observer_rows(rows: list[dict]) -> None:
    r0 = rows[0]
    tol = r0["time_to_agreement_tol_rad"]
    if r0["time_to_agreement_reference_s"] is None:  # no consensus value to speak of
        verdict = (
            f"the reference did not agree within {r0['duration']:g} s (the link spread did not stay below {tol:g} rad; "
            f"{r0['final_link_spread_reference_rad']:.3e} rad at the end)"
        )
    else:
        verdict = (
            f"consensus link angle {r0['consensus_q_link_reference']:.9g} rad (reference), time to agreement "
            f"(spread < {tol:g} rad) {r0['time_to_agreement_reference_s']} s"
        )
    print(f"{r0['scenario']}: {verdict}; reference {r0['reference_wall_time_s']:.1f} s wall")
    print(
        f"{'dt [s]':>8} {'max q_link err':>15} {'max q_rotor err':>16} {'max est err':>12} {'final err':>10} "
        f"{'consensus (MuJoCo)':>19} {'agreement [s]':>14} {'wall [s]':>9}"
    )
    for r in rows:
        agreed = r["time_to_agreement_mujoco_s"] is not None
        consensus = f"{r['consensus_q_link_mujoco']:19.9g}" if agreed else f"{'none':>19}"
        agreement = f"{r['time_to_agreement_mujoco_s']!s:>14}" if agreed else f"{'not reached':>14}"
        print(
            f"{r['dt']:8.5f} {r['max_err_q_link_rad']:15.3e} {r['max_err_q_rotor_rad']:16.3e} "
            f"{r['max_err_estimate']:12.3e} {r['final_err_rad']:10.3e} {consensus} {agreement} {r['wall_time_s']:9.2f}"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, help="simulated seconds (default: 60, or the observer file's)")
    ap.add_argument("--dt", type=float, nargs="+", help="steps (default: 0.004 0.002 0.001; observers 0.001 0.0005)")
    ap.add_argument("--json", help="write the rows as JSON")
    ap.add_argument("--plot", metavar="FIG", help="draw every integrator at these dt (mjconsensus compare --plot)")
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
    duration = 60.0 if args.duration is None else args.duration
    rows = [compare(mc.example1(duration=duration, dt=dt)) for dt in args.dt or [0.004, 0.002, 0.001]]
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

        dts = [str(r["dt"]) for r in rows]
        return command(["compare", "--duration", str(duration), "--dt", *dts, "--plot", args.plot, "--quiet"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
