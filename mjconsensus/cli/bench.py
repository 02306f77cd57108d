"""``mjconsensus bench``: the controller's cost beside raw MuJoCo physics (see :mod:`mjconsensus.studies.bench`)."""

from __future__ import annotations

import argparse
import json
import signal
import sys

from mjconsensus.cli.common import UsageError, output_path, positive
from mjconsensus.scenarios.fields import MAX_AGENTS

__all__ = ["add_parser", "cmd_bench"]


def _arms_list(text: str) -> tuple[int, ...]:
    expected = f"expected comma-separated whole numbers 1..{MAX_AGENTS}, got {text!r}"
    try:
        out = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(expected) from None
    if not out or any(n < 1 or n > MAX_AGENTS for n in out):
        raise argparse.ArgumentTypeError(expected)
    return out


def _non_negative_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return n


def _section_names() -> list[str]:
    from mjconsensus.studies.bench import SECTIONS

    return [s.name for s in SECTIONS]


def _sections(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    known = _section_names()
    bad = [n for n in names if n not in known]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"expected some of {', '.join(known)}, comma-separated, got {text!r}")
    return names


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the subcommand of this module to ``sub``."""
    p = sub.add_parser("bench", help="time the MuJoCo demo against raw physics (--json PATH for the results)")
    p.add_argument("--json", type=output_path, metavar="PATH", help="write the results here as JSON")
    p.add_argument("--duration", type=positive(float), default=60.0, help="simulated seconds of Example 1 (default 60)")
    p.add_argument("--repeat", type=positive(int), default=5, help="repetitions; figures are medians (default 5)")
    p.add_argument(
        "--arms", type=_arms_list, default=(5, 50, 500, 1000), help="N for the scaling rows (default 5,50,500,1000)"
    )
    p.add_argument(
        "--arms-duration", type=positive(float), default=1.0, help="simulated seconds per scaling run (default 1)"
    )
    p.add_argument(
        "--realistic",
        type=_arms_list,
        default=(5, 1000),
        help="N for the realistic-arm rows, every effect of docs/robots.md on (default 5,1000)",
    )
    p.add_argument("--controller", default="auto", choices=("auto", "native", "python"), help="default auto")
    p.add_argument(
        "--sweep-cases",
        type=_non_negative_int,
        metavar="K",
        help="cases of the sweep rows, on 1 and 2 Dask workers (default 24, 2 for --duration under 10; 0: none)",
    )
    p.add_argument(
        "--sweep-duration", type=positive(float), metavar="S", help="simulated s per sweep case (default 10)"
    )
    p.add_argument(
        "--only",
        type=_sections,
        metavar="NAMES",
        help="run only these blocks of rows, comma-separated (example1, scaling, realistic, whole_command, sweep)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(handler=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    """Run ``mjconsensus bench``; the exit status.

    A stop signal stops it at once, wherever it is: the sections' own stop handling (a sweep keeps
    its finished cases, a run stops early and keeps what it computed) would let the bench go on
    with a shortened row.
    """
    from mjconsensus._util.signals import stop_requests

    try:
        with stop_requests() as stop:
            stop.immediate = True
            return _bench(args)
    except ValueError as e:
        raise UsageError(str(e)) from None
    except KeyboardInterrupt as e:  # Ctrl-C while a world is built or a run steps: one whole line
        from mjconsensus._util.signals import EXIT_STATUS, signal_name

        signum = getattr(e, "signum", signal.SIGINT)
        sys.stdout.flush()
        start = "\n" if sys.stderr.isatty() else ""  # after a progress bar's unfinished line
        print(
            f"{start}mjconsensus: stopped by {signal_name(signum)} during the benchmark; nothing was written",
            file=sys.stderr,
        )
        return EXIT_STATUS.get(signum, 130)


def _bench(args) -> int:
    from mjconsensus._util.gl import check_gl_choice
    from mjconsensus.studies.bench import format_table, run_bench

    check_gl_choice()  # the benchmark runs MuJoCo
    if args.json:  # before the benchmark's minutes, not after them
        from mjconsensus.outputs.paths import check_output_file

        check_output_file(args.json, "--json")
    log = None if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    res = run_bench(
        duration=args.duration,
        repeat=args.repeat,
        arms=args.arms,
        arms_duration=args.arms_duration,
        realistic=args.realistic,
        controller=args.controller,
        sweep_cases=args.sweep_cases,
        sweep_duration=args.sweep_duration,
        only=args.only,
        log=log,
    )
    print(format_table(res))
    if args.json:
        from mjconsensus._util.files import write_atomic

        try:
            write_atomic(args.json, (json.dumps(res, indent=2) + "\n").encode())
        except OSError as e:
            print(f"mjconsensus: error: could not write the results to {args.json}: {e.strerror or e}", file=sys.stderr)
            return 1
        print(f"results written to {args.json}")
    return 0 if "example1" not in res or res["example1"]["accuracy"]["ok"] else 1
