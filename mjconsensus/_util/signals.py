"""Ctrl-C, SIGTERM and SIGHUP as a flag that long work polls, so that no request to stop is lost.

Python's default SIGINT handler raises ``KeyboardInterrupt`` wherever the main thread is
when the handler runs. If that is inside a garbage-collector callback, a ``__del__`` or a
weakref callback, the interpreter reports the exception as "ignored" and carries on: the
press is gone and a long run finishes as if nothing happened. SIGTERM and SIGHUP kill the
process outright by default, losing everything it had finished.

While :func:`stop_requests` is active, the first of its signals only records the request
(:attr:`StopRequest.signum`); the simulation loops and the video rendering check it between
steps and stop there themselves, and what was computed is still written. A second signal
raises :class:`StopNow` (a ``KeyboardInterrupt``) at once, for work that does not poll, except
inside :func:`shielded` blocks (putting a finished file in place, removing a temporary one),
which it interrupts when they end.

Only default dispositions are replaced (SIGINT's ``default_int_handler``, SIGTERM's and
SIGHUP's ``SIG_DFL``, or :func:`raise_stop`, which the console entry point installs for them),
and only in the main thread (the one place a handler can be installed). Elsewhere, or when the
process ignores a signal (``nohup``) or has its own handler, that signal behaves as it did, so
the loops keep their ``except KeyboardInterrupt`` too.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = [
    "STOP_SIGNALS",
    "EXIT_STATUS",
    "StopRequest",
    "StopNow",
    "stop_requests",
    "ctrl_c_flag",
    "shielded",
    "signal_name",
    "raise_stop",
    "stop_at_once",
    "stop_pending",
    "bounded_call",
    "ThreadCall",
    "ABANDONED",
    "PEER_GRACE_S",
]

STOP_SIGNALS: tuple[int, ...] = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)
EXIT_STATUS = {s: 128 + int(s) for s in STOP_SIGNALS}  # 130, 143, 129: what a shell reports for them


def signal_name(signum: int) -> str:
    """``"SIGTERM"`` for 15: the name of a signal number (``"signal N"`` for one without a name)."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class StopNow(KeyboardInterrupt):
    """A second stop signal: stop at once. ``signum`` is the signal that asked for it."""

    def __init__(self, signum: int):
        super().__init__(signal_name(signum))
        self.signum = signum


class StopRequest:
    """The stop requests received while :func:`stop_requests` is active.

    ``signum``: the first signal received (None: none yet); ``count``: how many arrived;
    ``immediate``: set it while the work has nothing to keep (reading and checking input), and
    the first signal, recorded all the same, raises :class:`StopNow` at once too.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.count = 0
        self.immediate = False

    def __call__(self) -> bool:
        """True once a stop was requested (the loops' ``pressed()``)."""
        return self.signum is not None

    @property
    def exit_status(self) -> int | None:
        """128 + the first signal's number (130 SIGINT, 143 SIGTERM, 129 SIGHUP), None if none came."""
        return None if self.signum is None else EXIT_STATUS.get(self.signum, 128 + int(self.signum))

    @property
    def name(self) -> str:
        return "" if self.signum is None else signal_name(self.signum)


_active: list[StopRequest] = []  # innermost last
_shield_depth = 0
_pending: int | None = None  # a second signal that arrived inside a shielded block


@contextmanager
def shielded() -> Iterator[None]:
    """A second stop signal inside this block raises :class:`StopNow` only when the block ends.

    For the few statements that must not be cut in two: a rename into place, removing a
    temporary file. Nested blocks are fine. Signal handlers run in the main thread only, so in
    any other thread (a pool of workers writing files) this does nothing.
    """
    global _shield_depth, _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _shield_depth += 1
    try:
        yield
    finally:
        _shield_depth -= 1
    if _shield_depth == 0 and _pending is not None:
        signum, _pending = _pending, None
        raise StopNow(signum)


def _default(signum: int) -> object:
    return signal.default_int_handler if signum == signal.SIGINT else signal.SIG_DFL


def raise_stop(signum: int, frame: object) -> None:
    """The handler of SIGTERM and SIGHUP from the console entry point on, until a command's own
    :func:`stop_requests` takes over (which replaces it as it does a default): stop at once, as
    SIGINT's default handler does, so that the command ends in one line instead of dying."""
    raise StopNow(signum)


@contextmanager
def stop_at_once() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`StopNow` (:func:`raise_stop`) inside the block, where
    their disposition is the default (SIGINT's default already raises ``KeyboardInterrupt``), and
    get back what they had afterwards. A signal the process ignores (``nohup``) stays ignored;
    outside the main thread nothing changes. :func:`stop_requests` inside replaces them as it
    does a default."""
    previous = {}
    for s in STOP_SIGNALS:
        if s != signal.SIGINT and threading.current_thread() is threading.main_thread():
            if signal.getsignal(s) is _default(s):
                previous[s] = signal.signal(s, raise_stop)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _replaceable(signum: int) -> bool:
    handler = signal.getsignal(signum)
    return handler is _default(signum) or handler is raise_stop


@contextmanager
def stop_requests(signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[StopRequest]:
    """Yield a :class:`StopRequest` that records ``signals`` (default SIGINT, SIGTERM, SIGHUP).

    Nested inside another, it yields the outer one: a request is seen by every loop.
    """
    global _pending
    if _active:
        yield _active[-1]
        return
    req = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield req
        return

    def handler(signum, frame):
        global _pending
        req.count += 1
        if req.signum is None:
            req.signum = signum
            if not req.immediate:
                return
        if _shield_depth:
            _pending = signum
            return
        raise StopNow(signum)

    installed = {}
    for s in signals:
        if _replaceable(s):
            installed[s] = signal.signal(s, handler)
    _active.append(req)
    try:
        yield req
    finally:
        _active.remove(req)
        for s, previous in installed.items():
            signal.signal(s, previous)
        _pending = None


@contextmanager
def ctrl_c_flag() -> Iterator[StopRequest]:
    """Yield a function that tells whether a stop was requested (Ctrl-C, or inside
    :func:`stop_requests` any of its signals). Outside any :func:`stop_requests` it records
    SIGINT only, from entering the block."""
    with stop_requests((signal.SIGINT,)) as req:
        yield req


def stop_pending() -> int | None:
    """The first stop signal received, if a :func:`stop_requests` block is active and one arrived."""
    return _active[-1].signum if _active else None


PEER_GRACE_S = 0.5  # after a stop signal: how long a wait on another program may still take

# Objects that another program holds up (a rerun stream a silent viewer never answers, a Dask
# cluster whose start never ends): dropping or closing them, at the latest as the interpreter
# finalises, would block for ever, so the command's process ends without finalising them
# (mjconsensus.cli.entry: os._exit, after its outputs are written and its streams flushed).
ABANDONED: list[object] = []


class ThreadCall:
    """``fn()`` running in a daemon thread: :attr:`done` is set when it has returned or raised;
    :meth:`result` gives what it returned, or raises what it raised (once done)."""

    def __init__(self, fn: Callable[[], object], name: str) -> None:
        self.done = threading.Event()
        self._got: list[object] = []
        self._error: list[BaseException] = []

        def target() -> None:
            try:
                self._got.append(fn())
            except BaseException as e:  # handed to the waiting thread
                self._error.append(e)
            finally:
                self.done.set()

        threading.Thread(target=target, name=name, daemon=True).start()

    def result(self) -> Any:
        """What ``fn`` returned; what it raised is raised here."""
        if self._error:
            raise self._error[0]
        return self._got[0]


def bounded_call(
    fn: Callable[[], object],
    timeout_s: float,
    *,
    name: str = "mjconsensus-wait",
    interruptible: bool = True,
    peer: bool = False,
) -> bool:
    """Call ``fn`` in a daemon thread and wait for it at most ``timeout_s`` seconds; True if it returned.

    For a native call that can block for ever (rerun's ``disconnect`` from a peer that accepted
    the connection and never answers): the wait is in slices, so signal handlers run in the main
    thread meanwhile (a second stop signal raises :class:`StopNow` here), and, if
    ``interruptible``, a stop signal arriving during the wait ends it (one that came before does
    not: the output being finished is finished). ``peer``: the wait is for another program (a
    viewer taking the data, a connection closing): after a stop signal the call gets at most
    :data:`PEER_GRACE_S` (a viewer that answers takes the rest of the run in that time; one that
    does not holds the command no longer), and a stop arriving during the wait ends it. An exception from
    ``fn`` is raised here. A call given up on is left running in its thread (it cannot be
    cancelled); the caller says so.
    """
    signals_before = _active[-1].count if _active else 0
    if peer:
        interruptible = True
        if signals_before:  # a stop came before the call: a short grace, not the whole wait
            timeout_s = min(timeout_s, PEER_GRACE_S)
    call = ThreadCall(fn, name)
    deadline = time.monotonic() + timeout_s
    while not call.done.wait(min(0.05, max(0.0, deadline - time.monotonic()))):
        if time.monotonic() >= deadline:
            return False
        if interruptible and _active and _active[-1].count > signals_before:
            return False
    call.result()
    return True
