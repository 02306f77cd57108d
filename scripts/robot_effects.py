#!/usr/bin/env python
"""What each effect of docs/robots.md does to Example 1: the table and the figures of that page.

Runs, in MuJoCo with the compiled controller: Example 1 (the shipped ``example1``), Example 1
with each setting of ``examples/robots/realistic_arm.toml`` alone (as a dotted override), the
three shipped robot examples, and the output-feedback example with observers of other speeds
(its poles scaled). Prints a Markdown table per group (final link spread, time to agreement,
peak torque) and writes the figures:

    docs/robots-effects.png    link-angle spread against time, each effect alone and the shipped files
    docs/robots-observer.png   the same for observers of several speeds
    docs/robots-slow-observer.png   a slow observer on both engines (MuJoCo and the reference ODE)

Usage: python scripts/robot_effects.py [--json PATH] [--out DIR] [--duration S] [--no-figures]

``--out``: where the figures go (default docs/); ``--duration``: cut every run to at most S simulated
seconds (a quick look; the page's figures are the full runs).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

import mjconsensus as mc

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "robots"
SECTIONS = ("sensing", "controller", "network", "plant")
OBSERVER_SCALES = (0.5, 0.75, 1.0, 1.5, 2.0)  # the output-feedback example's poles (-4, -5, -6, -7) times these


def single_effects() -> list[tuple[str, dict]]:
    """Each setting of the realistic-arm file alone, as fields over Example 1 (rate-dependent ones with the rate)."""
    doc = tomllib.loads((EXAMPLES / "realistic_arm.toml").read_text())
    rate = {"controller.rate_hz": doc["controller"]["rate_hz"]}
    out = []
    for section in SECTIONS:
        for key, value in doc.get(section, {}).items():
            if key in ("seed", "measure"):
                continue
            fields = {f"{section}.{key}": value}
            if key == "delay_s" and section == "controller":
                fields.update(rate)  # one sample late at the file's rate
            if key in ("noise_std", "loss", "mismatch"):
                fields[f"{section}.seed"] = doc[section].get("seed", 1)
            out.append((", ".join(f"{k} = {v:g}" for k, v in fields.items() if not k.endswith("seed")), fields))
    return out


def _load(spec, fields: dict | None, cap: float | None) -> mc.RobotScenario:
    sc = mc.load(spec, fields=fields or {})
    return sc if cap is None or sc.duration <= cap else mc.load(spec, fields=fields or {}, duration=cap)


def run_case(label: str, spec, fields: dict | None = None, cap: float | None = None) -> dict:
    """One MuJoCo run (the compiled controller where it can be built) and its summary figures."""
    res = mc.run(_load(spec, fields, cap), engine="mujoco")
    s = mc.summary(res)
    tr = res.trajectory
    spread = np.ptp(tr.joints[:, :, 0], axis=1)
    row = {
        "case": label,
        "duration_s": res.duration,
        "dt_s": res.dt,
        "status": s["status"],
        "final_link_spread_rad": s["spread_q_link"],
        "time_to_agreement_s": s["time_to_agreement_s"],
        "agreement_tol_rad": s["time_to_agreement_tol_rad"],
        "peak_torque_Nm": s["peak_torque"],
        "final_mean_link_rad": float(np.mean(s["final_q_link"])),
        "controller": s.get("controller"),
        "wall_s": res.wall_time_s,
    }
    if "final_estimate_error" in s:
        row["final_estimate_error"] = s["final_estimate_error"]
    every = max(1, len(tr.times) // 3000)  # enough for a figure
    return row | {"_t": tr.times[::every], "_spread": spread[::every]}


def markdown(rows: list[dict]) -> str:
    lines = [
        "| case | final link spread [rad] | time to agreement [s] | peak torque [N m] |",
        "| --- | ---: | ---: | ---: |",
    ]
    for r in rows:
        tta = "not reached" if r["time_to_agreement_s"] is None else f"{r['time_to_agreement_s']:.1f}"
        status = "" if r["status"] == "completed" else f" ({r['status']})"
        lines.append(f"| {r['case']}{status} | {r['final_link_spread_rad']:.2g} | {tta} | {r['peak_torque_Nm']:.4g} |")
    return "\n".join(lines)


def figure(groups: list[tuple[str, list[dict]]], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2 * len(groups)), layout="constrained")
    axes = fig.subplots(len(groups), 1, squeeze=False)[:, 0]
    for ax, (title, rows) in zip(axes, groups):
        for k, r in enumerate(rows):  # tab10 has ten colours: dashed lines after them
            style = "-" if k < 10 else "--"
            ax.semilogy(r["_t"], np.maximum(r["_spread"], 1e-13), style, lw=1.2, label=r["case"])
        ax.axhline(rows[0]["agreement_tol_rad"], color="0.5", lw=0.8, ls=":")  # the time-to-agreement threshold
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("link spread max_i q_i - min_i q_i [rad]")
        ax.set_ylim(1e-13, 1e3)
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=7.5, ncol=2, loc="lower left")
    fig.savefig(path, dpi=110)


def slow_observer_figure(path: Path, duration: float = 15.0) -> dict:
    """Poles x 0.5 on both engines: link angles, and the difference between the engines, at dt = 1 ms."""
    from matplotlib.figure import Figure

    roots = [0.5 * r for r in (-4.0, -5.0, -6.0, -7.0)]
    sc = mc.load(EXAMPLES / "output_feedback.toml", duration=duration, dt=0.001, fields={"observer.roots": roots})
    mj = mc.run(sc, engine="mujoco").trajectory
    ref = mc.run(sc, engine="reference").trajectory
    diff = np.abs(mj.joints[:, :, 0] - ref.joints[:, :, 0]).max(axis=1)
    fig = Figure(figsize=(11, 6), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    for i in range(sc.n_agents):
        (line,) = top.plot(mj.times, mj.joints[:, i, 0], lw=1.2, label=f"arm {i + 1}, MuJoCo")
        top.plot(ref.times, ref.joints[:, i, 0], "--", color=line.get_color(), lw=1.0)
    top.set_ylabel("link angle [rad] (dashed: reference)")
    poles = ", ".join(f"{r:g}" for r in roots)
    top.set_title(f"A slow observer, poles ({poles}): the arms never agree, on either engine")
    top.legend(fontsize=7.5, ncol=5, loc="upper left")
    bottom.semilogy(mj.times, np.maximum(diff, 1e-16), lw=1.2)
    bottom.set_ylabel("max_i |q_i MuJoCo - q_i reference| [rad]")
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    first = int(round(min(5.0, duration) / sc.dt))
    return {
        "max_link_diff_first_5_s_rad": float(diff[: first + 1].max()),
        "t_diff_exceeds_0.1_rad_s": float(mj.times[np.argmax(diff > 0.1)]) if (diff > 0.1).any() else None,
        "final_link_spread_mujoco_rad": float(np.ptp(mj.joints[-1, :, 0])),
        "final_link_spread_reference_rad": float(np.ptp(ref.joints[-1, :, 0])),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write the rows as JSON")
    ap.add_argument("--out", type=Path, default=ROOT / "docs", help="folder of the figures (default docs/)")
    ap.add_argument("--duration", type=float, help="cut every run to at most this many simulated seconds")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    cap = args.duration
    effects = [run_case("Example 1 (ideal)", "example1", cap=cap)]
    effects += [run_case(label, "example1", fields, cap) for label, fields in single_effects()]
    shipped = [run_case(f"{p.stem}.toml", p, cap=cap) for p in sorted(EXAMPLES.glob("*.toml"))]
    observers = []
    for scale in OBSERVER_SCALES:
        roots = [scale * r for r in (-4.0, -5.0, -6.0, -7.0)]
        label = f"poles x {scale:g}: ({', '.join(f'{r:g}' for r in roots)})"
        observers.append(run_case(label, EXAMPLES / "output_feedback.toml", {"observer.roots": roots}, cap))
    for title, rows in (("Each effect alone", effects), ("Shipped files", shipped), ("Observer speed", observers)):
        print(f"\n{title}\n")
        print(markdown(rows))
    if args.json:
        clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in effects + shipped + observers]
        args.json.write_text(json.dumps(clean, indent=2) + "\n")
    if not args.no_figures:
        args.out.mkdir(parents=True, exist_ok=True)
        figure(
            [("Example 1 with each effect alone", effects), ("The shipped robot examples", shipped)],
            args.out / "robots-effects.png",
        )
        figure(
            [("Output feedback: observers of several speeds (examples/robots/output_feedback.toml)", observers)],
            args.out / "robots-observer.png",
        )
        slow = slow_observer_figure(args.out / "robots-slow-observer.png", 15.0 if cap is None else min(15.0, cap))
        print("\nslow observer on both engines:", slow)
    return 0


if __name__ == "__main__":
    sys.exit(main())
