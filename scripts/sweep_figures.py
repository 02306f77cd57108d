#!/usr/bin/env python
"""Run the shipped sweeps (examples/sweeps/*.toml) and make the figures and tables of docs/sweeps.md.

    python scripts/sweep_figures.py [--workers N] [--out-dir out/sweeps] [--docs docs]

Each sweep goes to ``<out-dir>/<name>.parquet`` with ``mjconsensus sweep --resume`` (so a run
that was stopped finishes, and a finished one is not run again); the figures are written to
``<docs>/sweeps-<name>.png`` and the agreement tables printed, as ``sweep-report`` makes them.
Example 1's own periodic run is drawn beside the random schedules for comparison.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURES = {  # sweep: (x, y, kind, metric)
    "random_schedules": ("schedule.max_dwell", None, "lines", "time_to_agreement_s"),
    "agreement_vs_n": ("agent.count", None, "lines", "time_to_agreement_s"),
    "gains_dwell": ("schedule.dwell", "gains", "heatmap", "time_to_agreement_s"),
}


def main() -> int:
    from mjconsensus.cli import main as cli
    from mjconsensus.studies.sweep_report import agreement_markdown, load_table, sweep_figure, write_figure

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--out-dir", type=Path, default=ROOT / "out" / "sweeps")
    p.add_argument("--docs", type=Path, default=ROOT / "docs")
    args = p.parse_args()
    periodic = _periodic_time_to_agreement()
    for name, (x, y, kind, metric) in FIGURES.items():
        out = args.out_dir / f"{name}.parquet"
        argv = ["sweep", str(ROOT / "examples" / "sweeps" / f"{name}.toml"), "--out", str(out), "--resume"]
        argv += ["--no-progress"] + (["--workers", str(args.workers)] if args.workers else [])
        code = cli(argv)
        if code != 0:
            return code
        t = load_table(out)
        fig = sweep_figure(t, x=x, y=y, metric=metric, kind=kind)
        if name == "random_schedules":
            ax = fig.axes[0]
            ax.axhline(periodic, color="0.3", linestyle="--", linewidth=1, label=f"periodic, dwell 0.1 s: {periodic:.1f} s")
            ax.legend(fontsize=8, frameon=False)
        path = write_figure(fig, args.docs / f"sweeps-{name.replace('_', '-')}.png")
        print(f"## {name}: {t.n} cases, figure {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}\n")
        print(agreement_markdown(t, [x] + ([y] if y else []), metric=metric))
        _spread_of_times(t, x, metric)
    return 0


def _periodic_time_to_agreement() -> float:
    import mjconsensus as mc

    return mc.summary(mc.run("example1"))["time_to_agreement_s"]


def _spread_of_times(t, x: str, metric: str) -> None:
    """Median, slowest and fastest metric per value of ``x``, for the prose."""
    import numpy as np

    print(f"| {x} | fastest | median | slowest {metric} |\n|---|---|---|---|")
    for v in t.values(x):
        vals = [m for xv, m, ok in zip(t.columns[x], t.columns[metric], t.columns["agreed"]) if xv == v and ok]
        if vals:
            print(f"| {v} | {min(vals):.2f} | {np.median(vals):.2f} | {max(vals):.2f} |")
    print()


if __name__ == "__main__":
    sys.exit(main())
