"""``mjconsensus compare``: MuJoCo against the exact reference, per integrator and time step
(see :mod:`mjconsensus.studies.compare`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjconsensus.cli.common import UsageError, load_scenario, output_path, positive_float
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
    p.add_argument("--plot", type=output_path, metavar="FIG", help="write the figure (.png, .pdf or .svg)")
    p.add_argument("--json", type=output_path, metavar="PATH", help="write the largest differences and orders as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(handler=cmd_compare)


def cmd_compare(args: argparse.Namespace) -> int:
    """Run ``mjconsensus compare``; the exit status (1 if a MuJoCo run did not complete or an output failed)."""
    from mjconsensus.outputs.paths import check_output_file
    from mjconsensus.scenarios.types import RobotScenario
    from mjconsensus.studies.compare import compare_engines, format_comparison, reference_problem

    sc = load_scenario(args.scenario)
    if not isinstance(sc, RobotScenario):
        raise UsageError(f"MuJoCo simulates robot arms only; scenario {sc.name!r} is {sc.kind}")
    problem = reference_problem(sc)
    if problem is not None:  # the first thing to say: no other setting would make it comparable
        raise UsageError(f"{args.scenario}: {problem}")
    options = {"duration": "--duration", "dt": "--dt"}
    for dt in dict.fromkeys(args.dt):  # each time step checked as `run` checks it, naming the option
        load_scenario(args.scenario, overrides={"duration": args.duration, "dt": dt}, options=options)
    try:
        from mjconsensus._util.files import check_not_inputs
        from mjconsensus.scenarios.loader import scenario_file

        check_not_inputs(
            [("--plot", args.plot), ("--json", args.json)], [("scenario file", scenario_file(args.scenario))]
        )
        if args.plot is not None:
            from mjconsensus.outputs.figures import plot_format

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
    written = [_write_plot(res, sc.name, args.plot), _write_json(res, args.json)]
    completed = all(c.status == "completed" for c in res.cases)
    return 0 if completed and all(written) else 1


def _write_plot(res, name: str, path: Path | None) -> bool:
    """The figure, if asked for; False (and one line on stderr) if it could not be written."""
    if path is None:
        return True
    from mjconsensus.outputs.figures import comparison_figure, save_figure
    from mjconsensus.outputs.writers import one_line

    title = f"{name}: MuJoCo against the exact reference, link angles, {res.duration:g} s"
    try:
        save_figure(comparison_figure(res.cases, orders=res.orders(), title=title), path)
    except OSError as e:
        print(f"mjconsensus: error: could not write the plot to {path}: {one_line(e)}", file=sys.stderr)
        return False
    print(f"plot written to {path}")
    return True


def _write_json(res, path: Path | None) -> bool:
    """The largest differences and the orders as JSON, if asked for; False (and one line) if it failed."""
    if path is None:
        return True
    from mjconsensus._util.files import write_atomic
    from mjconsensus.outputs.writers import one_line

    rows = [
        {"integrator": c.integrator, "dt": c.dt, "max_diff_rad": c.max_diff, "status": c.status, "wall_s": c.wall_s}
        for c in res.cases
    ]
    data = {"scenario": res.scenario, "duration_s": res.duration, "cases": rows, "orders": res.orders()}
    try:
        write_atomic(path, (json.dumps(data, indent=2) + "\n").encode())
    except OSError as e:
        print(f"mjconsensus: error: could not write the results to {path}: {one_line(e)}", file=sys.stderr)
        return False
    print(f"results written to {path}")
    return True
