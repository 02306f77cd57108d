"""The command's own stdout and stderr, made safe to fail: a closed or broken stream never
raises into the command (or at interpreter exit), and the failure is remembered for the exit status.

Two cases are covered. A descriptor 0, 1 or 2 that is closed when the command starts is
opened on ``/dev/null``, so that no file the command opens later takes its number (a child
process such as ffmpeg would otherwise print into it). A write or flush that fails (EPIPE from
a closed pipe, ENOSPC from ``/dev/full``, EIO from a hung-up terminal, EBADF) is recorded and the
text is dropped; if the wrapped stream writes to the process's own descriptor, that descriptor is
pointed at ``/dev/null`` so that later writes and the interpreter's final flush succeed.

The wrapper owns nothing: it never closes the stream it wraps, and it touches a descriptor only
while its block runs and only if the wrapped stream is that descriptor's. A wrapped stream that
is not (pytest's capture, a StringIO) may be closed before the wrapper is collected; that closing
must not send the process's real stdout to ``/dev/null``.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field

__all__ = ["GuardedStream", "StreamFailures", "guarded_streams"]


class GuardedStream(io.TextIOBase):
    """A text stream that passes writes to ``inner`` until one fails, then drops them."""

    def __init__(self, inner, name: str, fd: int, failed: OSError | None = None):
        self._inner, self._name, self._fd = inner, name, fd
        self.failure: OSError | None = failed
        self.guarding = True  # False once the block of guarded_streams has ended

    def fail(self, e: BaseException) -> None:
        """Record ``e`` as this stream's failure; while guarding, hold the process's descriptor on
        ``/dev/null`` if the wrapped stream writes to it (a closed wrapped stream, ValueError, does not)."""
        if self.failure is None:
            self.failure = e if isinstance(e, OSError) else OSError(errno.EBADF, str(e))
        if self.guarding and self._writes_to_own_descriptor():
            with contextlib.suppress(OSError):
                null = os.open(os.devnull, os.O_WRONLY)
                os.dup2(null, self._fd)
                os.close(null)

    def _writes_to_own_descriptor(self) -> bool:
        try:
            return self._inner is not None and self._inner.fileno() == self._fd
        except (OSError, ValueError, AttributeError):  # no descriptor (io.UnsupportedOperation), or closed
            return False

    def close(self) -> None:
        """Nothing to do: the wrapped stream is not the wrapper's to flush or close (the collector calls this)."""

    def __del__(self) -> None:
        pass

    def write(self, text: str) -> int:
        if self.failure is None and self._inner is not None:
            try:
                self._inner.write(text)
            except (OSError, ValueError) as e:  # ValueError: the file object was closed
                self.fail(e)
        return len(text)

    def flush(self) -> None:
        if self.failure is None and self._inner is not None:
            try:
                self._inner.flush()
            except (OSError, ValueError) as e:
                self.fail(e)

    def isatty(self) -> bool:
        try:
            return self.failure is None and self._inner is not None and self._inner.isatty()
        except (OSError, ValueError):
            return False

    def fileno(self) -> int:
        return self._fd

    def writable(self) -> bool:
        return True

    @property
    def encoding(self):  # type: ignore[override]
        return getattr(self._inner, "encoding", "utf-8")

    @property
    def errors(self):  # type: ignore[override]
        return getattr(self._inner, "errors", "strict")

    @property
    def name(self) -> str:
        return self._name


@dataclass
class StreamFailures:
    """What went wrong with the command's own streams: ``{"stdout": OSError, ...}`` (empty if nothing)."""

    streams: dict[str, GuardedStream] = field(default_factory=dict)

    @property
    def failed(self) -> dict[str, OSError]:
        return {name: s.failure for name, s in self.streams.items() if s.failure is not None}


def _reserve(fd: int) -> bool:
    """Open ``/dev/null`` on ``fd`` if it is closed; True if it was."""
    try:
        os.fstat(fd)
        return False
    except OSError:
        pass
    null = os.open(os.devnull, os.O_RDWR)
    if null != fd:
        os.dup2(null, fd)
        os.close(null)
    return True


@contextlib.contextmanager
def guarded_streams() -> Iterator[StreamFailures]:
    """Replace ``sys.stdout`` and ``sys.stderr`` by :class:`GuardedStream` for the block."""
    closed = {fd: _reserve(fd) for fd in (0, 1, 2)}
    saved = sys.stdout, sys.stderr
    out = StreamFailures()
    for name, fd, inner in (("stdout", 1, sys.stdout), ("stderr", 2, sys.stderr)):
        failed = OSError(errno.EBADF, "it was closed when the command started") if closed[fd] else None
        out.streams[name] = GuardedStream(None if closed[fd] else inner, name, fd, failed)
    sys.stdout, sys.stderr = out.streams["stdout"], out.streams["stderr"]
    try:
        yield out
    finally:
        for s in out.streams.values():
            s.flush()
            s.guarding = False
        sys.stdout, sys.stderr = saved  # a failed one writes to /dev/null now, so the final flush succeeds
