#!/usr/bin/env python
"""Run the shipped sweeps (examples/sweeps/*.toml) and make the figures and tables of docs/sweeps.md.

    python scripts/sweep_figures.py [--workers N] [--out-dir out/sweeps] [--docs docs] [--only NAME ...]

Each sweep goes to ``<out-dir>/<name>.parquet``, resumed if it is there (so a run that was
stopped finishes, and a finished one is not run again); the figures are written to
``<docs>/sweeps-<name>.png`` and the agreement tables printed, as ``sweep-report`` makes them.
Example 1's own periodic run is drawn beside the random schedules for comparison.
``--duration S`` runs every case for S seconds instead, a quick check of the script itself
(the figures then show little: few cases agree that soon).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import mjconsensus as mc

ROOT = Path(__file__).resolve().parents[1]
FIGURES = {  # sweep: (x, y, kind, metric); the metric on a log scale for LOG
    "random_schedules": ("schedule.max_dwell", None, "lines", "time_to_agreement_s"),
    "agreement_vs_n": ("agent.count", None, "lines", "time_to_agreement_s"),
    "gains_dwell": ("schedule.dwell", "gains", "heatmap", "time_to_agreement_s"),
    "delay_vs_rate": ("network.delay_s", "controller.rate_hz", "heatmap", "time_to_agreement_s"),
    "observer_speed": ("observer.roots", "gains", "lines", "time_to_agreement_s"),
    "mismatch": ("plant.mismatch", None, "lines", "spread_q_link"),
}
LOG = {"mismatch"}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--out-dir", type=Path, default=ROOT / "out" / "sweeps")
    p.add_argument("--docs", type=Path, default=ROOT / "docs")
    p.add_argument("--only", nargs="+", choices=sorted(FIGURES), help="these sweeps only")
    p.add_argument("--duration", type=float, help="simulated seconds per case instead of the files' (a quick check)")
    args = p.parse_args()
    fixed = {"duration": args.duration} if args.duration else None
    for name in args.only or FIGURES:
        x, y, kind, metric = FIGURES[name]
        out = args.out_dir / f"{name}.parquet"
        sweep = mc.load_sweep(ROOT / "examples" / "sweeps" / f"{name}.toml", fixed=fixed)
        outcome = mc.run_sweep(sweep, out, workers=args.workers, resume=True, progress=False)
        print(outcome.report(), file=sys.stderr)
        t = mc.load_sweep_table(out)
        fig = mc.sweep_figure(t, x=x, y=y, metric=metric, kind=kind, log=name in LOG)
        if name == "random_schedules":
            periodic = mc.summary(mc.run("example1", duration=args.duration))["time_to_agreement_s"]
            if periodic is not None:
                ax = fig.axes[0]
                label = f"periodic, dwell 0.1 s: {periodic:.1f} s"
                ax.axhline(periodic, color="0.3", linestyle="--", linewidth=1, label=label)
                ax.legend(fontsize=8, frameon=False)
        path = args.docs / f"sweeps-{name.replace('_', '-')}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=130)
        print(f"## {name}: {t.n} cases, figure {path}\n")
        print(mc.agreement_markdown(t, [x] + ([y] if y else []), metric=metric))
        _spread_of_times(t, x, metric)
    return 0


def _spread_of_times(t, x: str, metric: str) -> None:
    """Fastest, median and slowest metric over the cases that agreed, per value of ``x``."""
    print(f"| {x} | fastest | median | slowest {metric} |\n|---|---|---|---|")
    for v in t.values(x):
        vals = [m for xv, m, ok in zip(t.columns[x], t.columns[metric], t.columns["agreed"]) if xv == v and ok]
        if vals:
            print(f"| {v} | {min(vals):.2f} | {np.median(vals):.2f} | {max(vals):.2f} |")
    print()


if __name__ == "__main__":
    sys.exit(main())
