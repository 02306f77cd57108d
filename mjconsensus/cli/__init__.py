"""The command line, the top layer: ``mjconsensus run | scenarios | show | topology | bench | compare``,
``sweep | sweep-report``.

:func:`main` is the console entry point. It imports the command's modules itself (numpy,
scipy and the parser take about half a second), and from its first line until the command's
own handlers take over (:func:`~mjconsensus._util.signals.stop_requests`), SIGTERM and SIGHUP
stop it as Ctrl-C does: one line and exit status 130, 143 or 129, not a traceback from the
middle of an import or a silent death.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys

from mjconsensus._util.signals import signal_name, stop_at_once

__all__ = ["entry", "main"]


def main(argv: list[str] | None = None) -> int:
    """The ``mjconsensus`` command on ``argv`` (default ``sys.argv[1:]``); returns the exit status
    (:func:`mjconsensus.cli.app.main`)."""
    with stop_at_once():
        try:
            from mjconsensus.cli.app import main as command
        except KeyboardInterrupt as e:
            return _interrupted(getattr(e, "signum", signal.SIGINT), "before the command started; nothing was done")
        try:
            return command(argv)
        except KeyboardInterrupt as e:  # in the moments before or after the command's own handlers
            return _interrupted(getattr(e, "signum", signal.SIGINT), "")


def entry() -> None:
    """The console script and ``python -m mjconsensus``: :func:`main`, then exit with its status.

    A viewer or server that never answered, or a Dask cluster whose start never ended, leaves
    objects whose finalisers would wait for ever (:data:`mjconsensus._util.signals.ABANDONED`);
    then, every output being written and the standard streams flushed, the process ends without
    finalising them.
    """
    from mjconsensus._util.signals import ABANDONED

    code = main()
    if ABANDONED:
        _end_now(code)
    sys.exit(code)


def _end_now(code: int) -> None:
    """End the process with exit status ``code`` without finalising what is abandoned
    (:func:`entry`), after flushing the standard streams and unlinking the semaphores of
    :mod:`multiprocessing`, as a normal exit does first (else its resource tracker warns of
    leaked ones)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            stream.flush()
    util = sys.modules.get("multiprocessing.util")
    if util is not None:
        with contextlib.suppress(Exception):
            util._run_finalizers(0)
    os._exit(code)


def _interrupted(signum: int, when: str) -> int:
    with contextlib.suppress(OSError, ValueError):  # stderr may be closed
        print(f"mjconsensus: stopped by {signal_name(signum)}{' ' + when if when else ''}", file=sys.stderr, flush=True)
    return 128 + int(signum)
