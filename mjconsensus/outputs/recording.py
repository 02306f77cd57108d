"""The rerun recording of a run (the only module that imports rerun).

Everything is read from the :class:`~mjconsensus.trajectory.Trajectory` (and an optional
:class:`~mjconsensus.scene3d.Scene3D` and camera frames); nothing is simulated again. Whole
arrays go out as columns (``send_columns``), static data once. Entity tree, agents numbered
1..N as in the paper:

- ``arms/arm_<i>/{q_link, dq_link, q_rotor, dq_rotor, torque, xbar, u}`` (robot arms; ``torque``
  as applied, and beside ``q_link`` what the controller had: ``q_link_measured`` where the arms
  measure with noise or quantisation, ``q_link_estimate`` where an observer runs) or
  ``agents/agent_<i>/{state/x<k>, estimate/x<k>, u, y}`` (other scenarios);
- ``consensus/spread_<quantity>``: ``max_i - min_i`` over the agents at each sample;
- ``topology/graph``: the active graph (``GraphNodes`` "1".."N", directed ``GraphEdges``
  ``j -> i`` when agent i receives from agent j), logged at ``t = 0`` and at each switch;
  ``topology/sigma``: the active graph's number ``sigma`` (1-based), at the same instants;
- ``world/<body>/<geom>``: the 3D scene, ``camera/<name>``: rendered video.

Continuous time is the ``time`` timeline (seconds), discrete time the ``step`` timeline.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjconsensus._util.files import write_atomic
from mjconsensus.outputs.scene3d import WORLD, Scene3D, VideoFrames
from mjconsensus.scenarios.types import Scenario
from mjconsensus.simulation.trajectory import Trajectory, sample_rows

__all__ = ["write_rrd"]

# matplotlib's tab10, so the recording and the PNG plots colour agent i the same way.
AGENT_COLORS = np.array(
    [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ],
    dtype=np.uint8,
)
_ROBOT_SERIES = (  # entity leaf, trajectory.joints column (or a derived name), view title
    ("q_link", 0, "Link angles q_i,1 [rad]"),
    ("q_rotor", 2, "Rotor angles q_i,2 [rad]"),
    ("dq_link", 1, "Link velocities [rad/s]"),
    ("dq_rotor", 3, "Rotor velocities [rad/s]"),
    ("torque", "torque", "Motor torques [N m]"),
    ("xbar", "xbar", "xbar_i = K2 x_i"),
    ("u", "u", "Protocol input u_i = dx_i,4/dt"),
)


def _color(i: int) -> np.ndarray:
    return AGENT_COLORS[i % len(AGENT_COLORS)]


def _lighter(c: np.ndarray, amount: float = 0.5) -> np.ndarray:
    return (c + (255 - c.astype(float)) * amount).astype(np.uint8)


def _spread(values: np.ndarray) -> np.ndarray:
    return values.max(axis=1) - values.min(axis=1)


class _Writer:
    """Sends columns on one timeline of one recording stream."""

    def __init__(self, rec: rr.RecordingStream, discrete: bool) -> None:
        self.rec = rec
        self.timeline = "step" if discrete else "time"
        self.discrete = discrete

    def index(self, times: np.ndarray) -> rr.TimeColumn:
        if self.discrete:
            return rr.TimeColumn(self.timeline, sequence=np.round(times).astype(np.int64))
        return rr.TimeColumn(self.timeline, duration=np.asarray(times, dtype=float))

    def series(
        self,
        path: str,
        times: np.ndarray,
        values: np.ndarray,
        *,
        name: str,
        color,
        width: float = 1.5,
        interpolation: Any = None,  # an rr.components.InterpolationModeLike, e.g. "StepAfter"
    ) -> None:
        self.rec.log(
            path, rr.SeriesLines(names=name, colors=color, widths=width, interpolation_mode=interpolation), static=True
        )
        self.rec.send_columns(path, indexes=[self.index(times)], columns=rr.Scalars.columns(scalars=values))


# --- time series -------------------------------------------------------------------------------


def _log_robot(w: _Writer, scenario, tr: Trajectory, rows: np.ndarray) -> dict[str, list[str]]:
    """Per-arm series; returns the entity paths of each view."""
    assert tr.joints is not None  # a robot trajectory has its joints
    t = tr.times[rows]
    derived = {"torque": tr.torques, "xbar": tr.states @ np.asarray(scenario.gains.K2, float), "u": tr.inputs}
    views: dict[str, list[str]] = {}
    for leaf, col, title in _ROBOT_SERIES:
        data = tr.joints[:, :, col] if isinstance(col, int) else derived[col]
        if data is None:
            continue
        paths = views.setdefault(title, [])
        for i in range(tr.n_agents):
            path = f"arms/arm_{i + 1}/{leaf}"
            w.series(path, t, data[rows, i], name=f"arm {i + 1}", color=_color(i))
            paths.append(path)
        if leaf == "q_link":  # what the controllers saw beside the truth: measured and estimated angles
            extra = (("q_link_measured", tr.measured, "measured"), ("q_link_estimate", tr.estimates, "estimate"))
            for sub, values, label in extra:
                if values is None:
                    continue
                values = values if values.ndim == 2 else values[:, :, 0]
                for i in range(tr.n_agents):
                    path = f"arms/arm_{i + 1}/{sub}"
                    color = _lighter(_color(i), 0.35 if sub.endswith("measured") else 0.6)
                    w.series(path, t, values[rows, i], name=f"arm {i + 1} {label}", color=color, width=1.0)
                    paths.append(path)
    spreads = (
        ("q_link", tr.joints[:, :, 0], "link angle"),
        ("q_rotor", tr.joints[:, :, 2], "rotor angle"),
        ("xbar", derived["xbar"], "xbar"),
    )
    views["Spread max_i - min_i"] = []
    for k, (leaf, data, label) in enumerate(spreads):
        path = f"consensus/spread_{leaf}"
        w.series(path, t, _spread(data[rows]), name=f"spread of {label}", color=_color(k + 7), width=2.0)
        views["Spread max_i - min_i"].append(path)
    return views


def _log_agents(w: _Writer, scenario, tr: Trajectory, rows: np.ndarray) -> dict[str, list[str]]:
    t = tr.times[rows]
    N, m = tr.states.shape[1:]
    sub = "[k]" if tr.discrete else "(t)"
    views: dict[str, list[str]] = {}
    C = getattr(scenario, "C", None)
    if C is not None:
        y = tr.states @ np.ravel(np.asarray(C, float))
        title = f"Outputs y_i{sub} = C x_i"
        views[title] = []
        for i in range(N):
            path = f"agents/agent_{i + 1}/y"
            w.series(path, t, y[rows, i], name=f"agent {i + 1}", color=_color(i))
            views[title].append(path)
    for k in range(m):
        title = f"x_i,{k + 1}{sub}" + (" (state, estimate lighter)" if tr.estimates is not None else "")
        views[title] = []
        for i in range(N):
            path = f"agents/agent_{i + 1}/state/x{k + 1}"
            w.series(path, t, tr.states[rows, i, k], name=f"agent {i + 1}", color=_color(i))
            views[title].append(path)
            if tr.estimates is not None:
                path = f"agents/agent_{i + 1}/estimate/x{k + 1}"
                w.series(
                    path,
                    t,
                    tr.estimates[rows, i, k],
                    name=f"agent {i + 1} estimate",
                    color=_lighter(_color(i)),
                    width=1.0,
                )
                views[title].append(path)
    views[f"Inputs u_i{sub}"] = []
    for i in range(N):
        path = f"agents/agent_{i + 1}/u"
        w.series(path, t, tr.inputs[rows, i], name=f"agent {i + 1}", color=_color(i))
        views[f"Inputs u_i{sub}"].append(path)
    views["Spread max_i - min_i"] = []
    for k in range(m):
        path = f"consensus/spread_x{k + 1}"
        w.series(path, t, _spread(tr.states[rows, :, k]), name=f"spread of x_{k + 1}", color=_color(k + 6), width=2.0)
        views["Spread max_i - min_i"].append(path)
    return views


# --- switching graph ---------------------------------------------------------------------------


def switch_rows(graph_index: np.ndarray) -> np.ndarray:
    """Sample indices where a new graph becomes active: 0 and every change of ``graph_index``."""
    g = np.asarray(graph_index)
    return np.concatenate([[0], np.flatnonzero(g[1:] != g[:-1]) + 1]) if len(g) else np.zeros(0, int)


def _log_topology(w: _Writer, scenario, tr: Trajectory) -> None:
    graphs = scenario.schedule.graphs
    N = tr.n_agents
    angle = np.pi / 2 - 2 * np.pi * np.arange(N) / N  # agent 1 on top, then clockwise
    ids = [str(i + 1) for i in range(N)]
    w.rec.log(
        "topology/graph",
        rr.GraphNodes(
            ids,
            labels=ids,
            positions=120 * np.c_[np.cos(angle), -np.sin(angle)],
            colors=[_color(i) for i in range(N)],
            radii=14,
        ),
        static=True,
    )
    w.rec.log("topology/graph", rr.GraphEdges.from_fields(graph_type="directed"), static=True)
    rows = switch_rows(tr.graph_index)
    active = tr.graph_index[rows]
    edges = [[(str(j), str(i)) for i, j, _ in graphs[g].edges()] for g in active]  # sender -> receiver
    w.rec.send_columns(
        "topology/graph",
        indexes=[w.index(tr.times[rows])],
        columns=rr.GraphEdges.columns(edges=[e for es in edges for e in es]).partition([len(e) for e in edges]),
    )
    # sigma as a step function; one more point at the end so the last dwell is drawn.
    t = np.append(tr.times[rows], tr.times[-1]) if rows[-1] != len(tr.times) - 1 else tr.times[rows]
    sigma = np.append(active, active[-1])[: len(t)] + 1.0
    w.series(
        "topology/sigma", t, sigma, name="sigma (active graph number)", color=(90, 90, 90), interpolation="StepAfter"
    )


# --- 3D scene and camera -----------------------------------------------------------------------


def _rgba8(rgba) -> np.ndarray:
    return np.round(np.asarray(rgba) * 255).astype(np.uint8)


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _body_entities(names: list[str]) -> dict[str, str]:
    """``world/<name>`` with ``/`` as tree levels, unless one body's path would contain another's
    (then its transform would compose with its ancestor's): then every name is one level."""
    parts = {n: tuple(p for p in n.split("/") if p) for n in names}
    keys = set(parts.values())
    nested = len(keys) < len(names) or any(() in keys or p[:k] in keys for p in keys for k in range(1, len(p)))
    if nested:
        return {n: "world/" + rr.escape_entity_path_part(n) for n in names}
    return {n: "world/" + "/".join(rr.escape_entity_path_part(p) for p in parts[n]) for n in names}


def _geom_archetype(g, plane_half: float):
    solid = rr.components.FillMode.Solid
    color = [_rgba8(g.rgba)]
    if g.kind == "capsule":  # rerun's capsule runs from its origin along +z; MuJoCo's is centred
        r, h = g.size
        return rr.Capsules3D(lengths=[2 * h], radii=[r], translations=[[0, 0, -h]], colors=color)
    if g.kind == "cylinder":
        r, h = g.size
        return rr.Cylinders3D(lengths=[2 * h], radii=[r], colors=color, fill_mode=solid)
    if g.kind == "box":
        return rr.Boxes3D(half_sizes=[g.size], colors=color, fill_mode=solid)
    if g.kind == "sphere":
        return rr.Ellipsoids3D(half_sizes=[np.repeat(g.size[0], 3)], colors=color, fill_mode=solid)
    if g.kind == "ellipsoid":
        return rr.Ellipsoids3D(half_sizes=[g.size], colors=color, fill_mode=solid)
    sx, sy = (s if s > 0 else plane_half for s in g.size)  # plane: a thin box whose top face is z = 0
    return rr.Boxes3D(half_sizes=[[sx, sy, 1e-3]], centers=[[0, 0, -1e-3]], colors=color, fill_mode=solid)


def _log_scene(w: _Writer, scene: Scene3D, times: np.ndarray, rows: np.ndarray) -> dict:
    """Static geometry once, moving body poses as columns; returns the 3D view's eye placement."""
    w.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    used = [n for n in scene.body_names if any(g.body == n for g in scene.geoms)]
    entity = _body_entities(used)
    entity[WORLD] = "world/fixed"
    lo, hi = scene.xpos.reshape(-1, 3).min(axis=0), scene.xpos.reshape(-1, 3).max(axis=0)
    extent = float(max(np.max(hi - lo), 1.0))
    leaves: dict[str, set] = {}
    for k, g in enumerate(scene.geoms):
        leaf = rr.escape_entity_path_part(g.name.rsplit("/", 1)[-1]) if g.name else f"geom_{k}"
        if leaf in leaves.setdefault(g.body, set()):
            leaf = f"{leaf}_{k}"
        leaves[g.body].add(leaf)
        path = f"{entity[g.body]}/{leaf}"
        w.rec.log(path, rr.Transform3D(translation=g.pos, quaternion=rr.Quaternion(xyzw=_xyzw(g.quat))), static=True)
        w.rec.log(path, _geom_archetype(g, 0.75 * extent + 1.0), static=True)
    index = w.index(times[rows])
    for name in used:
        b = scene.body_names.index(name)
        pos, quat = scene.xpos[:, b], _xyzw(scene.xquat[:, b])
        if np.ptp(pos, axis=0).max() < 1e-12 and np.ptp(quat, axis=0).max() < 1e-12:
            w.rec.log(entity[name], rr.Transform3D(translation=pos[0], quaternion=quat[0]), static=True)
        else:
            w.rec.send_columns(
                entity[name],
                indexes=[index],
                columns=rr.Transform3D.columns(translation=pos[rows], quaternion=quat[rows]),
            )
    centre = (lo + hi) / 2
    # From the front (-y, where the MuJoCo camera is), close enough that the row fills the view.
    return {
        "look_target": centre,
        "position": centre + np.array([0.0, -0.7 * extent, 0.12 * extent]),
        "eye_up": [0, 0, 1],
    }


@functools.lru_cache(maxsize=1)
def _video_codec() -> str:
    """AV1 if the bundled ffmpeg has it (rerun's viewer decodes AV1 itself), else H.264."""
    try:
        import imageio_ffmpeg

        out = subprocess.run(
            [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-encoders"], capture_output=True, text=True, timeout=30
        ).stdout
    except Exception:
        return "libx264"
    return "libsvtav1" if " libsvtav1 " in out else "libx264"


def _log_frames(w: _Writer, frames: VideoFrames) -> str:
    from mjconsensus.outputs.video import encode_mp4

    dt = np.median(np.diff(frames.times)) if len(frames.times) > 1 else 1.0
    mp4 = encode_mp4(frames.images, fps=float(1.0 / dt), codec=_video_codec())
    path = f"camera/{frames.name}"
    asset = rr.AssetVideo(contents=mp4, media_type="video/mp4")
    w.rec.log(path, asset, static=True)
    stamps = asset.read_frame_timestamps_nanos()
    if len(stamps) != len(frames.times):
        raise RuntimeError(f"encoded video has {len(stamps)} frames, expected {len(frames.times)}")
    w.rec.send_columns(path, indexes=[w.index(frames.times)], columns=rr.VideoFrameReference.columns_nanos(stamps))
    return path


# --- layout ------------------------------------------------------------------------------------


def _blueprint(views: dict[str, list[str]], *, eye: dict | None, camera: str | None, discrete: bool) -> rrb.Blueprint:
    link = rrb.TimeAxis(link="LinkToGlobal")
    panels = [
        rrb.TimeSeriesView(name=title, contents=paths, axis_x=link, plot_legend=rrb.PlotLegend(visible=True))
        for title, paths in views.items()
    ]
    left: list[rrb.View] = []
    if eye is not None:
        left.append(rrb.Spatial3DView(name="Arms (MuJoCo)", origin="world", eye_controls=rrb.EyeControls3D(**eye)))
    if camera is not None:
        left.append(rrb.Spatial2DView(name="Camera", origin=camera))
    left.append(rrb.GraphView(name="Active communication graph (j -> i: i receives from j)", origin="topology/graph"))
    left.append(
        rrb.TimeSeriesView(
            name="sigma: active graph",
            contents="topology/sigma",
            axis_x=link,
            plot_legend=rrb.PlotLegend(visible=False),
        )
    )
    shares = [3.0] * (eye is not None) + [2.5] * (camera is not None) + [2.0, 1.0]
    layout = rrb.Horizontal(
        rrb.Vertical(*left, row_shares=shares), rrb.Grid(*panels, grid_columns=2), column_shares=[2, 3]
    )
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="step" if discrete else "time"),
        collapse_panels=False,
    )


# --- entry point -------------------------------------------------------------------------------


def _check(scenario, tr: Trajectory) -> None:
    T = len(tr.times)
    if T == 0:
        raise ValueError("trajectory.times is empty: nothing to record")
    N = scenario.n_agents
    fields = (
        ("states", (T, N)),
        ("inputs", (T, N)),
        ("graph_index", (T,)),
        ("estimates", (T, N)),
        ("joints", (T, N, 4)),
        ("torques", (T, N)),
    )
    for name, shape in fields:
        a = getattr(tr, name)
        if a is not None and np.shape(a)[: len(shape)] != shape:
            raise ValueError(
                f"trajectory.{name} must start with shape {shape} (T samples, N = {N} agents), got {np.shape(a)}"
            )
    if tr.joints is not None and not hasattr(scenario, "gains"):
        raise ValueError(f"trajectory has joints but scenario {scenario.name!r} has no gains for xbar = K2 x")


def _log_all(rec, scenario, tr, scene, scene_times, frames, max_rate_hz) -> None:
    rec.send_recording_name(scenario.name)
    info = {
        "scenario": scenario.name,
        "description": getattr(scenario, "description", ""),
        "status": tr.status,
        "numbering": "agents and arms are numbered 1..N as in the paper",
    }
    if getattr(scenario, "seed", None) is not None:
        info["seed"] = int(scenario.seed)
    rec.send_property("mjconsensus", rr.AnyValues(**info))
    w = _Writer(rec, tr.discrete)
    rows = sample_rows(tr.times, max_rate_hz)
    views = _log_robot(w, scenario, tr, rows) if tr.joints is not None else _log_agents(w, scenario, tr, rows)
    eye = _log_scene(w, scene, scene_times, sample_rows(scene_times, max_rate_hz)) if scene is not None else None
    camera = _log_frames(w, frames) if frames is not None else None
    _log_topology(w, scenario, tr)
    rec.send_blueprint(_blueprint(views, eye=eye, camera=camera, discrete=tr.discrete))


def write_rrd(
    path: str | Path,
    scenario: Scenario,
    trajectory: Trajectory,
    *,
    scene: Scene3D | None = None,
    frames: VideoFrames | tuple | None = None,
    application_id: str = "mjconsensus",
    max_rate_hz: float | None = None,
) -> Path:
    """Write a ``.rrd`` file with the run's time series, switching graph, 3D scene and video.

    Args:
      path: output file (parent folders are created); written whole or not at all
        (:func:`~mjconsensus._util.files.write_atomic`): a failure leaves what was there.
      scenario: the scenario that was run (graphs, gains, name).
      trajectory: its result; robot arms are recognised by ``trajectory.joints``.
      scene: body poses and geometry; default ``trajectory.extra.get("scene")``. Its samples are
        at ``scene.times`` or, if None, at the trajectory's samples.
      frames: rendered camera images, a :class:`~mjconsensus.scene3d.VideoFrames` or a tuple
        ``(times (F,), images (F, H, W, 3) uint8)``; stored as one encoded MP4 (AV1 if available).
      application_id: rerun application id (the viewer groups recordings by it).
      max_rate_hz: record at most this many samples per second of simulated time (the first
        sample at or after each tick, plus the last). Default: every sample. Graph switches are
        always recorded at their exact instants. Continuous time only.

    Returns the path. The blueprint shows the 3D arms (if any), the active graph and the time
    series at once.
    """
    tr = trajectory
    _check(scenario, tr)
    if max_rate_hz is not None:
        if tr.discrete:
            raise ValueError("max_rate_hz applies to continuous time; a discrete-time run is recorded step by step")
        if not (np.isfinite(max_rate_hz) and max_rate_hz > 0):
            raise ValueError(f"max_rate_hz must be positive, got {max_rate_hz}")
    scene = tr.extra.get("scene") if scene is None else scene
    if scene is not None and not isinstance(scene, Scene3D):
        raise TypeError(f"scene must be a Scene3D, got {type(scene).__name__}")
    if isinstance(frames, tuple):
        frames = VideoFrames(*frames)
    if frames is not None and not isinstance(frames, VideoFrames):
        raise TypeError(f"frames must be VideoFrames or (times, images), got {type(frames).__name__}")
    scene_times = None
    if scene is not None:
        scene_times = tr.times if scene.times is None else scene.times
        if len(scene_times) != scene.n_samples:
            raise ValueError(
                f"scene has {scene.n_samples} samples but the trajectory has {len(tr.times)}; set Scene3D.times"
            )

    # Encoded in memory and written by write_atomic, not by rerun's file sink: that sink logs
    # multi-line errors and then hangs in flush/disconnect when a write fails (full disk, file
    # size limit; rerun 0.46), and a recording must be put in place whole or not at all.
    rec = rr.RecordingStream(application_id)
    memory = rec.memory_recording()
    try:
        _log_all(rec, scenario, tr, scene, scene_times, frames, max_rate_hz)
        data = memory.drain_as_bytes()  # flushes the batcher; ends with the footer
    finally:
        rec.disconnect()
    return write_atomic(path, data)
