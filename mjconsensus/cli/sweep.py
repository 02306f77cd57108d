"""``mjconsensus sweep`` (many scenario variants on Dask, into Parquet) and ``mjconsensus sweep-report``."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from mjconsensus._util.files import check_not_inputs, write_atomic
from mjconsensus._util.signals import EXIT_STATUS, StopNow, signal_name, stop_requests
from mjconsensus.cli.common import Parser, UsageError, output_path, positive, positive_float

__all__ = ["add_parsers", "cmd_sweep", "cmd_sweep_report", "default_out"]


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``sweep`` and ``sweep-report`` to the command's subparsers."""
    s = sub.add_parser(
        "sweep",
        help="run every case of a sweep file on a Dask cluster into a Parquet table",
        description="Run the cases of SWEEP (docs/sweeps.md) on a local Dask cluster (one single-threaded worker "
        "process per core) or an existing one (--scheduler), one row per case in --out as cases finish.",
    )
    s.add_argument("sweep", nargs="?", type=Path, help="the sweep file (.toml)")
    s.add_argument(
        "--out",
        type=output_path,
        metavar="PATH",
        help="the results table (.parquet; default: the sweep file's name with .parquet, in the current folder)",
    )
    s.add_argument("--workers", type=positive(int), metavar="N", help="local worker processes (default: one per core)")
    s.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the cases to the Dask cluster at this scheduler (tcp://HOST:PORT) instead of a local one",
    )
    s.add_argument(
        "--scheduler-timeout",
        type=positive(float),
        metavar="S",
        help="with --scheduler: how long it may take to answer as a Dask scheduler (default 10 s)",
    )
    s.add_argument("--resume", action="store_true", help="run only the cases not yet in --out (and its parts)")
    s.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it is off anyway when not on a terminal)"
    )
    s.add_argument(
        "--bench",
        action="store_true",
        help="measure instead: cases/s on 1 and 2 workers, per-case overhead, the 1000-arm world's build time",
    )
    s.add_argument("--bench-cases", type=positive(int), default=48, metavar="K", help="--bench: cases per run (48)")
    s.add_argument(
        "--bench-duration", type=positive_float, default=10.0, metavar="S", help="--bench: simulated s per case (10)"
    )
    s.add_argument("--json", type=output_path, metavar="PATH", help="--bench: also write the figures as JSON")
    s.set_defaults(handler=cmd_sweep, usage_line=s.short_usage() if isinstance(s, Parser) else None)

    r = sub.add_parser(
        "sweep-report",
        help="a figure of a metric over a sweep's axes, and the fraction of cases that agreed",
        description="Plot METRIC over the axis --x (lines, one per value of --y) or over --x and --y (--kind "
        "heatmap), cases that did not agree marked; print a Markdown table of the fraction that agreed per value.",
    )
    r.add_argument("results", type=Path, help="a table written by mjconsensus sweep (.parquet)")
    r.add_argument("--x", metavar="FIELD", help="the axis along x (default: the sweep's first axis)")
    r.add_argument("--y", metavar="FIELD", help="a second axis: one line per value, or the heat map's y")
    r.add_argument("--metric", metavar="NAME", help="the column to plot (default: time_to_agreement_s, else spread)")
    r.add_argument("--kind", choices=("lines", "heatmap"), help="default: heatmap with --y, lines without")
    r.add_argument("--log", action="store_true", help="the metric on a logarithmic scale")
    r.add_argument("--out", type=output_path, metavar="FIG", help="write the figure here (.png, .pdf or .svg)")
    r.add_argument("--table", type=output_path, metavar="PATH", help="also write the Markdown table here")
    r.set_defaults(handler=cmd_sweep_report)


def default_out(sweep: Path) -> Path:
    """Where ``sweep`` writes without ``--out``: the sweep file's name with ``.parquet``, in the current folder."""
    return Path(sweep.stem + ".parquet")


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep (or ``--bench``); the exit status: 0; 1 if the cluster failed or the table could
    not be written; 130, 143, 129 if stopped by Ctrl-C, SIGTERM, SIGHUP."""
    if args.bench:
        return _bench(args)
    if args.sweep is None:
        raise UsageError("sweep: expected a sweep file (or --bench)", usage=args.usage_line)
    if not os.path.lexists(args.sweep):  # the first problem first: no sweep, no table to name
        raise UsageError(f"{args.sweep}: sweep file not found")
    defaulted = args.out is None
    if defaulted:
        args.out = default_out(args.sweep)
    if args.scheduler_timeout is not None and args.scheduler is None:
        raise UsageError("--scheduler-timeout sets how long --scheduler may take to answer; it needs --scheduler")
    if args.workers is not None and args.scheduler is not None:
        raise UsageError(
            "--workers sets the size of the local cluster; with --scheduler the cluster has its own",
            usage=args.usage_line,
        )
    if args.out.suffix.lower() != ".parquet":
        raise UsageError(f"--out {args.out}: expected a file name ending in .parquet (the table is Parquet)")
    from mjconsensus.outputs.paths import check_output_file
    from mjconsensus.studies.sweep import load_sweep
    from mjconsensus.studies.sweep_run import (
        ClusterLost,
        WriteFailed,
        check_results_out,
        check_scheduler_address,
        local_workers,
        plural_of,
        run_sweep,
    )

    try:
        n_local = None if args.scheduler is not None else local_workers(args.workers)
        if args.scheduler is not None:
            check_scheduler_address(args.scheduler)
        # before the cases are validated (minutes for a large sweep): the table must not be an input
        # and, without --resume, must not exist yet
        check_not_inputs([("results table", args.out)], [("sweep file", args.sweep)])
        check_results_out(args.out, resume=args.resume)
    except ValueError as e:
        raise UsageError(str(e)) from None
    progress = False if args.no_progress else None
    with stop_requests() as stop:
        stop.immediate = True  # checking the cases: nothing to keep yet, a stop signal stops at once
        sweep = load_sweep(args.sweep, progress=progress)  # every case validated: a bad one is a ScenarioError, exit 2
        if stop():
            raise StopNow(stop.signum or signal.SIGINT)
        stop.immediate = False  # from here on it is recorded, and the cases finished are kept
        try:
            check_not_inputs([("results table", args.out)], [("base scenario", sweep.base_file)])
            check_output_file(args.out, "results table")
            if n_local is None:
                where = args.scheduler
            else:
                where = plural_of(n_local, "local worker") + (" (one per core)" if args.workers is None else "")
            into = f"; results into {args.out.resolve()} (no --out given)" if defaulted else ""
            print(f"{args.sweep}: {plural_of(len(sweep.cases), 'case')}, on {where}{into}", file=sys.stderr)
            waits = {} if args.scheduler_timeout is None else {"scheduler_timeout_s": args.scheduler_timeout}
            outcome = run_sweep(
                sweep,
                args.out,
                workers=args.workers,
                scheduler=args.scheduler,
                resume=args.resume,
                progress=progress,
                **waits,
            )
        except ValueError as e:
            raise UsageError(str(e)) from None
        except (ClusterLost, WriteFailed) as e:
            print(f"mjconsensus: error: {e}", file=sys.stderr)
            return 1
    if outcome.rows:
        print(outcome.report())
    if outcome.counts.get("error"):
        print(f"mjconsensus: {outcome.counts['error']} cases raised: see their message column", file=sys.stderr)
    if outcome.interrupted:
        signum = outcome.stopped_by or signal.SIGINT
        if outcome.rows:
            where = f"every finished case is in {outcome.out}: run again with --resume to finish the sweep"
        else:
            where = "no case had finished, nothing was written"
        print(f"mjconsensus: stopped by {signal_name(signum)}; {where}", file=sys.stderr)
        return EXIT_STATUS.get(signum, 130)
    return 0


def cmd_sweep_report(args: argparse.Namespace) -> int:
    """Print the agreement table and write the figure of a sweep's results."""
    from mjconsensus.outputs.paths import check_output_file
    from mjconsensus.studies.sweep_report import (
        agreement_markdown,
        default_metric,
        load_sweep_table,
        sweep_figure,
        write_figure,
    )
    from mjconsensus.studies.sweep_run import parts_folder

    try:
        check_not_inputs(
            [("figure", args.out), ("table", args.table)],
            [("results table", args.results), ("results' parts folder", parts_folder(args.results))],
        )
        if args.out is not None:
            from mjconsensus.outputs.figures import plot_format

            plot_format(args.out)
            check_output_file(args.out, "figure")
        if args.table is not None:
            check_output_file(args.table, "table")
        t = load_sweep_table(args.results)
        if not t.axes:
            raise ValueError(f"{args.results}: the sweep has no axes (one case): nothing to plot against")
        x = args.x or t.axes[0]
        metric = args.metric or default_metric(t)
        kind = args.kind or ("heatmap" if args.y else "lines")
        fig = sweep_figure(t, x=x, y=args.y, metric=metric, kind=kind, log=args.log)
        text = agreement_markdown(t, [x] + ([args.y] if args.y else []), metric=metric)
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(text, end="")
    ok = True
    if args.table is not None:
        ok &= _write_output("table", args.table, lambda: write_atomic(args.table, text.encode()))
    if args.out is not None:
        ok &= _write_output("figure", args.out, lambda: write_figure(fig, args.out))
    return 0 if ok else 1


def _write_output(what: str, path: Path, write: Callable[[], object]) -> bool:
    """Write one output, saying so; a failure (a full disk, a pipe without a reader) is one line,
    and the caller goes on with the other outputs."""
    from mjconsensus.studies.sweep_run import write_reason

    try:
        write()
    except (OSError, TimeoutError) as e:
        print(f"mjconsensus: error: could not write the {what} to {path}: {write_reason(e)}", file=sys.stderr)
        return False
    print(f"{what} written to {path}")
    return True


def _bench(args: argparse.Namespace) -> int:
    from mjconsensus.studies.sweep_bench import format_report, run_sweep_bench

    if args.sweep is not None or args.out is not None or args.resume:
        raise UsageError("--bench runs its own cases: it takes no sweep file, --out or --resume", usage=args.usage_line)
    if args.json is not None:
        from mjconsensus.outputs.paths import check_output_file

        try:
            check_output_file(args.json, "benchmark JSON")
        except ValueError as e:
            raise UsageError(str(e)) from None
    report = run_sweep_bench(
        cases=args.bench_cases, duration=args.bench_duration, log=lambda m: print(m, file=sys.stderr)
    )
    print(format_report(report))
    if args.json is not None:
        import json

        data = (json.dumps(report, indent=2) + "\n").encode()
        return 0 if _write_output("JSON", args.json, lambda: write_atomic(args.json, data)) else 1
    return 0
