"""The command line, the top layer: ``mjconsensus run | scenarios | show | topology | bench | compare``,
``sweep | sweep-report``.

:func:`main` is the console entry point. It imports the command's modules itself (numpy,
scipy and the parser take about 0.4 s), so that Ctrl-C while they load ends in one line and
exit status 130, not in a traceback from the middle of an import.
"""

from __future__ import annotations

import contextlib
import sys

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """The ``mjconsensus`` command on ``argv`` (default ``sys.argv[1:]``); returns the exit status
    (:func:`mjconsensus.cli.app.main`)."""
    try:
        from mjconsensus.cli.app import main as command
    except KeyboardInterrupt:
        return _interrupted("before the command started; nothing was done")
    try:
        return command(argv)
    except KeyboardInterrupt:  # in the moments before or after the command's own handlers
        return _interrupted("")


def _interrupted(when: str) -> int:
    with contextlib.suppress(OSError, ValueError):  # stderr may be closed
        print(f"mjconsensus: stopped by SIGINT{' ' + when if when else ''}", file=sys.stderr, flush=True)
    return 130
