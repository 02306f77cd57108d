"""The rerun recording of a run (the only module that imports rerun).

Everything is read from the :class:`~mjconsensus.simulation.trajectory.Trajectory` (or pieces
of it, as a run goes), an optional :class:`~mjconsensus.outputs.scene3d.Scene3D` and camera
frames; nothing is simulated again. Whole arrays go out as columns (``send_columns``), static
data once. Entity tree, agents numbered 1..N as in the paper:

- ``arms/arm_<i>/{q_link, dq_link, q_rotor, dq_rotor, torque, xbar, u}`` (robot arms; ``torque``
  as applied, and beside ``q_link`` what the controller had: ``q_link_measured`` where the arms
  measure with noise or quantisation, ``q_link_estimate`` where an observer runs) or
  ``agents/agent_<i>/{state/x<k>, estimate/x<k>, u, y}`` (other scenarios);
- ``consensus/spread_<quantity>``: ``max_i - min_i`` over the agents at each sample, and
  ``consensus/log10_spread_<quantity>``: its base-10 logarithm (rerun's plots have no log
  axis; a spread of exactly 0 is left out);
- ``topology/graph``: the active graph (``GraphNodes`` "1".."N", directed ``GraphEdges``
  ``j -> i`` when agent i receives from agent j), logged at ``t = 0`` and at each switch;
  ``topology/sigma``: the active graph's number ``sigma`` (1-based), at the same instants;
- ``world/<body>/<geom>``: the 3D scene; ``world/graph/{tails,arrows}``: the active graph
  drawn between the arms (:func:`~mjconsensus.outputs.scene3d.graph_arrows`), at each switch;
  ``world/labels``: each arm's number 1..N (:func:`~mjconsensus.outputs.scene3d.arm_labels`);
- ``camera/<name>``: rendered video.

Continuous time is the ``time`` timeline (seconds), discrete time the ``step`` timeline.

A :class:`Recorder` sends one recording to any of: an ``.rrd`` file, a viewer it spawns, a
viewer or gRPC server at a URL, and a gRPC server with rerun's web viewer that it hosts.
:func:`write_rrd` writes a finished run to a file in one go, with the same calls.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import math
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjconsensus._util.files import PIPED_OUTPUT, piped_output, write_atomic
from mjconsensus._util.signals import ABANDONED, bounded_call, stop_pending
from mjconsensus.outputs.scene3d import (
    AGENT_COLORS,
    GRAPH_NODE_RADIUS,
    GRAPH_VIEW_BOUNDS,
    WORLD,
    ArmLabels,
    GraphArrows,
    Scene3D,
    VideoFrames,
    arm_labels,
    graph_arrows,
    graph_arrows_bounds,
    graph_node_positions,
)
from mjconsensus.outputs.viewer import VIEWER_TIMEOUT_S, spawn_viewer
from mjconsensus.scenarios.types import Scenario
from mjconsensus.simulation.trajectory import Trajectory, sample_rows

__all__ = ["write_rrd", "Recorder", "switch_rows", "AGENT_COLORS"]

_ROBOT_SERIES = (  # entity leaf, view title
    ("q_link", "Link angles q_i,1 [rad]"),
    ("q_rotor", "Rotor angles q_i,2 [rad]"),
    ("dq_link", "Link velocities [rad/s]"),
    ("dq_rotor", "Rotor velocities [rad/s]"),
    ("torque", "Motor torques [N m]"),
    ("xbar", "xbar_i = K2 x_i"),
    ("u", "Protocol input u_i = dx_i,4/dt"),
)
ROBOT_SPREADS = (  # quantity, label: the spreads of a robot run
    ("q_link", "link angle [rad]"),
    ("q_rotor", "rotor angle [rad]"),
    ("xbar", "xbar"),
)
SPREAD_VIEW = "Spread max_i - min_i"
LOG_SPREAD_VIEW = "log10 of spread max_i - min_i"
DISCONNECT_TIMEOUT_S = 5.0  # closing the sinks after the flush, at most: a peer that accepted and never answers
NO_DATA = "rerun handed over no data for the recording"  # never an empty file in place of a recording
FLUSH_TIMEOUT_S = VIEWER_TIMEOUT_S  # at the end: how long a viewer that stopped reading may hold the run up


def _color(i: int) -> np.ndarray:
    return AGENT_COLORS[i % len(AGENT_COLORS)]


def _lighter(c: np.ndarray, amount: float = 0.5) -> np.ndarray:
    return (c + (255 - c.astype(float)) * amount).astype(np.uint8)


def _spread(values: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``max_i - min_i`` of ``(T, N)`` values at each sample (NaN where one is NaN), into ``out``."""
    if values.shape[1] > 64 or values.shape[1] == 0:
        return np.subtract(values.max(axis=1), values.min(axis=1), out=out)
    hi = np.empty(len(values)) if out is None else out  # column by column: 6x faster than a
    hi[:] = values[:, 0]  # reduction along short rows
    lo = hi.copy()
    for k in range(1, values.shape[1]):
        np.maximum(hi, values[:, k], out=hi)
        np.minimum(lo, values[:, k], out=lo)
    return np.subtract(hi, lo, out=hi)


def switch_rows(graph_index: np.ndarray) -> np.ndarray:
    """Sample indices where a new graph becomes active: 0 and every change of ``graph_index``."""
    g = np.asarray(graph_index)
    return np.concatenate([[0], np.flatnonzero(g[1:] != g[:-1]) + 1]) if len(g) else np.zeros(0, int)


# --- what is recorded: series per agent and per view --------------------------------------------


@dataclass(frozen=True)
class _Series:
    """One entity of scalars, a batch per sample: the N agents of one quantity (kind ``"value"``,
    ``names``/``colors`` one per agent), or the spreads over the agents of k quantities."""

    path: str
    quantity: str  # key of _quantities()
    kind: str  # "value" (N agents), "spread" or "log10" (quantity: the k quantities, comma-separated)
    names: list[str]
    colors: np.ndarray  # (len(names), 3) uint8
    width: float


def _per_agent(path: str, quantity: str, names: list[str], colors: list[np.ndarray], width: float) -> _Series:
    return _Series(path, quantity, "value", names, np.array(colors, np.uint8).reshape(len(names), 3), width)


def _quantities(scenario, tr: Trajectory) -> dict[str, Callable[[], np.ndarray]]:
    """``(T, N)`` arrays by name, for a whole trajectory or a piece of one: views of it at once,
    the products (``xbar``, ``y``) when asked for (the layout needs only the names)."""

    def view(a: np.ndarray) -> Callable[[], np.ndarray]:
        return lambda: a

    states = tr.states
    q: dict[str, Callable[[], np.ndarray]]
    if tr.joints is not None:
        q = {leaf: view(tr.joints[:, :, k]) for k, leaf in enumerate(("q_link", "dq_link", "q_rotor", "dq_rotor"))}
        q["xbar"] = lambda: states @ np.asarray(scenario.gains.K2, float)
        q["u"] = view(tr.inputs)
        if tr.torques is not None:
            q["torque"] = view(tr.torques)
        if tr.measured is not None:  # what the controllers saw beside the truth: measured and estimated angles
            q["q_link_measured"] = view(tr.measured if tr.measured.ndim == 2 else tr.measured[:, :, 0])
        if tr.estimates is not None:
            q["q_link_estimate"] = view(tr.estimates if tr.estimates.ndim == 2 else tr.estimates[:, :, 0])
        return q
    q = {f"x{k + 1}": view(states[:, :, k]) for k in range(states.shape[2])}
    if tr.estimates is not None:
        q.update({f"s{k + 1}": view(tr.estimates[:, :, k]) for k in range(tr.estimates.shape[2])})
    C = getattr(scenario, "C", None)
    if C is not None:
        q["y"] = lambda: states @ np.ravel(np.asarray(C, float))
    q["u"] = view(tr.inputs)
    return q


def _layout(scenario, tr: Trajectory) -> tuple[list[_Series], dict[str, list[str]]]:
    """Every entity of scalars and the time-series views (title -> entity paths) of a run like ``tr``."""
    series: list[_Series] = []
    views: dict[str, list[str]] = {}
    N = tr.n_agents
    have = _quantities(scenario, tr)
    colors = [_color(i) for i in range(N)]

    def add(view: str, s: _Series) -> None:
        series.append(s)
        views.setdefault(view, []).append(s.path)

    def spreads(pairs) -> None:  # one entity for the spreads of all quantities, one for their log10
        keys = ",".join(key for key, _ in pairs)
        cols = np.array([_color(k + 7) for k in range(len(pairs))], np.uint8)
        for kind, path, view, label in (
            ("spread", "consensus/spread", SPREAD_VIEW, "spread of"),
            ("log10", "consensus/log10_spread", LOG_SPREAD_VIEW, "log10 spread of"),
        ):
            add(view, _Series(path, keys, kind, [f"{label} {w}" for _, w in pairs], cols, 2.0))

    if tr.joints is not None:
        arms = [f"arm {i + 1}" for i in range(N)]
        for leaf, title in _ROBOT_SERIES:
            if leaf in have:
                add(title, _per_agent(f"arms/{leaf}", leaf, arms, colors, 1.5))
            if leaf == "q_link":
                for sub, label, lighter in (
                    ("q_link_measured", "measured", 0.35),
                    ("q_link_estimate", "estimate", 0.6),
                ):
                    if sub in have:
                        names = [f"{a} {label}" for a in arms]
                        add(title, _per_agent(f"arms/{sub}", sub, names, [_lighter(c, lighter) for c in colors], 1.0))
        spreads(list(ROBOT_SPREADS))
        return series, views
    sub = "[k]" if tr.discrete else "(t)"
    m = tr.states.shape[2]
    agents = [f"agent {i + 1}" for i in range(N)]
    if "y" in have:
        add(f"Outputs y_i{sub} = C x_i", _per_agent("agents/y", "y", agents, colors, 1.5))
    for k in range(m):
        title = f"x_i,{k + 1}{sub}" + (" (state, estimate lighter)" if tr.estimates is not None else "")
        add(title, _per_agent(f"agents/state/x{k + 1}", f"x{k + 1}", agents, colors, 1.5))
        if tr.estimates is not None:
            names = [f"{a} estimate" for a in agents]
            add(title, _per_agent(f"agents/estimate/x{k + 1}", f"s{k + 1}", names, [_lighter(c) for c in colors], 1.0))
    add(f"Inputs u_i{sub}", _per_agent("agents/u", "u", agents, colors, 1.5))
    spreads([(f"x{k + 1}", f"x_{k + 1}") for k in range(m)])
    return series, views


class _Columns:
    """The values of every entity at some rows, ``(rows, k)``: the N agents of a quantity, or the
    spreads of k quantities (kind "spread"; their log10: "log10"). Each quantity is taken at the
    rows once (one contiguous float64 copy, what rerun sends), for its series and its spread."""

    def __init__(self, q: dict[str, Callable[[], np.ndarray]], rows: np.ndarray) -> None:
        self._q = q
        every = len(rows) and rows[0] == 0 and rows[-1] == len(rows) - 1 and np.all(np.diff(rows) == 1)
        self._rows: slice | np.ndarray = slice(None, len(rows)) if every else rows  # a slice: no index array
        self._at: dict[str, np.ndarray] = {}
        self._spread: dict[str, np.ndarray] = {}

    def _values(self, key: str) -> np.ndarray:
        if key not in self._at:
            self._at[key] = np.ascontiguousarray(np.asarray(self._q[key]())[self._rows], dtype=np.float64)
        return self._at[key]

    def __call__(self, s: _Series) -> np.ndarray:
        if s.kind == "value":  # one batch of N scalars per sample
            return self._values(s.quantity)
        keys = s.quantity.split(",")
        if s.quantity not in self._spread:
            spread = np.empty((len(self._values(keys[0])), len(keys)))
            for k, key in enumerate(keys):
                _spread(self._values(key), out=spread[:, k])
            self._spread[s.quantity] = spread
        spread = self._spread[s.quantity]
        if s.kind != "log10":
            return spread
        out = np.full_like(spread, np.nan)  # a spread of exactly 0 (or NaN) has no logarithm: left out
        return np.log10(spread, out=out, where=spread > 0)


# --- 3D scene ---------------------------------------------------------------------------------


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


def _moves(scene: Scene3D, b: int, fixed: frozenset[str] | None) -> bool:
    """Whether body ``b`` moves; ``fixed``: ``scene.fixed`` as a set (None: not known, judged
    from its poses)."""
    if fixed is not None:
        return scene.body_names[b] not in fixed
    pos, quat = scene.xpos[:, b], scene.xquat[:, b]
    return bool(np.ptp(pos, axis=0).max() >= 1e-12 or np.ptp(quat, axis=0).max() >= 1e-12)


def _eye(points: np.ndarray) -> dict:
    """The 3D view's eye: from the front (-y, where the MuJoCo camera is), close enough that the row fills it."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    extent = float(max(np.max(hi - lo), 1.0))
    centre = (lo + hi) / 2
    return {
        "look_target": centre,
        "position": centre + np.array([0.0, -0.8 * extent, 0.1 * extent]),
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


def _local(url: str) -> str:
    """A server's URL as this machine's own viewers reach it (it listens on every interface)."""
    return url.replace("//0.0.0.0:", "//localhost:").replace("//127.0.0.1:", "//localhost:")


@dataclass(frozen=True, eq=False)
class _DrawnGraph:
    senders: np.ndarray
    edge_ids: list[tuple[str, str]]
    labels: list[str]
    colors: np.ndarray
    tails: np.ndarray
    origins: np.ndarray
    vectors: np.ndarray


# --- the recorder -------------------------------------------------------------------------------


class Recorder:
    """One rerun recording, sent as it is made: the static parts first, then samples in pieces.

    Open it with :meth:`open`, call :meth:`begin` once (with the first samples, or all of them),
    :meth:`send` for each further piece of samples, :meth:`send_frames` for camera images,
    and :meth:`close`. Sample times must increase from one piece to the next.
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        *,
        rrd: Path | None,
        urls: dict[str, str],
        memory: rr.BinaryStream | None = None,
        piped: contextlib.ExitStack | None = None,
        viewer_timeout_s: float | None = None,
    ) -> None:
        self.rec = rec
        self.rrd = rrd
        self._memory = memory  # the .rrd's bytes, written whole by save() or close()
        self._piped = piped  # or: rerun's file sink writes the .rrd through piped_output, put in place by save()
        self._saved = False
        self._peer_problem: str | None = None  # why a viewer or server did not take the data: not waited for again
        self.viewer_timeout_s = viewer_timeout_s  # None: FLUSH_TIMEOUT_S, read when the wait begins
        self.urls = urls  # what a viewer connects to: {"grpc": ..., "web": ...} for a served recording
        # called after each series is sent: a live stream sent from a thread of its own lets
        # the simulation's thread have the GIL there (else it waits a switch interval, 5 ms)
        self.between_sends: Callable[[], None] | None = None
        self._scenario: Scenario | None = None
        self._series: list[_Series] = []
        self._views: dict[str, list[str]] = {}
        self._eye: dict | None = None
        self._camera: str | None = None
        self._last_graph: int | None = None
        self._last_time: float | None = None
        self._last_switch: float | None = None
        self._bodies: dict[str, str] = {}
        self._moving: list[int] = []
        self._anchors: np.ndarray | None = None
        self._labels = False
        self._drawn: dict[int, _DrawnGraph] = {}
        self._n = 0

    # sinks

    @classmethod
    def open(
        cls,
        *,
        application_id: str = "mjconsensus",
        rrd: str | Path | None = None,
        connect: str | None = None,
        spawn_port: int | None = None,
        serve_grpc_port: int | None = None,
        serve_grpc_bind: str = "0.0.0.0",
        web_port: int | None = None,
        server_memory_limit: str = "25%",
        viewer_timeout_s: float | None = None,
    ) -> Recorder:
        """A recording sent to every sink asked for (any combination, at least one).

        ``rrd``: a file; ``connect``: the URL of a running viewer or gRPC server
        (``rerun+http://host:port/relay``; ``/proxy`` for rerun up to 0.46); ``spawn_port``: start
        a desktop viewer listening on this port and stream to it; ``serve_grpc_port``: host a gRPC
        server on this port (it keeps everything for viewers that connect late, up to ``server_memory_limit``), and with
        ``web_port`` also rerun's web viewer over HTTP, pointed at that server; ``serve_grpc_bind``:
        the address that server listens on (every interface by default; rerun's web viewer always
        listens on every interface).
        """
        if web_port is not None and serve_grpc_port is None:
            raise ValueError("web_port needs serve_grpc_port: the web viewer shows what that server holds")
        # A file alone: rerun's batcher need not gather rows on a timer (its ticks cost the run
        # 10-15 % of the recording's CPU time); each chunk goes to the file as it is sent.
        file_only = spawn_port is None and connect is None and serve_grpc_port is None
        batching = rr.ChunkBatcherConfig.NEVER() if file_only else None
        rec = rr.RecordingStream(application_id, batcher_config=batching)
        sinks: list = []
        urls: dict[str, str] = {}
        path = memory = piped = None
        if rrd is not None:
            # Never written by rerun's file sink to the file itself: that sink logs multi-line
            # errors and then hangs in flush/disconnect when a write fails (full disk, file size
            # limit; rerun 0.46 and 0.47), and a recording must be put in place whole or not at
            # all. A file alone: rerun's file sink writes into a pipe that a thread of ours copies
            # to the temporary file (piped_output), so rerun encodes and writes while the samples
            # are sent, and a failed write is ours. With a viewer or server: encoded in memory
            # and written by write_atomic at save() (a silent peer holds up rerun's disconnect,
            # and so the end of a file sink, for ever; the memory sink has every row meanwhile).
            path = Path(rrd)
            if file_only and PIPED_OUTPUT:
                piped = contextlib.ExitStack()
                try:
                    sinks.append(rr.FileSink(piped.enter_context(piped_output(path, if_empty=NO_DATA))))
                except BaseException as e:  # no file: the temporary one goes
                    piped.__exit__(type(e), e, e.__traceback__)
                    raise
            else:
                memory = rr.binary_stream(recording=rec)
                sinks.append(memory)
        if spawn_port is not None:
            urls["spawn"] = spawn_viewer(spawn_port)  # ViewerError (one line) if it does not start
            sinks.append(rr.GrpcSink(urls["spawn"]))
        if connect is not None:
            sinks.append(rr.GrpcSink(connect))
            urls["connect"] = connect
        if serve_grpc_port is not None:
            server = rr.GrpcServerSink(
                bind_ip=serve_grpc_bind, port=serve_grpc_port, server_memory_limit=server_memory_limit
            )
            sinks.append(server)
            urls["grpc"] = _local(server.uri)
        if not sinks:
            raise ValueError("a recording needs a file, a viewer or a server to go to")
        try:
            rec.set_sinks(*sinks)
        except BaseException as e:
            if piped is not None:
                piped.__exit__(type(e), e, e.__traceback__)
            raise
        if web_port is not None:
            # Every interface, as rerun up to 0.46 always did (0.47 added bind_ip, default 127.0.0.1):
            # the page holds no data, and a browser on another machine needs it.
            every = {"bind_ip": "0.0.0.0"} if "bind_ip" in inspect.signature(rr.serve_web_viewer).parameters else {}
            rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=urls["grpc"], **every)
            urls["web"] = f"http://localhost:{web_port}/?url={_local(urls['grpc'])}"
        return cls(rec, rrd=path, urls=urls, memory=memory, piped=piped, viewer_timeout_s=viewer_timeout_s)

    def _viewer_wait(self) -> float:
        return FLUSH_TIMEOUT_S if self.viewer_timeout_s is None else self.viewer_timeout_s

    def flush(self, timeout_s: float | None = None) -> str | None:
        """Push what was sent to every sink; ``None``, or why a sink did not take it all.

        A viewer or server that did not take the data once is not waited for again (by a later
        flush, :meth:`save` or :meth:`close`): the command is held up by it once, at most
        ``timeout_s``, and a stop signal ends that wait (docs/promises.md).
        """
        if self._peer_problem is not None or not self.urls:  # a file alone is pushed by save()
            return self._peer_problem
        timeout_s = self._viewer_wait() if timeout_s is None else timeout_s
        try:  # in a thread: rerun's flush waits in native code, where no signal handler runs
            if not bounded_call(
                lambda: self.rec.flush(timeout_sec=timeout_s), timeout_s + 1, name="rerun-flush", peer=True
            ):
                why = "the command was stopped" if stop_pending() is not None else f"at most {timeout_s:g} s"
                self._peer_problem = f"stopped waiting for the viewer or server to take the data ({why})"
        except RuntimeError as e:  # rerun's "Flush timed out", or a peer that went away
            self._peer_problem = str(e)
        return self._peer_problem

    def close(self, *, keep_file: bool = True) -> str | None:
        """Flush and close every sink (a hosted server stops) and write the ``.rrd`` file, whole
        (``OSError`` if it cannot be written: what was there stays); ``None``, or why a viewer or
        server did not take everything.

        ``keep_file=False``: a recording that failed half-way; no file is written.
        """
        problem = self.flush()
        try:
            if keep_file and not self._saved:
                self.save()
        finally:
            if self._piped is not None:  # not saved: the temporary file goes, rerun's last bytes are dropped
                self._piped.__exit__(RuntimeError, RuntimeError("recording not kept"), None)
                self._piped = None
            if self._peer_problem is not None and self._memory is not None:
                # rerun's memory sink, when dropped, waits (holding the GIL) for every sink to take
                # the data: for ever, from a peer that never answers. It is kept till the process ends.
                ABANDONED.append(self._memory)
            self._memory = None
            closing = min(DISCONNECT_TIMEOUT_S, self._viewer_wait())
            if not _disconnect(self.rec, closing):
                problem = problem or "the connection did not close"
                problem += f" (a peer that never answered: given up after {closing:g} s)"
        return problem

    def save(self) -> Path | None:
        """Write the ``.rrd`` file now, whole, with everything sent so far (send nothing after).

        ``OSError`` if it cannot be written (what was at the path stays); None without a file.
        """
        if self._piped is not None:
            return self._save_piped()
        if self._memory is None or self.rrd is None:
            return None
        # A file alone waits for rerun's encoding however long it takes (a second stop signal ends
        # it); with a viewer or server, the flush waits on it too: bounded, as the flush is.
        wait = self._viewer_wait() if self.urls else math.inf
        got: list = []
        try:
            if self._peer_problem is None and not bounded_call(
                lambda: got.append(self._memory.read(flush=True, flush_timeout_sec=wait)),  # type: ignore[union-attr]
                wait + 1,
                name="rerun-save",
                interruptible=False,  # the output being written when a first signal comes is finished
            ):
                got = []
        except RuntimeError:  # a viewer or server that went away fails the flush of every sink: the memory has it all
            got = []
        # after a flush that a peer held up, the memory sink has every row: rerun's batcher
        # hands each chunk to all sinks before it waits for any of them to take it
        data = got[0] if got else self._memory.read(flush=False)
        self._saved = True
        if not data:  # never an empty file in place of a recording
            raise OSError(f"{NO_DATA} (its flush did not end within {wait:g} s)")
        return write_atomic(self.rrd, data)

    def _save_piped(self) -> Path:
        """End rerun's file sink (it encodes and writes the rest, then its footer) and put the
        file in place. A file alone waits for rerun however long it takes; a second stop signal
        ends the wait (:class:`~mjconsensus._util.signals.StopNow`), and nothing is kept."""
        assert self._piped is not None and self.rrd is not None
        piped, self._piped = self._piped, None
        self._saved = True
        try:
            if not bounded_call(self.rec.disconnect, math.inf, name="rerun-save", interruptible=False):
                raise RuntimeError("rerun did not finish the recording")  # pragma: no cover - no time limit
        except BaseException as e:
            ABANDONED.append(self.rec)  # its disconnect goes on in its thread; the pipe is still read
            piped.__exit__(type(e), e, e.__traceback__)
            raise
        piped.close()  # the pipe's end: rerun wrote all; OSError if the copy to the file failed
        return self.rrd

    # helpers

    def _index(self, times: np.ndarray):
        if self._discrete:
            return rr.TimeColumn("step", sequence=np.round(times).astype(np.int64))
        return rr.TimeColumn("time", duration=np.asarray(times, dtype=float))

    # the recording

    def begin(
        self,
        scenario: Scenario,
        first: Trajectory,
        *,
        scene: Scene3D | None = None,
        anchors: np.ndarray | None = None,
        camera: str | None = None,
    ) -> None:
        """The static parts, the layout and the blueprint, from ``first``: the run's first samples.

        ``scene``: the 3D geometry and its first poses (``scene.times`` set); ``anchors``:
        ``(N, 3)`` points above the arms between which the active graph is drawn (with a scene);
        ``camera``: the name of the frames :meth:`send_frames` will send, if any (the blueprint,
        sent once, has a view for them).
        """
        self._scenario = scenario
        self._discrete = first.discrete
        rec = self.rec
        rec.send_recording_name(scenario.name)
        info: dict[str, str | int] = {
            "scenario": scenario.name,
            "description": getattr(scenario, "description", ""),
            "numbering": "agents and arms are numbered 1..N as in the paper",
        }
        seed = getattr(scenario, "seed", None)
        if seed is not None:
            info["seed"] = int(seed)
        rec.send_property("mjconsensus", rr.AnyValues(**info))  # type: ignore[arg-type]  # any values, typed as bool
        self._series, self._views = _layout(scenario, first)
        self._n = first.n_agents
        for s in self._series:
            rec.log(
                s.path, rr.SeriesLines(names=s.names, colors=s.colors, widths=[s.width] * len(s.names)), static=True
            )
        self._begin_topology(scenario, first.n_agents)
        if scene is not None:
            self._begin_scene(scene, anchors)
        self._camera = None if camera is None else f"camera/{camera}"
        self.rec.send_blueprint(_blueprint(self._views, eye=self._eye, camera=self._camera, discrete=self._discrete))

    def _begin_topology(self, scenario, N: int) -> None:
        ids = [str(i + 1) for i in range(N)]
        self.rec.log(
            "topology/graph",
            rr.GraphNodes(
                ids,
                labels=ids,
                positions=graph_node_positions(N),
                colors=[_color(i) for i in range(N)],
                radii=GRAPH_NODE_RADIUS,
            ),
            static=True,
        )
        self.rec.log("topology/graph", rr.GraphEdges.from_fields(graph_type="directed"), static=True)
        self.rec.log(
            "topology/sigma",
            rr.SeriesLines(names="sigma (active graph number)", colors=(90, 90, 90), interpolation_mode="StepAfter"),
            static=True,
        )
        graphs = scenario.schedule.graphs
        self._labels = any(w != 1.0 for g in graphs for _, _, w in g.edges())

    def _begin_scene(self, scene: Scene3D, anchors: np.ndarray | None) -> None:
        rec = self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        with_geoms = {g.body for g in scene.geoms}
        used = [n for n in scene.body_names if n in with_geoms]
        entity = _body_entities(used)
        entity[WORLD] = "world/fixed"
        parts = [scene.xpos.reshape(-1, 3)]
        if anchors is not None:
            self._anchors = np.asarray(anchors, float)
            lo, hi = graph_arrows_bounds(self._anchors)  # where the arrows of any graph can reach
            if np.all(lo <= hi):
                parts.append(np.stack([lo, hi]))
            self._log_arm_labels(arm_labels(self._anchors))
        points = np.concatenate(parts)
        extent = float(max(np.ptp(points, axis=0).max(), 1.0))
        leaves: dict[str, set] = {}
        plane_half = 0.75 * extent + 1.0
        looks: dict[tuple, tuple] = {}  # a geom's pose and shape, made once for the geoms alike (every arm's)
        for k, g in enumerate(scene.geoms):
            leaf = rr.escape_entity_path_part(g.name.rsplit("/", 1)[-1]) if g.name else f"geom_{k}"
            if leaf in leaves.setdefault(g.body, set()):
                leaf = f"{leaf}_{k}"
            leaves[g.body].add(leaf)
            path = f"{entity[g.body]}/{leaf}"
            key = (g.kind, g.size.tobytes(), g.pos.tobytes(), g.quat.tobytes(), g.rgba.tobytes())
            if key not in looks:
                pose = rr.Transform3D(translation=g.pos, quaternion=rr.Quaternion(xyzw=_xyzw(g.quat)))
                looks[key] = (pose, _geom_archetype(g, plane_half))
            rec.log(path, *looks[key], static=True)  # one message a geom
        self._bodies = {}
        self._moving = []
        index = {name: b for b, name in reversed(list(enumerate(scene.body_names)))}  # the first of a name
        fixed = frozenset(scene.fixed) if scene.fixed is not None else None
        for name in used:
            b = index[name]
            self._bodies[name] = entity[name]
            if _moves(scene, b, fixed):
                self._moving.append(b)
            else:
                rec.log(
                    entity[name],
                    rr.Transform3D(
                        translation=scene.xpos[0, b], quaternion=rr.Quaternion(xyzw=_xyzw(scene.xquat[0, b]))
                    ),
                    static=True,
                )
        self._scene_names = scene.body_names
        self._eye = _eye(points)

    def _log_arm_labels(self, labels: ArmLabels) -> None:
        """``world/labels``: each arm's number (1..N) at its label point, once."""
        colors = [_color(i) for i in range(len(labels.texts))]
        points = rr.Points3D(labels.positions, labels=list(labels.texts), colors=colors, radii=0.03, show_labels=True)
        self.rec.log("world/labels", points, static=True)

    def send(self, piece: Trajectory, rows: np.ndarray | None = None, *, scene: Scene3D | None = None) -> None:
        """Samples ``rows`` of ``piece`` (default: all) as columns, the switches within it, and
        the poses of ``scene`` (at ``scene.times``)."""
        if self._scenario is None:
            raise RuntimeError("Recorder.send before Recorder.begin")
        rows = np.arange(len(piece.times)) if rows is None else np.asarray(rows)
        if len(rows):
            values = _Columns(_quantities(self._scenario, piece), rows)
            index = self._index(piece.times[rows])
            for s in self._series:
                self.rec.send_columns(s.path, indexes=[index], columns=rr.Scalars.columns(scalars=values(s)))
                if self.between_sends is not None:
                    self.between_sends()
        self._send_switches(piece)
        if scene is not None:
            self._send_scene(scene)

    def _send_switches(self, piece: Trajectory) -> None:
        g = np.asarray(piece.graph_index)
        if not len(g):
            return
        rows = switch_rows(g)
        if self._last_graph is not None and g[0] == self._last_graph:
            rows = rows[1:]
        self._last_graph = int(g[-1])
        self._last_time = float(piece.times[-1])
        if not len(rows):
            return
        self._last_switch = float(piece.times[rows[-1]])
        active = g[rows]
        index = self._index(piece.times[rows])
        drawn = [self._graph(int(k)) for k in active]
        counts = [len(d.senders) for d in drawn]
        # (E, 2) strings: rerun converts a numpy array at once, a list pair by pair (100x slower)
        edges = np.array([e for d in drawn for e in d.edge_ids], dtype=str).reshape(-1, 2)
        self.rec.send_columns(
            "topology/graph", indexes=[index], columns=rr.GraphEdges.columns(edges=edges).partition(counts)
        )
        self.rec.send_columns("topology/sigma", indexes=[index], columns=rr.Scalars.columns(scalars=active + 1.0))
        if self._anchors is None:
            return
        cat = lambda name: np.concatenate([getattr(d, name) for d in drawn])
        n = sum(counts)
        self.rec.send_columns(
            "world/graph/tails",
            indexes=[index],
            columns=rr.LineStrips3D.columns(
                strips=cat("tails"), colors=cat("colors"), radii=np.full(n, 0.025)
            ).partition(counts),
        )
        labels = [label for d in drawn for label in d.labels] if self._labels else None
        self.rec.send_columns(
            "world/graph/arrows",
            indexes=[index],
            columns=rr.Arrows3D.columns(
                origins=cat("origins"),
                vectors=cat("vectors"),
                colors=cat("colors"),
                radii=np.full(n, 0.04),
                labels=labels,
            ).partition(counts),
        )

    def _graph(self, k: int) -> _DrawnGraph:
        """Graph ``k`` as sent at each switch (made once per graph)."""
        if k not in self._drawn:
            assert self._scenario is not None  # begin() came first
            edges = self._scenario.schedule.graphs[k].edges(one_based=False)  # (i, j, w): i receives from j
            anchors = self._anchors if self._anchors is not None else np.zeros((self._n, 3))
            ga: GraphArrows = graph_arrows(anchors, edges)
            self._drawn[k] = _DrawnGraph(
                senders=ga.senders,
                edge_ids=[(str(j + 1), str(i + 1)) for i, j, _ in edges],  # sender -> receiver, 1-based
                labels=[f"{w:g}" for w in ga.weights],
                colors=AGENT_COLORS[ga.senders % len(AGENT_COLORS)],
                tails=ga.tails,
                origins=ga.origins,
                vectors=ga.vectors,
            )
        return self._drawn[k]

    def _send_scene(self, scene: Scene3D) -> None:
        if not self._moving or scene.n_samples == 0:
            return
        if scene.body_names != self._scene_names or scene.times is None:
            raise ValueError("a piece of the scene needs the bodies of the scene given to begin() and its times")
        index = self._index(scene.times)
        for b in self._moving:
            self.rec.send_columns(
                self._bodies[scene.body_names[b]],
                indexes=[index],
                columns=rr.Transform3D.columns(translation=scene.xpos[:, b], quaternion=_xyzw(scene.xquat[:, b])),
            )
            if self.between_sends is not None:
                self.between_sends()

    def end(self) -> None:
        """One more sigma point at the last sample, so the last dwell is drawn."""
        if self._last_time is not None and self._last_graph is not None and self._last_switch != self._last_time:
            self.rec.send_columns(
                "topology/sigma",
                indexes=[self._index(np.array([self._last_time]))],
                columns=rr.Scalars.columns(scalars=[self._last_graph + 1.0]),
            )

    def send_frames(self, frames: VideoFrames) -> None:
        """Camera images as one encoded MP4 (AV1 if available) with a frame reference per time."""
        from mjconsensus.outputs.video import encode_mp4

        dt = np.median(np.diff(frames.times)) if len(frames.times) > 1 else 1.0
        mp4 = encode_mp4(frames.images, fps=float(1.0 / dt), codec=_video_codec())
        path = f"camera/{frames.name}"
        if path != self._camera:
            raise ValueError(f"frames named {frames.name!r}, but begin() was told camera={self._camera!r}")
        asset = rr.AssetVideo(contents=mp4, media_type="video/mp4")
        stamps = asset.read_frame_timestamps_nanos()
        if len(stamps) != len(frames.times):
            raise RuntimeError(f"encoded video has {len(stamps)} frames, expected {len(frames.times)}")
        self.rec.log(path, asset, static=True)
        self.rec.send_columns(
            path, indexes=[self._index(frames.times)], columns=rr.VideoFrameReference.columns_nanos(stamps)
        )


# --- layout ------------------------------------------------------------------------------------


def _disconnect(rec: rr.RecordingStream, timeout_s: float = DISCONNECT_TIMEOUT_S) -> bool:
    """Close every sink, waiting at most ``timeout_s`` (and not past a stop signal).

    rerun's ``disconnect`` blocks, in native code that no signal interrupts, as long as a gRPC
    peer holds the connection open without answering. Given up on, it is left in a thread of its
    own, and rerun's exit handler (which would wait on it again) is removed; False then.
    """
    if bounded_call(rec.disconnect, timeout_s, name="rerun-disconnect", peer=True):
        return True
    rr.unregister_shutdown()
    ABANDONED.append(rec)  # its finaliser would wait on the peer again
    return False


def _graph_view() -> rrb.GraphView:
    """The graph as it was put (no forces move the nodes), all in view (a short view clipped the bottom nodes)."""
    bounds = rrb.VisualBounds2D(x_range=GRAPH_VIEW_BOUNDS, y_range=GRAPH_VIEW_BOUNDS)
    off = {"enabled": False}
    return rrb.GraphView(
        name="Active communication graph (j -> i: i receives from j)",
        origin="topology/graph",
        visual_bounds=bounds,
        force_link=rrb.archetypes.ForceLink(**off),
        force_many_body=rrb.archetypes.ForceManyBody(**off),
        force_position=rrb.archetypes.ForcePosition(**off),
        force_collision_radius=rrb.archetypes.ForceCollisionRadius(**off),
        force_center=rrb.archetypes.ForceCenter(**off),
    )


def _blueprint(views: dict[str, list[str]], *, eye: dict | None, camera: str | None, discrete: bool) -> rrb.Blueprint:
    link = rrb.TimeAxis(link="LinkToGlobal")
    panels = [
        rrb.TimeSeriesView(
            name=title,
            contents=paths,
            axis_x=link,
            plot_legend=rrb.PlotLegend(visible=True, corner="RightTop" if title == LOG_SPREAD_VIEW else None),
        )
        for title, paths in views.items()
    ]
    left: list[rrb.View] = []
    if eye is not None:
        left.append(
            rrb.Spatial3DView(
                name="Arms (MuJoCo) and the active graph", origin="world", eye_controls=rrb.EyeControls3D(**eye)
            )
        )
    if camera is not None:
        left.append(rrb.Spatial2DView(name="Camera", origin=camera))
    left.append(_graph_view())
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
        rrb.Vertical(*left, row_shares=shares), rrb.Grid(*panels, grid_columns=3), column_shares=[2, 3]
    )
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="step" if discrete else "time", state="collapsed"),
        collapse_panels=False,
    )


# --- a finished run to a file --------------------------------------------------------------------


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


def check_inputs(
    scenario: Scenario,
    trajectory: Trajectory,
    *,
    scene: Scene3D | None = None,
    frames: VideoFrames | tuple | None = None,
    max_rate_hz: float | None = None,
) -> tuple[Scene3D | None, VideoFrames | None]:
    """The checks :func:`write_rrd` makes; returns ``(scene, scene_times, frames)`` normalised."""
    tr = trajectory
    _check(scenario, tr)
    if max_rate_hz is not None:
        if tr.discrete:
            raise ValueError("max_rate_hz applies to continuous time; a discrete-time run is recorded step by step")
        if not (np.isfinite(max_rate_hz) and max_rate_hz > 0):
            raise ValueError(f"max_rate_hz must be positive, got {max_rate_hz}")
    scene = tr.scene if scene is None else scene
    if scene is not None and not isinstance(scene, Scene3D):
        raise TypeError(f"scene must be a Scene3D, got {type(scene).__name__}")
    if isinstance(frames, tuple):
        frames = VideoFrames(*frames)
    if frames is not None and not isinstance(frames, VideoFrames):
        raise TypeError(f"frames must be VideoFrames or (times, images), got {type(frames).__name__}")
    if scene is not None:
        scene_times = tr.times if scene.times is None else scene.times
        if len(scene_times) != scene.n_samples:
            raise ValueError(
                f"scene has {scene.n_samples} samples but the trajectory has {len(tr.times)}; set Scene3D.times"
            )
        scene = replace(scene, times=scene_times)
    return scene, frames


def write_rrd(
    path: str | Path,
    scenario: Scenario,
    trajectory: Trajectory,
    *,
    scene: Scene3D | None = None,
    frames: VideoFrames | tuple | None = None,
    anchors: np.ndarray | None = None,
    application_id: str = "mjconsensus",
    max_rate_hz: float | None = None,
) -> Path:
    """Write a ``.rrd`` file with the run's time series, switching graph, 3D scene and video.

    Args:
      path: output file (parent folders are created); written whole or not at all
        (:func:`~mjconsensus._util.files.write_atomic`): a failure leaves what was there.
      scenario: the scenario that was run (graphs, gains, name).
      trajectory: its result; robot arms are recognised by ``trajectory.joints``.
      scene: body poses and geometry; default ``trajectory.scene``. Its samples are
        at ``scene.times`` or, if None, at the trajectory's samples.
      frames: rendered camera images, a :class:`~mjconsensus.outputs.scene3d.VideoFrames` or a
        tuple ``(times (F,), images (F, H, W, 3) uint8)``; stored as one encoded MP4 (AV1 if available).
      anchors: ``(N, 3)`` points above the arms between which the active graph is drawn in the
        3D view (with a scene only).
      application_id: rerun application id (the viewer groups recordings by it).
      max_rate_hz: record at most this many samples per second of simulated time (the first
        sample at or after each tick, plus the last). Default: every sample. Graph switches are
        always recorded at their exact instants. Continuous time only.

    Returns the path. The blueprint shows the 3D arms (if any), the active graph and the time
    series at once.
    """
    tr = trajectory
    scene, video = check_inputs(scenario, tr, scene=scene, frames=frames, max_rate_hz=max_rate_hz)
    r = Recorder.open(application_id=application_id, rrd=path)
    try:
        r.begin(scenario, tr, scene=scene, anchors=anchors, camera=None if video is None else video.name)
        r.send(tr, sample_rows(tr.times, max_rate_hz), scene=scene)
        r.end()
        if video is not None:
            r.send_frames(video)
    except BaseException:
        r.close(keep_file=False)  # no half-written recordings
        raise
    r.close()
    return Path(path)
