"""Everything a run writes besides what it prints: summary JSON, rerun recording, figure, video.

Each writer creates the missing folders of its path.

All of it is made from the run's :class:`~mjconsensus.simulation.runner.RunResult`; nothing is
re-simulated. Runs that stopped early (diverged, interrupted) write the same outputs up to
the time they reached.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mjconsensus._util.signals import ctrl_c_flag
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


def _ready(path: str | Path) -> Path:
    """``path`` as a Path, its missing folders created (every writer does this first)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_summary(result: RunResult, path: str | Path, *, data: dict | None = None) -> Path:
    """Write the run's summary (:func:`~mjconsensus.outputs.summary.summary`) as strict JSON.

    ``data``: the summary, if the caller has it already. Non-finite numbers are written as null.
    """
    data = summary(result) if data is None else data
    path = _ready(path)
    path.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n")
    return path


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
    return write_rrd(
        _ready(path), result.scenario, tr, scene=scene, frames=frames, anchors=anchors, max_rate_hz=max_rate_hz
    )


def write_figure(result: RunResult, path: str | Path) -> Path:
    """Write the paper-style figure of the run; the extension (``.png``, ``.pdf``, ``.svg``) picks the format."""
    from mjconsensus.outputs.figures import plot_trajectory

    tr = result.trajectory
    if len(tr.times) < 2:
        raise ValueError(f"the run stopped at its first sample ({tr.message}); there is nothing to plot")
    return plot_trajectory(result.scenario, tr, _ready(path))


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
    from mjconsensus.outputs.scene3d import graph_arrows
    from mjconsensus.outputs.video import graph_anchors, render_frames

    tr = result.trajectory
    world, qpos = tr.extra.get("world"), tr.extra.get("qpos")
    if world is None or qpos is None:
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
    return write_mp4(_ready(path), frames.images, fps)


@dataclass
class WrittenOutputs:
    """What :func:`write_outputs` did: paths by kind, error messages by kind, and, if Ctrl-C
    cut the video short, a message saying how much of it was written."""

    written: dict[str, Path]
    failed: dict[str, str]
    interrupted: str | None = None


def write_outputs(
    res: RunResult, paths: OutputPaths, *, summary_data: dict | None = None, live: LiveRecording | None = None
) -> WrittenOutputs:
    """Write the requested outputs, each on its own: one that fails does not stop the others.

    ``summary_data`` is ``summary(res)`` if the caller has it already. Rendering the
    video is the one slow part: Ctrl-C during it ends the video at the frames rendered so far
    (they are written, to the MP4 and the recording) and the other outputs are still written.
    ``live``: the run's live stream (which also writes ``paths.rrd``, if given): it gets the
    rest of the run and the video frames here; it stays open (see :meth:`LiveRecording.close`).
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
        attempt("summary", lambda: write_summary(res, paths.summary, data=summary_data))
    tr = res.trajectory
    frames: list[VideoFrames] = []  # rendered once, written to the MP4 and, if asked for, into the recording

    def video() -> None:
        total = len(sample_rows(tr.times, paths.video_fps))
        with ctrl_c_flag() as pressed:
            got = render_video(
                res,
                fps=paths.video_fps,
                size=paths.video_size,
                overlay=paths.video_overlay,
                progress=paths.progress,
                stop=pressed,
            )
        if len(got.times) < total:
            interrupted.append(
                f"video rendering interrupted: the video has the first {len(got.times)} of {total} "
                f"frames (up to t = {got.times[-1]:g} s)"
            )
        frames.append(got)
        assert paths.video is not None  # only called when a video was asked for
        write_video(res, paths.video, fps=paths.video_fps, frames=got)

    if paths.video is not None:
        attempt("video", video)
    if live is not None:
        live.finish(tr, frames=frames[0] if frames else None)
        if live.error is not None:
            failed["live"] = f"the live stream did not get the whole run: {live.error}"
        elif live.flush_problem is not None:
            failed["live"] = f"a viewer did not take the whole run: {live.flush_problem}"
        if paths.rrd is not None:
            if live.error is None:
                written["rrd"] = paths.rrd
            else:
                failed["rrd"] = f"the recording {paths.rrd} is incomplete: {live.error}"
    elif paths.rrd is not None:
        attempt(
            "rrd",
            lambda: write_recording(
                res, paths.rrd, frames=frames[0] if frames else None, max_rate_hz=paths.rrd_max_rate_hz
            ),
        )
    if paths.plot is not None:
        attempt("plot", lambda: write_figure(res, paths.plot))
    return WrittenOutputs(written, failed, interrupted[0] if interrupted else None)
