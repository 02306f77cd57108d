"""Everything a run writes besides what it prints: summary JSON, rerun recording, figure, video.

All of it is made from the run's :class:`~mjconsensus.runner.RunResult`; nothing is
re-simulated. Runs that stopped early (diverged, interrupted) write the same outputs up to
the time they reached.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._files import is_special
from ._interrupt import ctrl_c_flag
from .runner import RunResult, json_safe, summary
from .trajectory import sample_rows

__all__ = ["OutputPaths", "WrittenOutputs", "write_outputs", "record", "check_output_file", "SCENE_RATE_HZ"]

SCENE_RATE_HZ = 100.0  # 3D poses in recordings: plenty for scrubbing, a fraction of the samples


@dataclass(frozen=True)
class OutputPaths:
    summary: Path | None = None
    rrd: Path | None = None
    plot: Path | None = None
    video: Path | None = None
    rrd_max_rate_hz: float | None = None
    video_fps: float = 20.0
    video_size: tuple[int, int] = (640, 360)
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
            raise ValueError(f"--video / [outputs] video ({self.video}) renders the MuJoCo arms; "
                             f"this run is on the {engine} engine")
        if self.video is not None and not (np.isfinite(self.video_fps) and self.video_fps > 0):
            raise ValueError(f"--video-fps: expected a positive finite number, got {self.video_fps}")
        if self.video is not None and dt is not None and self.video_fps > (1 / dt) * (1 + 1e-9):
            raise ValueError(f"--video-fps {self.video_fps:g} is above the sample rate 1/dt = {1 / dt:g} Hz; a video "
                             "has at most one frame per sample (lower --video-fps, or lower --dt)")
        if self.rrd_max_rate_hz is not None and discrete:
            raise ValueError("--rrd-max-rate is for continuous time; a discrete-time run records every step")
        if self.plot is not None:
            from .plots import plot_format

            try:
                plot_format(self.plot)
            except ValueError as e:
                raise ValueError(f"plot path {self.plot}: {e}") from None

    def check_files(self, *, inputs: tuple[Path, ...] = ()) -> None:
        """The part of :meth:`check` that compares the paths and probes them.

        Missing folders are created for the probe; if a check then fails, the folders it
        created are removed again. Devices and pipes (``/dev/null``, ``/dev/stdout``, a FIFO)
        are taken as they are: not compared, not probed.
        """
        given = [(kind, getattr(self, kind)) for kind in ("summary", "rrd", "plot", "video")
                 if getattr(self, kind) is not None]
        files = [(kind, path) for kind, path in given if not is_special(path)]
        for i, (kind, path) in enumerate(files):
            for other, other_path in files[:i]:
                if _same_file(path, other_path):
                    raise ValueError(f"the {other} ({other_path}) and the {kind} ({path}) would be written to the "
                                     "same file; give each output its own path")
            for source in inputs:
                if _same_file(path, source):
                    raise ValueError(f"the {kind} path {path} is the scenario file; writing it would overwrite "
                                     "the scenario")
        created: list[Path] = []
        try:
            for kind, path in given:
                check_output_file(path, kind, created=created)
        except ValueError:
            for folder in reversed(created):  # a refused run leaves nothing behind
                try:
                    folder.rmdir()
                except OSError:
                    pass
            raise


def _same_file(a: Path, b: Path) -> bool:
    """``a`` and ``b`` name one file: the same file (hard links too) or, if not both exist, the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)  # realpath: no error on a symbolic-link loop


def check_output_file(path: Path, kind: str, *, created: list[Path] | None = None) -> None:
    """Refuse (``ValueError``) an output file that cannot be written; ``kind`` names it in the message.

    It must not be a directory, its folder is created if it is missing (appended to
    ``created``, outermost first), and it must open for writing: an existing file is opened
    for appending and closed (its contents and time stamp stay as they were); a new one is
    created exclusively and removed again. A device or pipe is accepted as it is.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{kind} path {path} is a directory; expected a file name")
    if is_special(path):
        return
    missing = [d for d in (path.parent, *path.parent.parents) if not d.exists()]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"cannot create the folder for the {kind} ({path.parent}): {e.strerror or e}") from None
    finally:
        if created is not None:
            created.extend(d for d in reversed(missing) if d.is_dir())
    try:
        _probe_writable(path)
    except OSError as e:
        raise ValueError(f"cannot write the {kind} to {path}: {e.strerror or e}") from None


def _probe_writable(path: Path) -> None:
    try:  # an existing file: opening it for appending leaves it as it is
        os.close(os.open(path, os.O_WRONLY | os.O_APPEND))
        return
    except FileNotFoundError:
        pass
    target = os.path.realpath(path)  # a dangling symbolic link: the file writing would create
    os.close(os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
    os.unlink(target)


def record(path: Path, scenario, tr, *, frames=None, max_rate_hz: float | None = None) -> Path:
    """Write the rerun recording of a run, with the 3D arms if it ran in MuJoCo."""
    from .recording import write_recording

    world, qpos = tr.extra.get("world"), tr.extra.get("qpos")
    scene = None
    if world is not None:
        from .video import scene_from_qpos

        rows = sample_rows(tr.times, SCENE_RATE_HZ)
        scene = scene_from_qpos(world.model, qpos[rows], times=tr.times[rows])
    return write_recording(path, scenario, tr, scene=scene, frames=frames, max_rate_hz=max_rate_hz)


@dataclass
class WrittenOutputs:
    """What :func:`write_outputs` did: paths by kind, error messages by kind, and, if Ctrl-C
    cut the video short, a message saying how much of it was written."""

    written: dict[str, Path]
    failed: dict[str, str]
    interrupted: str | None = None


def write_outputs(res: RunResult, paths: OutputPaths, *, summary_data: dict | None = None) -> WrittenOutputs:
    """Write the requested outputs, each on its own: one that fails does not stop the others.

    ``summary_data`` is ``runner.summary(res)`` if the caller has it already. Rendering the
    video is the one slow part: Ctrl-C during it ends the video at the frames rendered so far
    (they are written, to the MP4 and the recording) and the other outputs are still written.
    """
    written: dict[str, Path] = {}
    failed: dict[str, str] = {}
    interrupted: list[str] = []

    def attempt(kind: str, write) -> None:
        try:
            write()
            written[kind] = getattr(paths, kind)
        except (OSError, ValueError, RuntimeError) as e:
            failed[kind] = f"could not write the {kind} to {getattr(paths, kind)}: {e}"

    if paths.summary is not None:  # first: the summary must survive anything that follows
        data = summary(res) if summary_data is None else summary_data
        attempt("summary", lambda: paths.summary.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n"))
    tr = res.trajectory
    world, qpos = tr.extra.get("world"), tr.extra.get("qpos")
    frames = []  # rendered once, written to the MP4 and, if asked for, into the recording

    def video() -> None:
        if world is None:
            raise ValueError("a video needs a run of the mujoco engine (robot arms)")
        from .progress import progress_hook
        from .scene3d import VideoFrames
        from .video import render_frames, write_video

        rows = sample_rows(tr.times, paths.video_fps)
        w, h = paths.video_size
        with (progress_hook(len(rows), enabled=paths.progress, desc="rendering", min_steps=50, unit="frame") as hook,
              ctrl_c_flag() as pressed):
            images = render_frames(world.model, qpos[rows], width=w, height=h, camera="front", fps=paths.video_fps,
                                   progress=hook, stop=pressed)
        if len(images) < len(rows):
            interrupted.append(f"video rendering interrupted: the video has the first {len(images)} of {len(rows)} "
                               f"frames (up to t = {tr.times[rows[len(images) - 1]]:g} s)")
            rows = rows[: len(images)]
        frames.append(VideoFrames(tr.times[rows], images, name="front"))  # named after the MuJoCo camera
        write_video(paths.video, images, paths.video_fps)

    def plot() -> None:
        from .plots import plot_trajectory

        if len(tr.times) < 2:
            raise ValueError(f"the run stopped at its first sample ({tr.message}); there is nothing to plot")
        plot_trajectory(res.scenario, tr, paths.plot)

    if paths.video is not None:
        attempt("video", video)
    if paths.rrd is not None:
        attempt("rrd", lambda: record(paths.rrd, res.scenario, tr, frames=frames[0] if frames else None,
                                      max_rate_hz=paths.rrd_max_rate_hz))
    if paths.plot is not None:
        attempt("plot", plot)
    return WrittenOutputs(written, failed, interrupted[0] if interrupted else None)
