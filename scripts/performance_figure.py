#!/usr/bin/env python
"""Draw where the time goes, from ``mjconsensus bench --json``: docs/performance.png.

Usage: python scripts/performance_figure.py BENCH.json [--out docs/performance.png] [--basis cpu|wall]
       [--run-bench BENCH-OPTION ...]

``--run-bench``: run ``mjconsensus bench BENCH-OPTION ... --json BENCH.json`` first.

One stacked bar per row that says where its time goes (``parts`` in the results; bench.py's
PARTS: physics, controller, recording, start-up, other), in units of raw physics of the same
run, the row's target drawn as a tick. ``--basis cpu`` (default) uses the CPU-time ratios, which
a shared machine inflates less than the wall-clock ones (``wall``); the sweep's rows are per unit
of its stepping loop (MuJoCo with the controller's callback: "physics" there).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from matplotlib.figure import Figure

from mjconsensus.cli import main as command

PARTS = ("physics", "controller", "recording", "start-up", "other")  # as mjconsensus.studies.bench.PARTS
COLORS = {
    "physics": "#4c72b0",
    "controller": "#55a868",
    "recording": "#c44e52",
    "start-up": "#8172b2",
    "other": "#ccb974",
}
DRAW_ORDER = ("physics", "controller", "recording", "other", "start-up")  # start-up last: outside the targets
ROW_TARGETS = {  # row label -> target name
    "Example 1 controlled": "example1_controlled",
    "+ recording (.rrd)": "example1_controlled_recording",
    "streamed live": "example1_controlled_live",
    "whole command, 40 s": "whole_command",
}


def _example1_parts(rows: dict, ratio: str) -> dict:
    """Parts from the ratios, for results of a bench that did not write them (before issue 23)."""
    if ratio not in rows.get("controlled", {}):
        return {}
    ctrl = rows["controlled"][ratio]
    out = {"raw_physics": {"physics": 1.0}, "controlled": {"physics": 1.0, "controller": ctrl - 1}}
    for name in ("controlled_recording", "controlled_live"):
        if ratio in rows.get(name, {}):
            out[name] = {"physics": 1.0, "controller": ctrl - 1, "recording": rows[name][ratio] - ctrl}
    return out


def bars(res: dict, basis: str) -> list[tuple[str, dict]]:
    """``(label, parts)`` of every row that has them, in the table's order."""
    key = "cpu_parts" if basis == "cpu" else "parts"
    out = []
    rows = res.get("example1", {}).get("rows", {})
    derived = _example1_parts(rows, "cpu_ratio" if basis == "cpu" else "ratio") or _example1_parts(rows, "ratio")
    for name, label in (
        ("raw_physics", "raw physics"),
        ("controlled", "Example 1 controlled"),
        ("controlled_recording", "+ recording (.rrd)"),
        ("controlled_live", "streamed live"),
    ):
        parts = rows.get(name, {}).get(key) or derived.get(name)
        if parts:
            out.append((label, parts))
    whole = res.get("whole_command", {}).get("rows", {}).get("whole_command", {})
    if key in whole:
        out.append(("whole command, 40 s", whole[key]))
    for r in res.get("sweep", {}).get("throughput", []):
        if "parts" in r:  # measured on the workers: wall clock only
            out.append((f"sweep case, {r['workers']} worker{'s' * (r['workers'] > 1)}", r["parts"]))
    return out


def draw(res: dict, out: Path, basis: str) -> Path:
    rows = bars(res, basis)
    if not rows:
        raise SystemExit("the results have no rows with parts: run `mjconsensus bench --json PATH` first")
    fig = Figure(figsize=(8.5, 0.55 * len(rows) + 1.6), layout="constrained")
    ax = fig.add_subplot()
    limits = {name: t["max_ratio"] for name, t in res.get("targets", {}).items()}
    for y, (label, parts) in enumerate(rows):
        left = 0.0
        for part in DRAW_ORDER:
            width = parts.get(part, 0.0)
            if width > 0:
                ax.barh(y, width, left=left, color=COLORS[part])
                left += width
        ax.text(left + 0.02, y, f"{left:.2f}", va="center", fontsize=8)
        target = ROW_TARGETS.get(label)
        limit = limits.get(target) if target else None
        if label == "sweep case, 1 worker" and "sweep_non_stepping_fraction" in limits:  # within 1 / (1 - 0.03)
            limit = 1 / (1 - limits["sweep_non_stepping_fraction"])
        if limit is not None:
            ax.plot([limit] * 2, [y - 0.4, y + 0.4], color="black", lw=1.5)
    handles = [ax.barh(0, 0, color=COLORS[p]) for p in PARTS]
    fig.legend(handles, PARTS, loc="outside lower center", fontsize=8, ncols=5)
    ax.set_yticks(range(len(rows)), [label for label, _ in rows])
    ax.invert_yaxis()
    ax.set_xlabel(f"time per unit of raw physics ({'CPU' if basis == 'cpu' else 'wall-clock'} time); | = target")
    m = res.get("machine", {})
    load = m.get("load_average_before")
    where = f"; {m.get('cpu_count')} cores, load average {load[0]:.1f} at the start" if load else ""
    ax.set_title(f"Where the time goes (mjconsensus bench{where})", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="the JSON of `mjconsensus bench --json PATH`")
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "performance.png")
    p.add_argument("--basis", choices=("cpu", "wall"), default="cpu")
    p.add_argument("--run-bench", nargs=argparse.REMAINDER, metavar="BENCH-OPTION", help="run the bench first")
    args = p.parse_args()
    if args.run_bench is not None and command(["bench", *args.run_bench, "--json", str(args.results)]) != 0:
        raise SystemExit("the benchmark failed")
    print(f"written: {draw(json.loads(args.results.read_text()), args.out, args.basis)}")


if __name__ == "__main__":
    main()
