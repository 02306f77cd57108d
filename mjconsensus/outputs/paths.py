"""Where a run's outputs go, and the checks made on those paths before the run starts."""

from __future__ import annotations

import os
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjconsensus._util.files import is_stream
from mjconsensus.scenarios.fields import OUTPUT_KEYS

__all__ = ["OutputPaths", "check_output_file"]


@dataclass(frozen=True)
class OutputPaths:
    summary: Path | None = None
    rrd: Path | None = None
    plot: Path | None = None
    video: Path | None = None
    rrd_max_rate_hz: float | None = None
    video_fps: float = 20.0
    video_size: tuple[int, int] = (640, 360)
    video_overlay: bool = True  # time, sigma(t) and the link-angle spread drawn on the video
    progress: bool | None = None  # rendering progress bar: None = only on a terminal

    def check(self, *, engine: str, discrete: bool, dt: float | None = None, inputs: tuple[Path, ...] = ()) -> None:
        """Refuse, before anything runs, outputs this run cannot write (``ValueError``).

        ``dt``: the run's sample time, which bounds the video's frame rate (a frame per sample
        at most). ``inputs``: files the run reads (the scenario file), which no output may overwrite.
        """
        self.check_options(engine=engine, discrete=discrete, dt=dt)
        self.check_files(inputs=inputs)

    def check_options(self, *, engine: str, discrete: bool, dt: float | None = None) -> None:
        """The part of :meth:`check` that does not touch the file system."""
        if self.video is not None and engine != "mujoco":
            raise ValueError(
                f"--video / [outputs] video ({self.video}) renders the MuJoCo arms; this run is on the {engine} engine"
            )
        if self.video is not None and not (np.isfinite(self.video_fps) and self.video_fps > 0):
            raise ValueError(f"--video-fps: expected a positive finite number, got {self.video_fps}")
        if self.video is not None and dt is not None and self.video_fps > (1 / dt) * (1 + 1e-9):
            raise ValueError(
                f"--video-fps {self.video_fps:g} is above the sample rate 1/dt = {1 / dt:g} Hz; a video "
                "has at most one frame per sample (lower --video-fps, or lower --dt)"
            )
        if self.video is not None:
            from mjconsensus.outputs.video import check_offscreen_rendering

            check_offscreen_rendering(f"--video / [outputs] video ({self.video})")
        if self.rrd_max_rate_hz is not None and discrete:
            raise ValueError("--rrd-max-rate is for continuous time; a discrete-time run records every step")
        if self.plot is not None:
            from mjconsensus.outputs.figures import plot_format

            try:
                plot_format(self.plot)
            except ValueError as e:
                raise ValueError(f"plot path {self.plot}: {e}") from None

    def check_files(self, *, inputs: tuple[Path, ...] = ()) -> None:
        """The part of :meth:`check` that compares the paths and probes them.

        Nothing is left behind: missing folders are not created here (the writers make them,
        and remove them again if the write fails), and a probe file is removed at once.
        Streams (``/dev/null``, ``/dev/stdout``, a FIFO) are not compared. Any ``OSError`` while
        looking at a path (a name too long, a loop of symbolic links) is a ``ValueError``
        naming the output.
        """
        given = [(kind, getattr(self, kind)) for kind in OUTPUT_KEYS if getattr(self, kind) is not None]
        for kind, path in given:
            _no_nul(path, kind)
        files = [(kind, path) for kind, path in given if not is_stream(path)]
        for i, (kind, path) in enumerate(files):
            for other, other_path in files[:i]:
                if _same_file(path, other_path):
                    raise ValueError(
                        f"the {other} ({other_path}) and the {kind} ({path}) would be written to the "
                        "same file; give each output its own path"
                    )
            for source in inputs:
                if _same_file(path, source):
                    raise ValueError(
                        f"the {kind} path {path} is the scenario file; writing it would overwrite the scenario"
                    )
        for kind, path in given:
            check_output_file(path, kind)


def _same_file(a: Path, b: Path) -> bool:
    """``a`` and ``b`` name one file: the same file (hard links too) or, if not both exist, the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return os.path.realpath(a) == os.path.realpath(b)  # realpath: no error on a symbolic-link loop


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
