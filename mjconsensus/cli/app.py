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


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="mjconsensus", description="Consensus of high-order agents under switching directed graphs.")
    sub = p.add_subparsers(dest="command", parser_class=Parser)
    run.add_parser(sub)
    topology.add_parser(sub)
    bench.add_parser(sub)
    compare.add_parser(sub)
    catalog.add_parsers(sub)
    return p


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"mjconsensus: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    import warnings

    with warnings.catch_warnings():  # restores the process's warning display afterwards
        warnings.showwarning = _one_line_warning  # e.g. the native controller falling back to Python
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            raise UsageError(f"a command is needed: {', '.join(COMMANDS)} (see --help)")
        return args.handler(args)
    except (UsageError, ScenarioError) as e:
        print(f"mjconsensus: error: {e}", file=sys.stderr)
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
