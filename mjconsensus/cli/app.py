"""The ``mjconsensus`` command: the parser, the dispatch to a subcommand, exit statuses.

Each subcommand lives in its own module of :mod:`mjconsensus.cli` with ``add_parser`` (its
options) and a handler that returns the exit status.
"""

from __future__ import annotations

import argparse
import os
import sys

from mjconsensus.cli import bench, catalog, compare, run, topology
from mjconsensus.cli.common import Parser, UsageError
from mjconsensus.scenarios.fields import ScenarioError

__all__ = ["main", "build_parser", "COMMANDS"]

COMMANDS = ("run", "scenarios", "show", "topology", "bench", "compare")


def version() -> str:
    """The package's version (a submodule is only ever imported after its package top, which sets it)."""
    return sys.modules[__name__.split(".")[0]].__version__


def build_parser() -> Parser:
    """The ``mjconsensus`` parser with every subcommand."""
    p = Parser(
        prog="mjconsensus",
        description="Consensus of high-order agents under switching directed graphs.",
        epilog="Each command has its own --help, e.g. 'mjconsensus run --help'.",
    )
    p.add_argument("--version", action="version", version=f"mjconsensus {version()}")
    sub = p.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    run.add_parser(sub)
    topology.add_parser(sub)
    bench.add_parser(sub)
    compare.add_parser(sub)
    catalog.add_parsers(sub)
    return p


def _usage_of(parser: Parser, argv: list[str]) -> str | None:
    """The short usage line of the subcommand ``argv`` names (argparse reports some of its errors,
    such as unrecognized arguments, from the top-level parser)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for word in argv:
                if word in action.choices:
                    sub = action.choices[word]
                    return sub.short_usage() if isinstance(sub, Parser) else None
    return None


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"mjconsensus: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """The ``mjconsensus`` command on ``argv`` (default: ``sys.argv[1:]``); returns the exit status."""
    import warnings

    with warnings.catch_warnings():  # restores the process's warning display afterwards
        warnings.showwarning = _one_line_warning  # e.g. the native controller falling back to Python
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        try:
            args = parser.parse_args(argv)
        except UsageError as e:  # the command line itself: say how it is used
            e.usage = _usage_of(parser, sys.argv[1:] if argv is None else argv) or e.usage
            raise
        if args.command is None:
            raise UsageError(f"a command is needed: {', '.join(COMMANDS)}", usage=parser.short_usage())
        return args.handler(args)
    except (UsageError, ScenarioError) as e:
        print(f"mjconsensus: error: {e}", file=sys.stderr)
        usage = getattr(e, "usage", None)
        if usage:
            print(usage, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mjconsensus: interrupted", file=sys.stderr)
        return 130
    except MemoryError as e:  # e.g. numpy's "Unable to allocate ..." where the estimate before the run fell short
        print(
            f"mjconsensus: error: out of memory: {' '.join(str(e).split()) or 'an allocation failed'}", file=sys.stderr
        )
        return 1
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
