"""``mjconsensus compare``: MuJoCo against the exact reference, per integrator and time step
(see :mod:`mjconsensus.studies.compare`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjconsensus.cli.common import UsageError, load_scenario, positive_float
from mjconsensus.scenarios.types import INTEGRATORS

__all__ = ["add_parser", "cmd_compare"]


def _integrators(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [n for n in names if n not in INTEGRATORS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names from {', '.join(INTEGRATORS)}, got {text!r}")
    return names


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the subcommand of this module to ``sub``."""
    p = sub.add_parser(
        "compare", help="MuJoCo against the exact reference for each integrator and time step (--plot FIG)"
    )
    p.add_argument("scenario", nargs="?", default="example1", help="a robot scenario (default example1)")
    p.add_argument("--duration", type=positive_float, help="simulated seconds (default 20)", default=20.0)
    p.add_argument(
        "--dt",
        type=positive_float,
        nargs="+",
        default=[0.004, 0.002, 0.001],
        metavar="S",
        help="time steps [s] (default 0.004 0.002 0.001)",
    )
    p.add_argument(
        "--integrators",
        type=_integrators,
        default=INTEGRATORS,
        metavar="NAMES",
        help=f"comma-separated, default all: {','.join(INTEGRATORS)}",
    )
    p.add_argument("--controller", default="auto", choices=("auto", "native", "python"), help="default auto")
    p.add_argument("--plot", type=Path, metavar="FIG", help="write the figure (.png, .pdf or .svg)")
    p.add_argument("--json", type=Path, metavar="PATH", help="write the largest differences and orders as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(handler=cmd_compare)


def cmd_compare(args: argparse.Namespace) -> int:
    """Run ``mjconsensus compare``; the exit status (1 if a MuJoCo run did not complete)."""
    from mjconsensus.outputs.figures import comparison_figure, plot_format, save_figure
    from mjconsensus.outputs.paths import check_output_file
    from mjconsensus.scenarios.types import RobotScenario
    from mjconsensus.studies.compare import compare_engines, format_comparison

    sc = load_scenario(args.scenario)
    if not isinstance(sc, RobotScenario):
        raise UsageError(f"MuJoCo simulates robot arms only; scenario {sc.name!r} is {sc.kind}")
    try:
        if args.plot is not None:
            plot_format(args.plot)
            check_output_file(args.plot, "--plot")
        if args.json is not None:
            check_output_file(args.json, "--json")
        log = None if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
        res = compare_engines(
            sc,
            integrators=args.integrators,
            dts=tuple(args.dt),
            duration=args.duration,
            controller=args.controller,
            log=log,
        )
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(format_comparison(res))
    orders = res.orders()
    if args.plot is not None:
        title = f"{sc.name}: MuJoCo against the exact reference, link angles, {res.duration:g} s"
        save_figure(comparison_figure(res.cases, orders=orders, title=title), args.plot)
        print(f"plot written to {args.plot}")
    if args.json is not None:
        rows = [
            {"integrator": c.integrator, "dt": c.dt, "max_diff_rad": c.max_diff, "status": c.status, "wall_s": c.wall_s}
            for c in res.cases
        ]
        data = {"scenario": res.scenario, "duration_s": res.duration, "cases": rows, "orders": orders}
        args.json.write_text(json.dumps(data, indent=2) + "\n")
        print(f"results written to {args.json}")
    return 0 if all(c.status == "completed" for c in res.cases) else 1
