"""The ``mjconsensus`` command: the parser, the dispatch to a subcommand, exit statuses.

Each subcommand lives in its own module of :mod:`mjconsensus.cli` with ``add_parser`` (its
options) and a handler that returns the exit status. The statuses (docs/promises.md):

- 0: done; 1: the run diverged, an output could not be written, or stdout/stderr failed;
- 2: refused before anything ran (bad input, one line naming it);
- 129, 130, 143: stopped by SIGHUP, SIGINT (Ctrl-C), SIGTERM (what was finished is kept);
- 141: stdout is a pipe whose reader went away (as if killed by SIGPIPE); the files are written.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import errno
import re
import signal
import sys
import threading

from mjconsensus._util.signals import EXIT_STATUS, signal_name
from mjconsensus._util.streams import guarded_streams
from mjconsensus.cli import bench, catalog, compare, run, sweep, topology, view
from mjconsensus.cli.common import Parser, UsageError
from mjconsensus.scenarios.fields import ScenarioError

__all__ = ["main", "build_parser", "suggestion", "COMMANDS"]

COMMANDS = ("run", "scenarios", "show", "topology", "bench", "compare", "sweep", "sweep-report", "view")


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
    sweep.add_parsers(sub)
    catalog.add_parsers(sub)
    view.add_parser(sub)
    for parser in _parsers(p):  # no prefixes (--dur for --duration): a script must not break when options are added
        parser.allow_abbrev = False
    return p


def _parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """``parser`` and every subcommand's parser below it."""
    out = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                out += _parsers(sub)
    return out


def _subparser(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.ArgumentParser | None:
    """The parser of the subcommand ``argv`` names, if it names one."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for word in argv:
                if word in action.choices:
                    return action.choices[word]
    return None


def suggestion(parser: argparse.ArgumentParser, argv: list[str], message: str) -> str:
    """``; did you mean 'run'?`` for argparse's ``message`` about a misspelt subcommand, choice or
    option of the command line ``argv`` (the closest name by :mod:`difflib`), else ``""``."""
    choice = re.search(r"invalid choice: '(.*?)' \(choose from (.*)\)$", message)
    if choice:
        close = difflib.get_close_matches(choice.group(1), re.findall(r"'(.*?)'", choice.group(2)), n=1)
        return f"; did you mean {close[0]!r}?" if close else ""
    if message.startswith("unrecognized arguments: "):
        where = _subparser(parser, argv) or parser
        options = [o for a in where._actions for o in a.option_strings if o.startswith("--")]
        for word in message.removeprefix("unrecognized arguments: ").split():
            if word.startswith("--"):
                name = word.split("=", 1)[0]
                close = difflib.get_close_matches(name, options, n=1)
                if close:
                    return f"; did you mean {close[0]}?"
    return ""


def _usage_of(parser: Parser, argv: list[str]) -> str | None:
    """The short usage line of the subcommand ``argv`` names (argparse reports some of its errors,
    such as unrecognized arguments, from the top-level parser)."""
    sub = _subparser(parser, argv)
    return sub.short_usage() if isinstance(sub, Parser) else None


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"mjconsensus: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """The ``mjconsensus`` command on ``argv`` (default: ``sys.argv[1:]``); returns the exit status."""
    import warnings

    with guarded_streams() as streams, warnings.catch_warnings(), _file_size_limit_as_error():
        warnings.showwarning = _one_line_warning  # e.g. the native controller falling back to Python
        exiting = False
        try:
            code = _main(argv)
        except SystemExit as e:  # --help and --version print, then exit as argparse does
            exiting, code = True, e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
        except BrokenPipeError as e:  # stdout closed early (e.g. piped into head) where no write caught it
            streams.streams["stdout"].fail(e)  # holds descriptor 1 on /dev/null only if it is stdout's
            code = 141
        sys.stdout.flush()
        failed = streams.failed
        if "stdout" in failed:
            reason = failed["stdout"].strerror or str(failed["stdout"])
            print(f"mjconsensus: error: could not write to stdout ({reason}); files were not affected", file=sys.stderr)
        sys.stderr.flush()
        failed = streams.failed
    if code == 0 and failed:
        pipe = "stdout" in failed and failed["stdout"].errno == errno.EPIPE
        code = 141 if pipe else 1
    if exiting:
        raise SystemExit(code)
    return code


@contextlib.contextmanager
def _file_size_limit_as_error():
    """A file size limit (``ulimit -f``) makes a write fail with EFBIG, reported like a full disk,
    instead of SIGXFSZ killing the process (and ffmpeg, which inherits the disposition)."""
    xfsz = getattr(signal, "SIGXFSZ", None)
    if xfsz is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(xfsz, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(xfsz, previous)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        try:
            args = parser.parse_args(argv)
        except UsageError as e:  # the command line itself: say how it is used, and what was meant
            words = sys.argv[1:] if argv is None else argv
            e.usage = _usage_of(parser, words) or e.usage
            hint = suggestion(parser, words, str(e))
            if hint:
                raise UsageError(f"{e}{hint}", usage=e.usage) from None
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
    except KeyboardInterrupt as e:  # a second stop signal where nothing was left to keep, or no handler of ours
        signum = getattr(e, "signum", signal.SIGINT)
        print(f"mjconsensus: stopped by {signal_name(signum)}", file=sys.stderr)
        return EXIT_STATUS.get(signum, 130)
    except MemoryError as e:  # e.g. numpy's "Unable to allocate ..." where the estimate before the run fell short
        print(
            f"mjconsensus: error: out of memory: {' '.join(str(e).split()) or 'an allocation failed'}", file=sys.stderr
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
