"""The outputs a run can write, one entry each: the one list the command line, ``[outputs]``, the
checks before a run, the memory estimate and the order of writing are made from.

An entry (:class:`Output`) has a name (the ``[outputs]`` key and the option ``--NAME``), a label
for messages, the option's help, a check made before the run (``ValueError``), what it needs in
memory and its writer. A new output is one entry here and one writer function
(:mod:`~mjconsensus.outputs.writers`); ``scenarios.fields.OUTPUT_KEYS`` lists the names for the
scenario files' ``[outputs]`` (a test keeps it equal to :data:`OUTPUT_NAMES`).

:class:`OutputPlan` is what one run is to write: a path per output and the outputs' options.
It is checked with the run's request (:func:`~mjconsensus.simulation.request.make_request`
calls :meth:`OutputPlan.check` and :meth:`OutputPlan.memory`), and :func:`write_outputs` writes it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mjconsensus._util.signals import stop_requests
from mjconsensus.outputs.paths import check_files
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.trajectory import sample_rows

if TYPE_CHECKING:  # kept off the command line's start-up: it lists the outputs before it runs one
    from mjconsensus.outputs.live import LiveRecording
    from mjconsensus.outputs.scene3d import VideoFrames
    from mjconsensus.outputs.summary import RunSummary
    from mjconsensus.simulation.request import RunRequest
    from mjconsensus.simulation.runner import RunResult

__all__ = ["Output", "OUTPUTS", "OUTPUT_NAMES", "OutputPlan", "WrittenOutputs", "write_outputs", "output"]


@dataclass
class Writing:
    """What the writers of one :func:`write_outputs` call share."""

    result: RunResult
    plan: OutputPlan
    summary: RunSummary | None
    live: LiveRecording | None
    stop: Callable[[], bool]
    frames: list[VideoFrames] = field(default_factory=list)  # rendered once: the MP4 and the recording
    interrupted: list[str] = field(default_factory=list)


def _no_check(plan: OutputPlan, request: RunRequest, path: Path) -> None:
    """An output any run can write (its path is checked all the same)."""


def _no_memory(plan: OutputPlan, request: RunRequest, path: Path) -> dict[str, int]:
    """An output that needs no memory worth counting beyond the run's."""
    return {}


@dataclass(frozen=True)
class Output:
    """One kind of output.

    Attributes:
      name: the ``[outputs]`` key, the option ``--NAME`` and the key of :class:`WrittenOutputs`.
      label: what the line about a stopped run calls it ("recording"); other messages use ``name``.
      help: the help of its option.
      write: ``write(writing, path)``; ``path`` is None only for the recording of a live stream.
      check: ``check(plan, request, path)``: ``ValueError`` before the run for one it cannot write.
      memory: ``memory(plan, request, path)``: bytes it holds while it is written, by part name.
    """

    name: str
    label: str
    help: str
    write: Callable[[Writing, Path | None], object]
    check: Callable[[OutputPlan, RunRequest, Path], None] = _no_check
    memory: Callable[[OutputPlan, RunRequest, Path], dict[str, int]] = _no_memory

    @property
    def flag(self) -> str:
        return f"--{self.name}"


# --- the writers' turns -------------------------------------------------------------------------


def _summary(w: Writing, path: Path | None) -> None:
    from mjconsensus.outputs.writers import write_summary

    assert path is not None
    write_summary(w.result, path, data=w.summary)


def _trajectory(w: Writing, path: Path | None) -> None:
    from mjconsensus.outputs.writers import write_trajectory

    assert path is not None
    write_trajectory(w.result, path)


def _video(w: Writing, path: Path | None) -> None:
    from mjconsensus.outputs.writers import render_video, write_video

    assert path is not None
    p = w.plan
    total = len(sample_rows(w.result.trajectory.times, p.video_fps))
    got = render_video(
        w.result, fps=p.video_fps, size=p.video_size, overlay=p.video_overlay, progress=p.progress, stop=w.stop
    )
    if len(got.times) < total:
        w.interrupted.append(
            f"the video has the first {len(got.times)} of {total} frames (up to t = {got.times[-1]:g} s)"
        )
    w.frames.append(got)
    write_video(w.result, path, fps=p.video_fps, frames=got)


def _recording(w: Writing, path: Path | None) -> None:
    frames = w.frames[0] if w.frames else None
    if w.live is not None:  # the stream has the run so far; it writes the .rrd, if one is asked for
        w.live.finish(w.result.trajectory, frames=frames)
        if w.live.error is not None:
            raise RuntimeError(f"the live stream did not get the whole run: {w.live.error}")
        if path is not None:
            w.live.save()
        return
    from mjconsensus.outputs.writers import write_recording

    assert path is not None
    write_recording(w.result, path, frames=frames, max_rate_hz=w.plan.rrd_max_rate_hz)


def _figure(w: Writing, path: Path | None) -> None:
    from mjconsensus.outputs.writers import write_figure

    assert path is not None
    write_figure(w.result, path)


# --- the checks before a run ----------------------------------------------------------------------


def _check_video(plan: OutputPlan, request: RunRequest, path: Path) -> None:
    if request.engine != "mujoco":
        raise ValueError(f"renders the MuJoCo arms; this run is on the {request.engine} engine")
    fps = plan.video_fps
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"--video-fps: expected a positive finite number, got {fps}")
    if fps > (1 / request.dt) * (1 + 1e-9):
        raise ValueError(
            f"--video-fps {fps:g} is above the sample rate 1/dt = {1 / request.dt:g} Hz; a video "
            "has at most one frame per sample (lower --video-fps, or lower --dt)"
        )
    from mjconsensus.outputs.video import check_offscreen_rendering

    check_offscreen_rendering("")  # the refusal is named by the entry's source and path


def _check_recording(plan: OutputPlan, request: RunRequest, path: Path) -> None:
    from mjconsensus.simulation.limits import LimitExceeded, check_recording

    try:
        check_recording(request.scenario)
    except LimitExceeded as e:  # named by the entry's source and path, as every output's refusal is
        raise ValueError(e.reason) from None


def _check_figure(plan: OutputPlan, request: RunRequest, path: Path) -> None:
    from mjconsensus.outputs.figures import plot_format

    plot_format(path)


def _check_trajectory(plan: OutputPlan, request: RunRequest, path: Path) -> None:
    from mjconsensus.outputs.trajectory_file import trajectory_format

    trajectory_format(path)


def _video_memory(plan: OutputPlan, request: RunRequest, path: Path) -> dict[str, int]:
    from mjconsensus.simulation.memory import video_frames_bytes

    return {"video frames": video_frames_bytes(request.duration, request.steps + 1, plan.video_fps, plan.video_size)}


def _trajectory_memory(plan: OutputPlan, request: RunRequest, path: Path) -> dict[str, int]:
    from mjconsensus.outputs.trajectory_file import table_bytes, trajectory_format

    m = 4 if isinstance(request.scenario, RobotScenario) else len(request.scenario.x0[0])
    columns = 12 + 2 * m  # at most: time, agent, joints, torque, measured, u, sigma, x and its estimate
    need = table_bytes(request.steps + 1, request.scenario.n_agents, columns, trajectory_format(path))
    return {"trajectory table": need}


OUTPUTS: tuple[Output, ...] = (  # in the order they are written: the summary first, it must survive the rest
    Output("summary", "summary", "write the JSON summary here", _summary),
    Output(
        "trajectory",
        "trajectory",
        "write the trajectory as a table (.parquet, .npz or .csv): a row per sample and agent, units in "
        "the header (CSV) or metadata (Parquet)",
        _trajectory,
        _check_trajectory,
        _trajectory_memory,
    ),
    Output("video", "video", "render the arms offscreen to MP4 (mujoco engine)", _video, _check_video, _video_memory),
    Output("rrd", "recording", "write a rerun recording (open with: rerun PATH)", _recording, _check_recording),
    Output("plot", "plot", "write the paper-style figure (.png, .pdf or .svg)", _figure, _check_figure),
)
OUTPUT_NAMES = tuple(o.name for o in OUTPUTS)
_BY_NAME = {o.name: o for o in OUTPUTS}


def output(name: str) -> Output:
    """The entry called ``name`` (``KeyError`` for an unknown one)."""
    return _BY_NAME[name]


@dataclass(frozen=True)
class OutputPlan:
    """What a run is to write: a path per output and their options.

    Attributes:
      files: output name -> path (only those asked for).
      sources: output name -> how it was asked for, in messages (``--video``, or
        ``the scenario file's [outputs] video``); default ``NAME=``.
      skip_hint: added to a refusal of an output that came from the scenario file (how to skip it).
      inputs: files the run reads (the scenario file), which no output may overwrite.
      rrd_max_rate_hz: at most this many recorded samples per simulated second (None: every one).
      video_fps, video_size, video_overlay: the video's frame rate, (width, height) and text overlay.
      progress: the rendering's progress bar (None: only on a terminal).
    """

    files: Mapping[str, Path] = field(default_factory=dict)
    sources: Mapping[str, str] = field(default_factory=dict)
    skip_hint: Mapping[str, str] = field(default_factory=dict)
    inputs: tuple[Path, ...] = ()
    rrd_max_rate_hz: float | None = None
    video_fps: float = 20.0
    video_size: tuple[int, int] = (640, 360)
    video_overlay: bool = True
    progress: bool | None = None

    def __post_init__(self) -> None:
        unknown = [k for k in self.files if k not in _BY_NAME]
        if unknown:
            raise ValueError(f"unknown output {unknown[0]!r}; expected one of {', '.join(OUTPUT_NAMES)}")
        ordered = {o.name: Path(self.files[o.name]) for o in OUTPUTS if self.files.get(o.name) is not None}
        object.__setattr__(self, "files", ordered)  # the order of writing

    def path(self, name: str) -> Path | None:
        """Where the output ``name`` goes; None if it is not written."""
        return self.files.get(name)

    def check(self, request: RunRequest) -> None:
        """``ValueError`` (one line naming the output) for an output this run cannot write; then the
        paths (:func:`~mjconsensus.outputs.paths.check_files`)."""
        if self.rrd_max_rate_hz is not None and request.discrete:
            raise ValueError("--rrd-max-rate is for continuous time; a discrete-time run records every step")
        for name, path in self.files.items():
            try:
                output(name).check(self, request, path)
            except ValueError as e:
                source = self.sources.get(name, f"{name}=")
                hint = f" ({self.skip_hint[name]})" if name in self.skip_hint else ""
                raise ValueError(f"{source} ({path}): {e}{hint}") from None
        check_files(list(self.files.items()), inputs=self.inputs)

    def memory(self, request: RunRequest) -> dict[str, int]:
        """Bytes the outputs hold while they are written, by part (the run's own arrays not included)."""
        out: dict[str, int] = {}
        for name, path in self.files.items():
            out.update(output(name).memory(self, request, path))
        return out


@dataclass
class WrittenOutputs:
    """What :func:`write_outputs` did: paths by output name, one-line error messages by name, a
    message saying how much of the video was rendered if a stop signal cut it short, and the
    outputs a second stop signal left unwritten (their files are as they were)."""

    written: dict[str, Path]
    failed: dict[str, str]
    interrupted: str | None = None
    not_written: list[str] = field(default_factory=list)


def _identity(path: Path | None) -> tuple[int, int, int] | None:
    """Which file is at ``path`` now (a file put in place by a rename is a new one); None if none."""
    if path is None:  # the live stream alone, no file
        return None
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino, st.st_mtime_ns


def write_outputs(
    res: RunResult,
    plan: OutputPlan,
    *,
    summary_data: RunSummary | None = None,
    live: LiveRecording | None = None,
) -> WrittenOutputs:
    """Write the outputs of ``plan`` in the registry's order, each on its own: one that fails does
    not stop the others.

    Each is written whole or not at all, so a destination holds its previous content or a
    complete new file. ``summary_data`` is ``summary(res)`` if the caller has it already.

    Stop signals (Ctrl-C, SIGTERM, SIGHUP; :func:`~mjconsensus._util.signals.stop_requests`):
    after the first, outputs are still written, and the video (the one slow part) ends at the
    frames rendered so far (they are written, to the MP4 and the recording). A second stops at
    once: the output being written is abandoned (its file stays as it was) and the rest are not
    written; they are listed in ``not_written``. A run that ran out of memory after stepping
    (``trajectory.mujoco.out_of_memory``) has its summary only; the other outputs fail with that reason.

    ``live``: the run's live stream, which also writes the recording if the plan has one: it gets
    the rest of the run and the video frames here, in the recording's turn; it stays open (viewers
    of a hosted server keep it) until :meth:`~mjconsensus.outputs.live.LiveRecording.close`. A
    viewer that went away is no failure (``live.flush_problem`` says so).
    """
    written: dict[str, Path] = {}
    failed: dict[str, str] = {}
    not_written: list[str] = []
    from mjconsensus.outputs.writers import one_line

    mj = res.trajectory.mujoco
    out_of_memory = None if mj is None else mj.out_of_memory
    wanted = [o for o in OUTPUTS if o.name in plan.files or (o.name == "rrd" and live is not None)]
    current: Output | None = None
    before: tuple[Any, Any] = (None, None)  # (name, the file at its path before it was written)
    with stop_requests() as stop:
        w = Writing(res, plan, summary_data, live, stop)
        try:
            for current in wanted:
                name, path = current.name, plan.path(current.name)
                before = (name, _identity(path))
                if stop.count >= 2:
                    raise KeyboardInterrupt
                if out_of_memory is not None and name != "summary":
                    failed[name] = f"could not write the {name} to {path}: {out_of_memory}"
                    continue
                try:
                    current.write(w, path)
                    if path is not None:
                        written[name] = path
                except (OSError, ValueError, RuntimeError, MemoryError) as e:
                    where = "the live stream" if path is None else path
                    failed[name] = f"could not write the {name} to {where}: {one_line(e)}"
        except KeyboardInterrupt:  # a second signal: the output in progress stays as it was, the rest are not written
            if current is not None:
                name, path = current.name, plan.path(current.name)
                if before[0] == name and name not in written and _identity(path) != before[1]:
                    written[name] = path  # type: ignore[assignment]  # it arrived while the file was put in place
            not_written.extend(o.name for o in wanted if o.name not in written and o.name not in failed)
    return WrittenOutputs(written, failed, w.interrupted[0] if w.interrupted else None, not_written)
