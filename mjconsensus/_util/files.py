"""File-system helpers: outputs put in place whole or not at all, streams with a bounded wait.

Every file the package writes goes through :func:`atomic_output` (or :func:`write_atomic` for
bytes in hand), so that no destination ever holds a partial, empty or corrupt file. Reading
goes through :func:`read_bounded` where a path may be a pipe or a device.

Streams are the destinations that cannot be replaced by renaming: pipes (FIFOs), character
devices (``/dev/null``, ``/dev/full``, a terminal) and the names of the process's own
descriptors (``/dev/stdout``, ``/dev/stderr``, ``/dev/fd/N``, ``/proc/self/fd/N``, even when
they lead to a regular file). They are written in one pass after the content is complete,
never waiting more than :func:`stream_wait` seconds (10, or ``$MJCONSENSUS_STREAM_WAIT``) for a reader.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import select
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import BinaryIO

from mjconsensus._util.signals import shielded

__all__ = [
    "STREAM_WAIT_S",
    "stream_wait",
    "is_special",
    "is_stream",
    "names_directory",
    "atomic_output",
    "write_atomic",
    "piped_output",
    "PIPED_OUTPUT",
    "write_stream",
    "read_bounded",
    "TooLarge",
    "temporary_name_pattern",
    "clear_stale_temporaries",
    "same_file",
    "check_not_inputs",
]

STREAM_WAIT_S = 10.0  # longest wait for a pipe's reader or writer to appear or make progress [s]


def stream_wait() -> float:
    """:data:`STREAM_WAIT_S`, or the seconds in ``$MJCONSENSUS_STREAM_WAIT`` if that is a positive number."""
    try:
        value = float(os.environ.get("MJCONSENSUS_STREAM_WAIT", ""))
    except ValueError:
        return STREAM_WAIT_S
    return value if 0 < value < float("inf") else STREAM_WAIT_S


_CHUNK = 1 << 16
_DESCRIPTOR_NAMES = re.compile(r"/dev/(stdin|stdout|stderr|fd/\d+)|/proc/(self|thread-self|\d+)/fd/\d+")


class TooLarge(ValueError):
    """A file or stream holds more than the reader's limit; ``limit`` is that limit in bytes."""

    def __init__(self, limit: int):
        super().__init__(f"more than {limit:,} bytes")
        self.limit = limit


def is_special(path: str | os.PathLike) -> bool:
    """An existing path that is neither a regular file nor a folder: a device, a pipe or a socket."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def is_stream(path: str | os.PathLike) -> bool:
    """Whether writing ``path`` means writing a stream, not replacing a file (see the module docstring)."""
    return bool(_DESCRIPTOR_NAMES.fullmatch(os.path.abspath(os.fspath(path)))) or is_special(path)


def names_directory(text: str | os.PathLike) -> bool:
    """A path that can only name a folder: it ends in ``/`` (or ``/.``, ``/..``), or is ``.``/``..``.

    ``pathlib.Path`` drops a trailing ``/``, so this must see the text as the user gave it.
    """
    text = os.fspath(text)
    return text.endswith(os.sep) or os.path.basename(text) in (".", "..")


def temporary_name_pattern(dest: str | os.PathLike) -> str:
    """A glob for the temporary files :func:`atomic_output` makes beside ``dest``."""
    name = Path(dest).name
    return f".{name[:100]}.*.tmp{Path(name).suffix}"


_TEMPORARY_TAG = re.compile(r"(\d+)-[0-9a-f]{8}")  # the middle of a temporary name: the writer's pid, a random part


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):  # another user's process, or not a pid here
        return True
    return True


def clear_stale_temporaries(dest: str | os.PathLike) -> list[Path]:
    """Remove the temporary files beside ``dest`` that a writer killed part way left (SIGKILL, a crash).

    A temporary name carries its writer's process id; one whose process no longer exists is
    removed (a live process's, another user's, or one not of this form is left alone). Returns
    what was removed. :func:`atomic_output` calls it before each write, so a killed run's leftover
    lasts only until the next write of the same file.
    """
    target = Path(dest)
    removed = []
    with contextlib.suppress(OSError):
        for path in target.parent.glob(temporary_name_pattern(target)):
            middle = path.name[len(f".{target.name[:100]}.") :].split(".tmp", 1)[0]
            m = _TEMPORARY_TAG.fullmatch(middle)
            if m and not _pid_alive(int(m.group(1))):
                with contextlib.suppress(OSError):
                    path.unlink()
                    removed.append(path)
    return removed


def _temporary_beside(target: Path, suffix: str) -> tuple[Path, int]:
    """Create a new empty file beside ``target`` (permissions as ``open`` would give, umask applied),
    named with this process's id so that a later writer can tell it was left by a killed one."""
    for _ in range(100):
        tmp = target.with_name(f".{target.name[:100]}.{os.getpid()}-{secrets.token_hex(4)}.tmp{suffix}")
        try:
            return tmp, os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as e:  # say it is the folder: ENOENT in /proc, or EACCES, names no file the user gave
            raise OSError(e.errno, f"cannot create a file in {target.parent} ({e.strerror})", str(tmp)) from None
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(target))  # pragma: no cover


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a folder; the rename itself is done
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(dest: str | os.PathLike, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path to write ``dest``'s new content to; it becomes ``dest`` only if the block ends normally.

    For a regular file (the usual case) the temporary file is beside ``dest``, named
    ``.<name>.<pid>-<random>.tmp<suffix>`` (``suffix`` defaults to ``dest``'s, for writers that pick a
    format by the extension). When the block ends normally it is flushed to disk (fsync) and
    renamed over ``dest`` in one step, and the folder is synced. When the block raises anything
    (an ``OSError`` such as ENOSPC, ``KeyboardInterrupt``, ``SystemExit``) the temporary file is
    removed, and so are the folders this call created for it: ``dest`` is left exactly as it
    was. A symbolic link is followed (its target is replaced, the link stays). A path ending
    in ``/`` names a folder and raises ``IsADirectoryError``.

    For a stream (:func:`is_stream`: a pipe, a device, ``/dev/stdout``) the content is made in
    a temporary file in the system's temporary folder and then copied to the stream by
    :func:`write_stream` (a stream cannot be replaced, so a failure part way through that copy
    leaves part of it written).

    Any writer that takes a path can use it, for instance a table::

        with atomic_output("sweep/results.parquet") as tmp:
            pyarrow.parquet.write_table(table, tmp)

    A second stop signal (:mod:`~mjconsensus._util.signals`) during the rename or the clean-up
    waits until they are done.
    """
    if names_directory(dest):
        raise IsADirectoryError(errno.EISDIR, "a path ending in '/' names a folder, expected a file name", str(dest))
    dest = Path(dest)
    if is_stream(dest):
        fd, name = tempfile.mkstemp(prefix="mjconsensus-", suffix=suffix or dest.suffix)
        os.close(fd)
        staged = Path(name)
        try:
            yield staged
            with open(staged, "rb") as source:
                write_stream(dest, source)
        finally:
            with shielded():
                staged.unlink(missing_ok=True)
        return
    target = Path(os.path.realpath(dest)) if os.path.islink(dest) else dest
    folder = target.parent
    made = [d for d in (folder, *folder.parents) if not os.path.lexists(d)]
    committed = False
    tmp: Path | None = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        clear_stale_temporaries(target)
        tmp, fd = _temporary_beside(target, dest.suffix if suffix is None else suffix)
        try:
            with contextlib.suppress(FileNotFoundError):
                os.fchmod(fd, stat.S_IMODE(os.stat(target).st_mode))  # a replaced file keeps its permissions
        finally:
            os.close(fd)
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        with shielded():
            os.replace(tmp, target)
            committed = True
        _fsync_folder(folder)
    finally:
        if not committed:
            with shielded():
                if tmp is not None:
                    tmp.unlink(missing_ok=True)
                for d in made:  # innermost first; a folder something else now uses stays
                    with contextlib.suppress(OSError):
                        d.rmdir()


def write_atomic(dest: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``dest`` through :func:`atomic_output`; returns ``dest`` as a Path."""
    with atomic_output(dest) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC)
        try:
            _write_all(fd, data)
        finally:
            os.close(fd)
    return Path(dest)


def _write_all(fd: int, data: bytes | memoryview) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


# A writer in this process can reach a pipe by a path (``/proc/self/fd/N``) on Linux only.
PIPED_OUTPUT = sys.platform.startswith("linux") and os.path.isdir("/proc/self/fd")
_PIPE_BYTES = 1 << 20  # the pipe's capacity asked for (Linux allows up to 1 MiB without privileges)
_O_DIRECT = getattr(os, "O_DIRECT", 0)  # 0 where the platform has none


class _Drain(threading.Thread):
    """Copies a pipe into a file until the pipe ends; a failed write is kept (``error``), and
    the pipe is still read to its end (``discard``: without writing), so its writer never waits.

    ``dest`` may be open with ``O_DIRECT``: whole chunks of :data:`_PIPE_BYTES` from a
    page-aligned buffer go to the disk without the page cache, the last part (and every write
    after one the file system refused so) through it."""

    def __init__(self, source: int, dest: int) -> None:
        super().__init__(name="mjconsensus-pipe", daemon=True)
        self.source, self.dest = source, dest
        self.error: OSError | None = None
        self.discard = False
        self.carried = 0  # bytes read from the pipe

    def _write(self, data: memoryview) -> None:
        if self.error is not None or self.discard:
            return
        try:
            start = os.lseek(self.dest, 0, os.SEEK_CUR)
            try:
                _write_all(self.dest, data)
            except OSError as e:
                if e.errno != errno.EINVAL or not self._buffered():
                    raise
                done = os.lseek(self.dest, 0, os.SEEK_CUR) - start  # O_DIRECT refused here: the rest
                _write_all(self.dest, data[done:])  # through the page cache
        except OSError as e:
            self.error = e

    def _buffered(self) -> bool:
        """Turn ``O_DIRECT`` off for ``dest``; False if it was not on."""
        import fcntl

        flags = fcntl.fcntl(self.dest, fcntl.F_GETFL)
        if not flags & _O_DIRECT:
            return False
        fcntl.fcntl(self.dest, fcntl.F_SETFL, flags & ~_O_DIRECT)
        return True

    def run(self) -> None:
        import mmap

        buf = mmap.mmap(-1, _PIPE_BYTES)  # page-aligned, as O_DIRECT needs
        view = memoryview(buf)
        fill = 0
        try:
            while n := os.readv(self.source, [view[fill:]]):
                self.carried += n
                fill += n
                if fill == _PIPE_BYTES:
                    self._write(view)
                    fill = 0
            if fill and self.error is None and not self.discard:
                with contextlib.suppress(OSError):
                    self._buffered()  # the last part is not a whole block
                self._write(view[:fill])
        except OSError as e:  # pragma: no cover - reading a pipe of our own does not fail
            self.error = self.error or e
        finally:  # the buffer is freed with its last view (an error's traceback may hold one)
            os.close(self.source)
            os.close(self.dest)


def _open_direct(path: Path) -> int:
    """``path`` open for writing, with ``O_DIRECT`` where the file system takes it: a file that is
    synced before it is renamed need not pass through the page cache (whose first use of fresh
    memory was the larger part of writing a recording on a VM)."""
    if _O_DIRECT:
        try:
            return os.open(path, os.O_WRONLY | os.O_TRUNC | _O_DIRECT)
        except OSError as e:
            if e.errno != errno.EINVAL:
                raise
    return os.open(path, os.O_WRONLY | os.O_TRUNC)


@contextlib.contextmanager
def piped_output(dest: str | os.PathLike, *, if_empty: str | None = None) -> Iterator[str]:
    """Yield the name of a pipe (``/proc/self/fd/N``) whose content becomes ``dest``, through
    :func:`atomic_output`, once the block ends normally (Linux only: :data:`PIPED_OUTPUT`).

    For a library that writes a file by its name in threads of its own (rerun's file sink): a
    thread of ours copies the pipe into the temporary file as the library writes, so a failed
    write (a full disk, a file size limit) is reported here, as ``OSError`` when the block
    ends, and never reaches the library (rerun's file sink logs multi-line errors and hangs
    when its own write fails). The writer must close its end of the pipe before the block
    ends (rerun: ``disconnect``); the block's end waits for that. If the block raises, the
    temporary file is removed and what the writer still sends is read and dropped.
    ``if_empty``: the message of the ``OSError`` raised, instead of writing an empty file, if
    the pipe carried nothing.
    """
    with atomic_output(dest) as tmp:
        fd = _open_direct(tmp)
        try:
            r, w = os.pipe()
        except BaseException:
            os.close(fd)
            raise
        with contextlib.suppress(OSError, AttributeError):  # a smaller pipe only costs more wake-ups
            import fcntl

            fcntl.fcntl(w, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
        drain = _Drain(r, fd)
        drain.start()
        try:
            yield f"/proc/self/fd/{w}"
        except BaseException:
            drain.discard = True
            os.close(w)
            raise
        os.close(w)
        drain.join()  # the pipe's end: the writer closed its end too
        if drain.error is not None:
            raise drain.error
        if if_empty is not None and not drain.carried:
            raise OSError(if_empty)


def _open_stream(path: Path, wait: float) -> int:
    """Open a stream for writing without blocking; a pipe without a reader is retried up to ``wait`` s."""
    deadline = time.monotonic() + wait
    while True:
        try:
            return os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NONBLOCK | os.O_NOCTTY)
        except OSError as e:
            if e.errno != errno.ENXIO or not stat.S_ISFIFO(os.stat(path).st_mode):
                raise
            if time.monotonic() >= deadline:
                raise TimeoutError(
                    errno.ETIMEDOUT, f"no process opened the pipe for reading within {wait:g} s", str(path)
                ) from None
            time.sleep(0.05)


def write_stream(path: str | os.PathLike, source: BinaryIO, *, wait: float | None = None) -> None:
    """Copy the binary file object ``source`` to the stream ``path``, appending, never blocking for long.

    A pipe's reader has ``wait`` seconds (default :func:`stream_wait`) to appear and, at every
    point, ``wait`` seconds to take more data; otherwise ``TimeoutError``. Python's own stdout and
    stderr are flushed first, so that what was printed comes before.
    """
    wait = stream_wait() if wait is None else wait
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            if stream is not None:
                stream.flush()
    path = Path(path)
    fd = _open_stream(path, wait)
    try:
        while chunk := source.read(_CHUNK):
            view = memoryview(chunk)
            while view:
                try:
                    view = view[os.write(fd, view) :]
                except BlockingIOError:
                    _, ready, _ = select.select([], [fd], [], wait)
                    if not ready:
                        raise TimeoutError(
                            errno.ETIMEDOUT, f"the reader took no data for {wait:g} s", str(path)
                        ) from None
    finally:
        os.close(fd)


def read_bounded(path: str | os.PathLike, *, limit: int, wait: float | None = None) -> bytes:
    """The bytes of the file ``path``: at most ``limit`` of them (else :class:`TooLarge`), within
    ``wait`` seconds (default :func:`stream_wait`).

    A regular file larger than ``limit`` is refused by its size, before reading. A pipe or a
    device is read until its end, for at most ``wait`` seconds in all (else ``TimeoutError``);
    a pipe nobody has opened for writing yet is waited for within the same time.
    """
    wait = stream_wait() if wait is None else wait
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(errno.EISDIR, "is a directory", str(path))
        if stat.S_ISREG(st.st_mode):
            if st.st_size > limit:
                raise TooLarge(limit)
            os.set_blocking(fd, True)
        fifo = stat.S_ISFIFO(st.st_mode)
        deadline = time.monotonic() + wait
        chunks: list[bytes] = []
        total = 0
        while True:
            try:
                chunk = os.read(fd, _CHUNK)
            except BlockingIOError:
                chunk = None
            if chunk:
                total += len(chunk)
                if total > limit:
                    raise TooLarge(limit)
                chunks.append(chunk)
                continue
            if chunk == b"" and not (fifo and not chunks):
                return b"".join(chunks)
            remaining = deadline - time.monotonic()  # a pipe with no data yet, or no writer yet
            if remaining <= 0:
                what = "the pipe's writer sent nothing" if fifo and not chunks else "the stream did not end"
                raise TimeoutError(errno.ETIMEDOUT, f"{what} within {wait:g} s", str(path))
            if chunk is None:
                select.select([fd], [], [], min(remaining, 0.25))
            else:
                time.sleep(min(remaining, 0.05))
    finally:
        os.close(fd)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """``a`` and ``b`` name one file: the same file (hard links too) or, if not both exist, the same
    resolved path (after ``..`` and symbolic links)."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return os.path.realpath(a) == os.path.realpath(b)  # realpath: no error on a symbolic-link loop


def check_not_inputs(
    outputs: Sequence[tuple[str, str | os.PathLike | None]], inputs: Sequence[tuple[str, str | os.PathLike | None]]
) -> None:
    """Refuse (``ValueError``, one line) an output that would be written over an input of the same
    command, or two outputs that name one file; every command calls this before it reads much.

    ``outputs`` and ``inputs``: ``(what, path)`` pairs, ``path`` None where not given. Streams
    (``/dev/stdout``, a pipe) are not compared: two outputs may go to one stream. An input that is
    a folder (a sweep's parts folder) also refuses any output inside it.
    """
    given = [(k, p) for k, p in outputs if p is not None and not is_stream(p)]
    sources = [(k, p) for k, p in inputs if p is not None and not is_stream(p)]
    for i, (kind, path) in enumerate(given):
        for other, other_path in given[:i]:
            if same_file(path, other_path):
                raise ValueError(
                    f"the {other} ({other_path}) and the {kind} ({path}) would be written to the "
                    "same file; give each output its own path"
                )
        for source_kind, source in sources:
            inside = os.path.isdir(source) and os.path.realpath(path).startswith(os.path.realpath(source) + os.sep)
            if same_file(path, source) or inside:
                raise ValueError(
                    f"the {kind} path {path} is {'inside ' if inside else ''}the {source_kind} ({source}), an input "
                    f"of this command; writing it would overwrite {'it' if not inside else 'what it holds'}"
                )
