"""What a 3D view needs of a simulation: geometry once, body poses over time (pure numpy).

:func:`mjconsensus.outputs.video.scene_from_qpos` builds a :class:`Scene3D` from a MuJoCo run (what
``mjconsensus run --rrd`` does) and the recording draws it; neither side needs the other.
Conventions are MuJoCo's: positions in metres in the world frame, quaternions ``(w, x, y, z)``,
geom sizes with MuJoCo's meaning.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Geom",
    "Scene3D",
    "VideoFrames",
    "GraphArrows",
    "graph_arrows",
    "graph_arrows_bounds",
    "ArmLabels",
    "arm_labels",
    "graph_node_positions",
    "GRAPH_VIEW_BOUNDS",
    "GRAPH_NODE_RADIUS",
    "AGENT_COLORS",
    "GEOM_KINDS",
    "WORLD",
    "SCENE_RATE_HZ",
]

WORLD = "world"
SCENE_RATE_HZ = 50.0  # 3D poses in recordings: smooth to scrub (the video has 20 fps), 1/20 of the samples at 1 ms
GEOM_KINDS = ("capsule", "cylinder", "box", "sphere", "ellipsoid", "plane")
# matplotlib's tab10: the recording, the video and the PNG plots colour agent i the same way.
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
# The graph view: agents on a circle, agent 1 on top, then clockwise (screen y points down);
# the view is told to show the circle with room for the nodes and their labels, whatever its size.
GRAPH_CIRCLE_RADIUS = 120.0
GRAPH_NODE_RADIUS = 14.0
GRAPH_VIEW_BOUNDS = (-GRAPH_CIRCLE_RADIUS - 3 * GRAPH_NODE_RADIUS, GRAPH_CIRCLE_RADIUS + 3 * GRAPH_NODE_RADIUS)
_N_SIZE = {"capsule": 2, "cylinder": 2, "box": 3, "sphere": 1, "ellipsoid": 3, "plane": 2}


def _vector(name: str, value, n: int, *, default=None) -> np.ndarray:
    v = np.array(default if value is None else value, dtype=float).ravel()
    if v.shape != (n,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be {n} finite numbers, got {np.shape(value)} {value!r}")
    v.setflags(write=False)
    return v


@dataclass(frozen=True, eq=False)
class Geom:
    """One visual primitive rigidly attached to a body.

    Attributes:
      body: name of the body it moves with (``"world"`` for static geometry).
      kind: one of ``GEOM_KINDS``.
      size: MuJoCo semantics [m]: capsule/cylinder ``(radius, half_length)`` (axis = local z),
        box and ellipsoid half-extents ``(x, y, z)``, sphere ``(radius,)``, plane half-extents
        ``(x, y)`` (0 = unbounded; the recording draws it a little larger than the scene).
        Extra trailing entries (MuJoCo always stores three) are ignored.
      pos: ``(3,)`` position in the body frame [m].
      quat: ``(4,)`` orientation in the body frame, ``(w, x, y, z)``.
      rgba: ``(4,)`` colour, each in [0, 1].
      name: optional label.
    """

    body: str
    kind: str
    size: np.ndarray
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))
    rgba: np.ndarray = field(default_factory=lambda: np.array([0.7, 0.7, 0.7, 1.0]))
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in GEOM_KINDS:
            raise ValueError(f"Geom.kind must be one of {', '.join(GEOM_KINDS)}, got {self.kind!r}")
        size = np.array(self.size, dtype=float).ravel()
        n = _N_SIZE[self.kind]
        if size.size < n or not np.isfinite(size[:n]).all() or (size[:n] < 0).any():
            raise ValueError(f"Geom.size of a {self.kind} needs {n} non-negative numbers, got {self.size!r}")
        size = size[:n].copy()
        size.setflags(write=False)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "pos", _vector("Geom.pos", self.pos, 3))
        quat = _vector("Geom.quat", self.quat, 4)
        norm = math.sqrt(quat @ quat)
        if abs(norm - 1.0) > 1e-6 + 1e-5:  # np.isclose(norm, 1, atol=1e-6): atol + rtol |1|
            raise ValueError(f"Geom.quat must be a unit quaternion (w, x, y, z), got norm {norm:.6g}")
        object.__setattr__(self, "quat", quat)
        rgba = _vector("Geom.rgba", self.rgba, 4)
        if rgba.min() < 0 or rgba.max() > 1:
            raise ValueError(f"Geom.rgba entries must be in [0, 1], got {rgba.tolist()}")
        object.__setattr__(self, "rgba", rgba)


@dataclass(frozen=True, eq=False)
class Scene3D:
    """Body poses sampled at ``T`` instants and the geoms attached to the bodies.

    Attributes:
      body_names: ``B`` names, e.g. ``"arm_3/link"`` (``/`` separates the levels of the
        recording's entity tree; ``"world"`` is reserved for static geometry).
      xpos: ``(T, B, 3)`` body origins in the world frame [m] (MuJoCo ``d.xpos``).
      xquat: ``(T, B, 4)`` body orientations, ``(w, x, y, z)`` (MuJoCo ``d.xquat``).
      geoms: the primitives, each attached to one of ``body_names`` or to ``"world"``.
      times: ``(T,)`` sample times [s], or None if they are the trajectory's own samples.
      fixed: names of the bodies that never move (welded to the world), or None: then a body
        counts as fixed if it does not move over the samples given. A recording sent in
        pieces needs to know this from the start.
    """

    body_names: list[str]
    xpos: np.ndarray
    xquat: np.ndarray
    geoms: list[Geom]
    times: np.ndarray | None = None
    fixed: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        names = list(self.body_names)
        if len(set(names)) != len(names):
            raise ValueError(f"Scene3D.body_names must be unique, got {names}")
        if WORLD in names:
            raise ValueError(f"Scene3D.body_names must not contain {WORLD!r} (reserved for static geoms)")
        B = len(names)
        xpos = np.asarray(self.xpos, dtype=float)
        xquat = np.asarray(self.xquat, dtype=float)
        if xpos.ndim != 3 or xpos.shape[1:] != (B, 3):
            raise ValueError(f"Scene3D.xpos must be (T, {B}, 3), got {xpos.shape}")
        if xquat.shape != xpos.shape[:2] + (4,):
            raise ValueError(f"Scene3D.xquat must be ({xpos.shape[0]}, {B}, 4), got {xquat.shape}")
        if not (np.all(np.isfinite(xpos)) and np.all(np.isfinite(xquat))):
            raise ValueError("Scene3D.xpos and xquat must be finite")
        known = set(names) | {WORLD}
        for k, g in enumerate(self.geoms):
            if not isinstance(g, Geom):
                raise TypeError(f"Scene3D.geoms[{k}] must be a Geom, got {type(g).__name__}")
            if g.body not in known:
                raise ValueError(f"Scene3D.geoms[{k}].body {g.body!r} is not in body_names or {WORLD!r}")
        if self.times is not None:
            times = np.asarray(self.times, dtype=float)
            if times.shape != (xpos.shape[0],):
                raise ValueError(f"Scene3D.times must be ({xpos.shape[0]},), got {times.shape}")
            object.__setattr__(self, "times", times)
        if self.fixed is not None:
            fixed = tuple(self.fixed)
            unknown = set(fixed) - set(names)
            if unknown:
                raise ValueError(f"Scene3D.fixed names bodies not in body_names: {sorted(unknown)}")
            object.__setattr__(self, "fixed", fixed)
        object.__setattr__(self, "body_names", names)
        object.__setattr__(self, "geoms", list(self.geoms))
        object.__setattr__(self, "xpos", xpos)
        object.__setattr__(self, "xquat", xquat)

    @property
    def n_samples(self) -> int:
        return self.xpos.shape[0]


@dataclass(frozen=True, eq=False)
class VideoFrames:
    """Rendered camera images and the simulation times they show.

    Attributes:
      times: ``(F,)`` seconds (or steps), increasing.
      images: ``(F, H, W, 3)`` uint8 RGB.
      name: camera name, used in the recording's entity path ``camera/<name>``.
    """

    times: np.ndarray
    images: np.ndarray
    name: str = "main"

    def __post_init__(self) -> None:
        images = np.asarray(self.images)
        if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
            raise ValueError(f"VideoFrames.images must be (F, H, W, 3) uint8, got {images.shape} {images.dtype}")
        times = np.asarray(self.times, dtype=float)
        if times.shape != (images.shape[0],):
            raise ValueError(f"VideoFrames.times must be ({images.shape[0]},), got {times.shape}")
        if np.any(np.diff(times) <= 0):
            raise ValueError("VideoFrames.times must be strictly increasing")
        if not self.name or "/" in self.name:
            raise ValueError(f"VideoFrames.name must be a non-empty name without '/', got {self.name!r}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "images", images)


@dataclass(frozen=True, eq=False)
class GraphArrows:
    """The active graph drawn between the arms: one bracket-shaped arrow per edge ``j -> i``.

    An edge from sender ``j`` to receiver ``i`` rises from ``anchors[j]``, runs across at its own
    height, and comes down as an arrow onto ``anchors[i]`` (so edges of a row of agents do not
    lie on top of each other). Positions in metres, world frame.

    Attributes:
      senders, receivers: ``(E,)`` 0-based agent indices.
      weights: ``(E,)`` the edge weights ``alpha^{ij}``.
      tails: ``(E, 3, 3)`` the polyline ``anchors[j] -> up -> across``, for each edge.
      origins, vectors: ``(E, 3)`` the arrow that ends at ``anchors[i]``.
    """

    senders: np.ndarray
    receivers: np.ndarray
    weights: np.ndarray
    tails: np.ndarray
    origins: np.ndarray
    vectors: np.ndarray


def graph_arrows(
    anchors: np.ndarray,
    edges: Iterable[tuple[int, int, float]],
    *,
    rise: float = 0.25,
    level_step: float = 0.15,
    offset: float = 0.2,
) -> GraphArrows:
    """The :class:`GraphArrows` of ``edges`` (``(i, j, weight)``: i receives from j) between ``anchors``.

    ``anchors``: ``(N, 3)`` one point per agent [m] (above each arm). An edge spanning ``s =
    |i - j|`` agents runs across at ``rise + level_step * level`` above the anchors, with
    ``level = 2 s - 1`` for ``j < i`` and ``2 s`` for ``j > i``, and at ``-offset`` (``j < i``) or
    ``+offset`` (``j > i``) along y, so an edge and its reverse are apart. ``level_step``
    shrinks for many agents so the highest edge stays within ``rise + 2`` m.
    """
    a = np.asarray(anchors, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise ValueError(f"anchors must be (N, 3) finite positions, got {a.shape}")
    e = [(int(i), int(j), float(w)) for i, j, w in edges]
    recv = np.array([i for i, _, _ in e], dtype=int)
    send = np.array([j for _, j, _ in e], dtype=int)
    weights = np.array([w for _, _, w in e], dtype=float)
    if len(e) and (min(recv.min(), send.min()) < 0 or max(recv.max(), send.max()) >= len(a)):
        raise ValueError(f"edges name agents outside 0..{len(a) - 1}")
    span = np.abs(recv - send)
    forward = send < recv
    level = 2 * span - forward
    step = _level_step(len(a), level_step)
    lift = np.zeros((len(e), 3))
    lift[:, 2] = rise + step * level
    lift[:, 1] = np.where(forward, -offset, offset)
    top_j, top_i = a[send] + lift, a[recv] + lift
    tails = np.stack([a[send], top_j, top_i], axis=1) if len(e) else np.zeros((0, 3, 3))
    return GraphArrows(send, recv, weights, tails, top_i, a[recv] - top_i)


def _level_step(n: int, level_step: float) -> float:
    return min(level_step, 2.0 / max(1, 2 * (n - 1)))


def graph_arrows_bounds(
    anchors: np.ndarray, *, rise: float = 0.25, level_step: float = 0.15, offset: float = 0.2
) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``: the corners of the box that holds every point of the arrows of *every* edge
    between ``anchors`` (the :attr:`GraphArrows.tails` of :func:`graph_arrows` over all ``N (N -
    1)`` ordered pairs), in O(N) instead of building the N^2 arrows. No arrows (one agent): the box
    is empty, ``lo > hi``.

    Agent k meets every other m in both directions, at levels ``2 |k - m| - 1`` and ``2 |k - m|``:
    its arrows' tops lie between ``rise + step`` and ``rise + step * 2 max(k, N - 1 - k)`` above it,
    at ``-offset`` and ``+offset`` along y.
    """
    a = np.asarray(anchors, dtype=float)
    n = len(a)
    if n < 2:
        return np.full(3, np.inf), np.full(3, -np.inf)
    step = _level_step(n, level_step)
    k = np.arange(n)
    top = rise + step * 2 * np.maximum(k, n - 1 - k)
    lo = np.array([a[:, 0].min(), a[:, 1].min() - offset, min(a[:, 2].min(), (a[:, 2] + (rise + step)).min())])
    hi = np.array([a[:, 0].max(), a[:, 1].max() + offset, max(a[:, 2].max(), (a[:, 2] + top).max())])
    return lo, hi


@dataclass(frozen=True, eq=False)
class ArmLabels:
    """Each arm's number where the 3D view and the video draw it.

    Attributes:
      positions: ``(N, 3)`` the label points, world frame [m].
      texts: ``"1"`` .. ``"N"``: agents numbered from 1 as in the paper (and the command's ``arm i``).
    """

    positions: np.ndarray
    texts: tuple[str, ...]


def arm_labels(anchors: np.ndarray, *, drop: float = 0.12) -> ArmLabels:
    """The :class:`ArmLabels` of arms whose graph anchors are ``anchors`` (``(N, 3)`` [m]): each
    number ``drop`` below its arm's anchor, where that arm's incoming arrows point, above its reach."""
    a = np.asarray(anchors, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise ValueError(f"anchors must be (N, 3) finite positions, got {a.shape}")
    return ArmLabels(a - np.array([0.0, 0.0, drop]), tuple(str(i + 1) for i in range(len(a))))


def graph_node_positions(n: int) -> np.ndarray:
    """``(n, 2)`` the graph view's node centres: agent 1 on top, then clockwise, on a circle of
    :data:`GRAPH_CIRCLE_RADIUS` (screen coordinates, y down); all within :data:`GRAPH_VIEW_BOUNDS`
    by at least two node radii."""
    angle = np.pi / 2 - 2 * np.pi * np.arange(n) / n
    return GRAPH_CIRCLE_RADIUS * np.c_[np.cos(angle), -np.sin(angle)]
