"""The checks made on a run's output paths before the run starts (the outputs: :mod:`~mjconsensus.outputs.registry`)."""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from mjconsensus._util.files import check_not_inputs, is_stream

__all__ = ["check_files", "check_output_file"]


def check_files(given: list[tuple[str, Path]], *, inputs: tuple[Path, ...] = ()) -> None:
    """Refuse (``ValueError``) outputs ``(name, path)`` that cannot be written where they are to go.

    No two outputs on one file, none on an input (``inputs``: the scenario file), each one
    writable (:func:`check_output_file`). Nothing is left behind: missing folders are not
    created here (the writers make them, and remove them again if the write fails), and a probe
    file is removed at once. Streams (``/dev/null``, ``/dev/stdout``, a FIFO) are not compared.
    Any ``OSError`` while looking at a path (a name too long, a loop of symbolic links) is a
    ``ValueError`` naming the output.
    """
    for kind, path in given:
        _no_nul(path, kind)
    check_not_inputs(given, [("scenario file", source) for source in inputs])
    for kind, path in given:
        check_output_file(path, kind)


def check_output_file(path: Path, kind: str) -> None:
    """Refuse (``ValueError``, one line naming ``kind`` and ``path``) an output that cannot be written.

    A regular file: it must not be a folder, the nearest folder above it that exists must
    be a folder, and it must open for writing: an existing file is opened for appending and
    closed (its contents and time stamp stay as they were), a new one is created exclusively
    and removed again (in its folder, or in the nearest existing folder above it, since the
    folders are made only when the output is written). A stream: a pipe is taken as it is (its
    reader may come later; the writer waits a bounded time), a character device is opened
    without blocking and closed; a socket or a block device is refused.
    """
    path = Path(path)
    _no_nul(path, kind)
    try:
        if path.is_dir():
            raise ValueError(f"{kind} path {path} is a directory; expected a file name")
        if is_stream(path):
            _check_stream(path, kind)
            return
        folder = _nearest_folder(path, kind)
        if folder == path.parent:
            _probe_writable(path)
        else:
            _probe_folder(folder)
    except OSError as e:
        raise ValueError(f"cannot write the {kind} to {path}: {e.strerror or e}") from None


def _no_nul(path: Path, kind: str) -> None:
    if "\0" in str(path):
        raise ValueError(f"cannot write the {kind} to {str(path)!r}: a path cannot hold a NUL character")


def _nearest_folder(path: Path, kind: str) -> Path:
    """The nearest existing ancestor of ``path``; ``ValueError`` if it is not a folder."""
    for d in (path.parent, *path.parent.parents):
        try:
            st = os.stat(d)
        except (FileNotFoundError, NotADirectoryError):
            continue
        if not stat.S_ISDIR(st.st_mode):
            raise ValueError(f"cannot create the folder for the {kind} ({path.parent}): {d} is not a folder")
        return d
    return Path(os.sep)  # pragma: no cover  (the root always exists)


def _check_stream(path: Path, kind: str) -> None:
    try:
        mode = os.stat(path).st_mode
    except OSError as e:
        raise ValueError(f"cannot write the {kind} to {path}: {e.strerror or e}") from None
    if stat.S_ISSOCK(mode) or stat.S_ISBLK(mode):
        what = "a socket" if stat.S_ISSOCK(mode) else "a block device"
        raise ValueError(f"{kind} path {path} is {what}; expected a file, a pipe or a character device")
    if stat.S_ISFIFO(mode):
        if not os.access(path, os.W_OK):
            raise ValueError(f"cannot write the {kind} to {path}: Permission denied")
        return
    os.close(os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NONBLOCK | os.O_NOCTTY))


def _probe_writable(path: Path) -> None:
    """An existing file must open for writing (appending leaves it as it is), and the folder it is
    in (a symbolic link's target's) must take a new file: the output is written beside it and
    renamed over it (:func:`~mjconsensus._util.files.atomic_output`)."""
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_APPEND))
    except FileNotFoundError:  # a new file, or a dangling symbolic link: the file writing would create
        pass
    _probe_folder(Path(os.path.realpath(path)).parent)


def _probe_folder(folder: Path) -> None:
    """Can a folder (and so a file) be made in ``folder``? A probe file is made there and removed."""
    try:
        fd, name = tempfile.mkstemp(prefix=".mjconsensus-probe-", dir=folder)
    except OSError as e:  # the reason is the folder's, not the output's (ENOENT in /proc names no missing file)
        raise OSError(e.errno, f"cannot create a file in {folder} ({e.strerror})") from None
    os.close(fd)
    os.unlink(name)
