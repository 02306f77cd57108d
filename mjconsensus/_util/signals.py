"""Ctrl-C as a flag that the simulation loops poll, so that no press is lost.

Python's default SIGINT handler raises ``KeyboardInterrupt`` wherever the main thread is
when the handler runs. If that is inside a garbage-collector callback, a ``__del__`` or a
weakref callback, the interpreter reports the exception as "ignored" and carries on: the
press is gone and a long run finishes as if nothing happened. While :func:`ctrl_c_flag` is
active the handler only records the press; the loops check it between steps and stop there
themselves. A second press raises ``KeyboardInterrupt`` as usual, for a loop that is stuck
somewhere that does not poll.

Only Python's default handler is replaced, and only in the main thread (the one place a
handler can be installed). Elsewhere, or when the process ignores SIGINT or has its own
handler, the flag stays down and Ctrl-C behaves as it did, so the loops keep their
``except KeyboardInterrupt`` too.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def ctrl_c_flag() -> Iterator[Callable[[], bool]]:
    """Yield a function that tells whether Ctrl-C was pressed since entering the block."""
    pressed = False

    def handler(signum, frame):
        nonlocal pressed
        if pressed:
            raise KeyboardInterrupt
        pressed = True

    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield lambda: False
        return
    signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: pressed
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
