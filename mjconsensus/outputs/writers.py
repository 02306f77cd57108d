"""Everything a run writes besides what it prints: summary JSON, trajectory table, rerun recording,
figure, video; one function each (the list of outputs: :mod:`~mjconsensus.outputs.registry`).

Each writer puts its file in place whole or not at all (:func:`~mjconsensus._util.files.atomic_output`):
it creates the missing folders of its path, and removes them again if the write fails.

All of it is made from the run's :class:`~mjconsensus.simulation.runner.RunResult`; nothing is
re-simulated. Runs that stopped early (diverged, interrupted) write the same outputs up to
the time they reached.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from mjconsensus._util.args import expect_path
from mjconsensus._util.files import write_atomic
from mjconsensus.outputs.scene3d import SCENE_RATE_HZ, VideoFrames
from mjconsensus.outputs.summary import RunSummary, check_result, summary
from mjconsensus.simulation.limits import check_recording
from mjconsensus.simulation.runner import RunResult
from mjconsensus.simulation.trajectory import sample_rows

__all__ = [
    "write_summary",
    "write_trajectory",
    "write_recording",
    "write_figure",
    "write_video",
    "render_video",
    "one_line",
    "SCENE_RATE_HZ",
]


def write_summary(result: RunResult, path: str | Path, *, data: RunSummary | None = None) -> Path:
    """Write the run's summary (:func:`~mjconsensus.outputs.summary.summary`) as strict JSON
    (:meth:`~mjconsensus.outputs.summary.RunSummary.to_json`).

    ``data``: the summary, if the caller has it already. Non-finite numbers are written as null.
    Written whole or not at all (:func:`~mjconsensus._util.files.write_atomic`).
    """
    check_result("write_summary", result)
    expect_path("write_summary", "path", path)
    data = summary(result) if data is None else data
    return write_atomic(path, (data.to_json() + "\n").encode())


def write_trajectory(result: RunResult, path: str | Path) -> Path:
    """Write the run's trajectory as a table: ``.parquet``, ``.npz`` or ``.csv`` by the extension.

    One row per sample and agent, in labelled columns with their units (``time`` [s], ``arm``,
    ``q_link`` [rad], ``dq_link`` [rad/s], ``q_rotor``, ``dq_rotor``, ``torque`` [N m], ``u``,
    ``sigma`` (the active graph, from 1), the state ``x1..xm`` and an observer's estimate;
    :mod:`~mjconsensus.outputs.trajectory_file`). Units are in the Parquet schema's metadata
    (``units``, and each field's ``unit``), the CSV header (``q_link [rad]``) and the ``.npz``
    file's ``columns`` and ``units`` arrays. Written whole or not at all.
    """
    from mjconsensus.outputs.trajectory_file import write_trajectory as write_table

    check_result("write_trajectory", result)
    expect_path("write_trajectory", "path", path)
    tr = result.trajectory
    oom = None if tr.mujoco is None else tr.mujoco.out_of_memory
    if oom is not None:
        raise ValueError(f"only the first and last samples were kept: {oom}")
    return write_table(tr, path, scenario=result.scenario.name)


def write_recording(
    result: RunResult, path: str | Path, *, frames: VideoFrames | None = None, max_rate_hz: float | None = None
) -> Path:
    """Write the run's rerun recording (``.rrd``), with the 3D arms if it ran in MuJoCo.

    ``frames``: rendered camera images to include (:func:`render_video`); ``max_rate_hz``: at most
    this many time-series samples per simulated second (default: every sample).
    """
    check_result("write_recording", result)
    expect_path("write_recording", "path", path)
    check_recording(result.scenario, option="write_recording()")
    from mjconsensus.outputs.recording import write_rrd

    tr = result.trajectory
    world, qpos = (None, None) if tr.mujoco is None else (tr.mujoco.world, tr.mujoco.qpos)
    scene = anchors = None
    if world is not None and qpos is not None:  # a MuJoCo run: its bodies' poses, the graph between the arms
        from mjconsensus.outputs.video import graph_anchors, scene_from_qpos

        rows = sample_rows(tr.times, SCENE_RATE_HZ)
        scene = scene_from_qpos(world.model, qpos[rows], times=tr.times[rows])
        anchors = graph_anchors(world)
    return write_rrd(path, result.scenario, tr, scene=scene, frames=frames, anchors=anchors, max_rate_hz=max_rate_hz)


def write_figure(result: RunResult, path: str | Path) -> Path:
    """Write the paper-style figure of the run; the extension (``.png``, ``.pdf``, ``.svg``) picks the format."""
    check_result("write_figure", result)
    expect_path("write_figure", "path", path)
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
    world, qpos = (None, None) if tr.mujoco is None else (tr.mujoco.world, tr.mujoco.qpos)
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
    check_result("write_video", result)
    expect_path("write_video", "path", path)
    from mjconsensus.outputs.video import write_mp4

    frames = render_video(result, fps=fps, size=size, overlay=overlay) if frames is None else frames
    return write_mp4(path, frames.images, fps)


def one_line(e: BaseException) -> str:
    """An exception as one line: an ``OSError``'s reason without the temporary file's name."""
    text = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
    if isinstance(e, MemoryError):
        text = "out of memory" + (f" ({text})" if text else "")
    return " ".join(text.split()) or type(e).__name__
