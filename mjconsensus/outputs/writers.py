"""Everything a run writes besides what it prints: summary JSON, rerun recording, figure, video.

Each writer puts its file in place whole or not at all (:func:`~mjconsensus._util.files.atomic_output`):
it creates the missing folders of its path, and removes them again if the write fails.

All of it is made from the run's :class:`~mjconsensus.simulation.runner.RunResult`; nothing is
re-simulated. Runs that stopped early (diverged, interrupted) write the same outputs up to
the time they reached.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mjconsensus._util.files import write_atomic
from mjconsensus._util.signals import stop_requests
from mjconsensus.outputs.live import LiveRecording
from mjconsensus.outputs.paths import OutputPaths
from mjconsensus.outputs.scene3d import SCENE_RATE_HZ, VideoFrames
from mjconsensus.outputs.summary import json_safe, summary
from mjconsensus.simulation.runner import RunResult
from mjconsensus.simulation.trajectory import sample_rows

__all__ = [
    "WrittenOutputs",
    "write_outputs",
    "write_summary",
    "write_recording",
    "write_figure",
    "write_video",
    "render_video",
    "SCENE_RATE_HZ",
]


def write_summary(result: RunResult, path: str | Path, *, data: dict | None = None) -> Path:
    """Write the run's summary (:func:`~mjconsensus.outputs.summary.summary`) as strict JSON.

    ``data``: the summary, if the caller has it already. Non-finite numbers are written as null.
    Written whole or not at all (:func:`~mjconsensus._util.files.write_atomic`).
    """
    data = summary(result) if data is None else data
    return write_atomic(path, (json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n").encode())


def write_recording(
    result: RunResult, path: str | Path, *, frames: VideoFrames | None = None, max_rate_hz: float | None = None
) -> Path:
    """Write the run's rerun recording (``.rrd``), with the 3D arms if it ran in MuJoCo.

    ``frames``: rendered camera images to include (:func:`render_video`); ``max_rate_hz``: at most
    this many time-series samples per simulated second (default: every sample).
    """
    from mjconsensus.outputs.recording import write_rrd

    tr = result.trajectory
    world, qpos = tr.extra.get("world"), tr.extra.get("qpos")
    scene = anchors = None
    if world is not None and qpos is not None:  # a MuJoCo run: its bodies' poses, the graph between the arms
        from mjconsensus.outputs.video import graph_anchors, scene_from_qpos

        rows = sample_rows(tr.times, SCENE_RATE_HZ)
        scene = scene_from_qpos(world.model, qpos[rows], times=tr.times[rows])
        anchors = graph_anchors(world)
    return write_rrd(path, result.scenario, tr, scene=scene, frames=frames, anchors=anchors, max_rate_hz=max_rate_hz)


def write_figure(result: RunResult, path: str | Path) -> Path:
    """Write the paper-style figure of the run; the extension (``.png``, ``.pdf``, ``.svg``) picks the format."""
    from mjconsensus.outputs.figures import plot_trajectory

    tr = result.trajectory
    if len(tr.times) < 2:
        raise ValueError(f"the run stopped at its first sample ({tr.message}); there is nothing to plot")
    return plot_trajectory(result.scenario, tr, path)


def render_video(
    result: RunResult,
    *,
    fps: float = 20.0,
    size: tuple[int, int] = (640, 360),
    overlay: bool = True,
    progress: bool | None = None,
    stop: Callable[[], bool] | None = None,
) -> VideoFrames:
    """Render the MuJoCo arms offscreen at ``fps`` frames per simulated second, ``size = (width, height)``.

    The active graph is drawn between the arms (arrows from sender to receiver, in the sender's
    colour) and, with ``overlay``, the time, ``sigma(t)`` and the link-angle spread in a corner.
    ``progress``: a progress bar (None: only on a terminal); ``stop() -> True`` ends rendering
    early (the frames so far come back).
    """
    from mjconsensus._util.progress import progress_hook
    from mjconsensus.outputs.scene3d import arm_labels, graph_arrows
    from mjconsensus.outputs.video import graph_anchors, render_frames

    tr = result.trajectory
    world, qpos = tr.extra.get("world"), tr.extra.get("qpos")
    if world is None or qpos is None or tr.joints is None:
        raise ValueError("a video needs a run of the mujoco engine (robot arms)")
    rows = sample_rows(tr.times, fps)
    w, h = size
    graphs = result.scenario.schedule.graphs
    anchors = graph_anchors(world)
    drawn = {g: graph_arrows(anchors, graphs[g].edges(one_based=False)) for g in set(tr.graph_index[rows].tolist())}
    arrows = [drawn[g] for g in tr.graph_index[rows]]
    text = None
    if overlay:
        q = tr.joints[rows, :, 0]
        spread = q.max(axis=1) - q.min(axis=1)
        text = [
            [f"t = {tr.times[r]:.2f} s", f"sigma(t) = {tr.graph_index[r] + 1}", f"link-angle spread = {s:.2e} rad"]
            for r, s in zip(rows, spread)
        ]
    with progress_hook(len(rows), enabled=progress, desc="rendering", min_steps=50, unit="frame") as hook:
        images = render_frames(
            world.model,
            qpos[rows],
            width=w,
            height=h,
            camera="front",
            fps=fps,
            progress=hook,
            stop=stop,
            arrows=arrows,
            overlay=text,
            labels=arm_labels(anchors),
        )
    return VideoFrames(tr.times[rows[: len(images)]], images, name="front")  # named after the MuJoCo camera


def write_video(
    result: RunResult,
    path: str | Path,
    *,
    fps: float = 20.0,
    size: tuple[int, int] = (640, 360),
    overlay: bool = True,
    frames: VideoFrames | None = None,
) -> Path:
    """Write an MP4 of the MuJoCo arms (H.264); ``frames`` from :func:`render_video`, else rendered here
    (with the text ``overlay`` or without)."""
    from mjconsensus.outputs.video import write_mp4

    frames = render_video(result, fps=fps, size=size, overlay=overlay) if frames is None else frames
    return write_mp4(path, frames.images, fps)


@dataclass
class WrittenOutputs:
    """What :func:`write_outputs` did: paths by kind, one-line error messages by kind, a
    message saying how much of the video was rendered if a stop signal cut it short, and the
    kinds a second stop signal left unwritten (their files are as they were)."""

    written: dict[str, Path]
    failed: dict[str, str]
    interrupted: str | None = None
    not_written: list[str] = field(default_factory=list)


ORDER = ("summary", "video", "rrd", "plot")  # the summary first: it must survive anything that follows


def one_line(e: BaseException) -> str:
    """An exception as one line: an ``OSError``'s reason without the temporary file's name."""
    text = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
    if isinstance(e, MemoryError):
        text = "out of memory" + (f" ({text})" if text else "")
    return " ".join(text.split()) or type(e).__name__


def _identity(path) -> tuple[int, int, int] | None:
    """Which file is at ``path`` now (a file put in place by a rename is a new one); None if none."""
    if path is None:  # the live stream alone, no file
        return None
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino, st.st_mtime_ns


def write_outputs(
    res: RunResult, paths: OutputPaths, *, summary_data: dict | None = None, live: LiveRecording | None = None
) -> WrittenOutputs:
    """Write the requested outputs, each on its own: one that fails does not stop the others.

    Each is written whole or not at all, so a destination holds its previous content or a
    complete new file. ``summary_data`` is ``summary(res)`` if the caller has it already.

    Stop signals (Ctrl-C, SIGTERM, SIGHUP; :func:`~mjconsensus._util.signals.stop_requests`):
    after the first, outputs are still written, and the video (the one slow part) ends at the
    frames rendered so far (they are written, to the MP4 and the recording). A second stops at
    once: the output being written is abandoned (its file stays as it was) and the rest are not
    written; they are listed in ``not_written``. A run that ran out of memory after stepping
    (``trajectory.extra["out_of_memory"]``) has its summary only; the other outputs fail with that reason.

    ``live``: the run's live stream, which also writes ``paths.rrd`` if given: it gets the rest
    of the run and the video frames here, in the recording's turn; it stays open (viewers of a
    hosted server keep it) until :meth:`~mjconsensus.outputs.live.LiveRecording.close`. A
    viewer that went away is no failure (``live.flush_problem`` says so).
    """
    written: dict[str, Path] = {}
    failed: dict[str, str] = {}
    interrupted: list[str] = []
    not_written: list[str] = []
    tr = res.trajectory
    oom = tr.extra.get("out_of_memory")
    frames: list[VideoFrames] = []  # rendered once, written to the MP4 and, if asked for, into the recording

    def video(path: Path) -> None:
        total = len(sample_rows(tr.times, paths.video_fps))
        got = render_video(
            res,
            fps=paths.video_fps,
            size=paths.video_size,
            overlay=paths.video_overlay,
            progress=paths.progress,
            stop=stop,
        )
        if len(got.times) < total:
            interrupted.append(
                f"the video has the first {len(got.times)} of {total} frames (up to t = {got.times[-1]:g} s)"
            )
        frames.append(got)
        write_video(res, path, fps=paths.video_fps, frames=got)

    writers: dict[str, Callable[[Path], object]] = {  # each called with its (given) path
        "summary": lambda path: write_summary(res, path, data=summary_data),
        "video": video,
        "rrd": lambda path: write_recording(
            res, path, frames=frames[0] if frames else None, max_rate_hz=paths.rrd_max_rate_hz
        ),
        "plot": lambda path: write_figure(res, path),
    }
    if live is not None:  # the stream has the run so far; it writes the .rrd, if one is asked for

        def finish_live(path: Path | None) -> None:
            live.finish(tr, frames=frames[0] if frames else None)
            if live.error is not None:
                raise RuntimeError(f"the live stream did not get the whole run: {live.error}")
            if path is not None:
                live.save()

        writers["rrd"] = finish_live
    wanted = [kind for kind in ORDER if getattr(paths, kind) is not None or (kind == "rrd" and live is not None)]
    kind: str | None = None
    before: tuple = (None, None)  # (kind, the file at its path before it was written)
    with stop_requests() as stop:
        try:
            for kind in wanted:
                before = (kind, _identity(getattr(paths, kind)))
                if stop.count >= 2:
                    raise KeyboardInterrupt
                if oom is not None and kind != "summary":
                    failed[kind] = f"could not write the {kind} to {getattr(paths, kind)}: {oom}"
                    continue
                try:
                    writers[kind](getattr(paths, kind))
                    if getattr(paths, kind) is not None:
                        written[kind] = getattr(paths, kind)
                except (OSError, ValueError, RuntimeError, MemoryError) as e:
                    where = "the live stream" if getattr(paths, kind) is None else getattr(paths, kind)
                    failed[kind] = f"could not write the {kind} to {where}: {one_line(e)}"
        except KeyboardInterrupt:  # a second signal: the output in progress stays as it was, the rest are not written
            if (
                kind is not None
                and before[0] == kind
                and kind not in written
                and _identity(getattr(paths, kind)) != before[1]
            ):
                written[kind] = getattr(paths, kind)  # it arrived while the finished file was put in place
            not_written.extend(kind for kind in wanted if kind not in written and kind not in failed)
    return WrittenOutputs(written, failed, interrupted[0] if interrupted else None, not_written)
