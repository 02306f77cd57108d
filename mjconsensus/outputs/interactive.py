"""MuJoCo's interactive viewer on a running scenario: the controller in real time, the graph drawn.

:func:`watch` opens ``mujoco.viewer.launch_passive`` on the scenario's world and steps it with
the scenario's own controller (the compiled one where it builds, else the Python one: the same
machinery as ``mc.run``) so that simulated time follows the wall clock times ``speed``. Each
frame draws, as user geoms of the viewer's scene: one arrow per edge of the active graph, from
the sender j over to the receiver i (``graph[i, j] = 1``: i receives from j), and each arm's
number above it; an overlay shows ``t``, ``sigma(t)`` (the active graph, numbered from 1) and
the link-angle spread. Keys (besides the viewer's own: mouse to turn the camera, Tab and
Shift-Tab for its panels): Space pauses and resumes the run, Right arrow (while paused) steps
one frame's worth of simulated time (:data:`STEP_S`).

Ending cleanly. ``launch_passive`` renders in a daemon thread and registers ``glfw.terminate``
with ``atexit``; a process that leaves while that thread is still rendering destroys the window
under it, which on Mesa/X11 aborts at exit (a pthread priority assertion, exit 134, or an X
error in ``glXSwapBuffers``, exit 139). :func:`watch` therefore closes the viewer and joins its
render thread (which then destroys its window itself) before it returns.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.control_plan import ControlPlan
from mjconsensus.simulation.controller import ControllerRecords
from mjconsensus.simulation.mujoco_engine import Divergence
from mjconsensus.simulation.stepper import Rows, make_stepper
from mjconsensus.simulation.trajectory import spread
from mjconsensus.theory.schedules import n_steps as schedule_steps
from mjconsensus.theory.schedules import step_segments

__all__ = ["watch", "graph_geoms", "WatchResult", "STEP_S", "KEY_PAUSE", "KEY_STEP"]

FRAME_S = 1 / 60  # wall seconds between frames
STEP_S = 0.01  # simulated seconds one Right-arrow press advances while paused
KEY_PAUSE, KEY_STEP = 32, 262  # GLFW key codes: Space, Right arrow
ARROW_RGBA = np.array([1.0, 0.55, 0.1, 0.9], dtype=np.float32)
LABEL_RGBA = np.array([1.0, 1.0, 1.0, 0.0], dtype=np.float32)  # the label only: an invisible point
_JOIN_S = 10.0  # the render thread ends within a frame of close(); this bounds a stuck one


@dataclass(frozen=True)
class WatchResult:
    """How a :func:`watch` ended: ``t`` the simulated time reached, ``status`` completed | closed
    (the window was closed) | diverged, and a one-line ``message`` when diverged."""

    t: float
    status: str
    message: str = ""


@dataclass
class _Pause:
    """What the keys set: paused or running, and the Right-arrow presses not yet stepped."""

    paused: bool = False
    steps: int = 0


class _Run:
    """The scenario stepping forward in segments of one graph: the stepper ``mc.run`` uses."""

    def __init__(self, scenario: RobotScenario, duration: float):
        self.scenario, self.dt = scenario, scenario.dt
        self.n_steps = schedule_steps(duration, self.dt)
        self.segments = step_segments(scenario.schedule, self.n_steps, self.dt)
        self.world = w = ArmsWorld.for_scenario(scenario)
        w.set_joints(scenario.q0)
        self.plan = ControlPlan.from_scenario(scenario, self.dt, steps=self.n_steps)
        rows, records = Rows.empty(w.model, self.n_steps), ControllerRecords(self.n_steps + 1, scenario.n_agents)
        self.stepper = make_stepper("auto", w, self.plan, rows, scenario.torque_limit, records)
        if w.observer_act is not None:
            w.data.act[w.observer_act[:, None] + np.arange(4)] = self.stepper.initial_estimates()
        rows.keep(0, w.data)
        self.step = 0
        self.graph = self.segments[0][2] if self.segments else 0

    def advance(self, target: int) -> None:
        """Step up to step ``target`` (at most the run's last); raises :class:`Divergence`."""
        target = min(target, self.n_steps)
        for a, b, g in self.segments:
            if b <= self.step or a >= target:
                continue
            self.graph = g
            k = max(a, self.step)
            out = self.stepper.advance(k, min(b, target) - k, g)
            self.step = out.done
            if out.reason is not None:
                raise Divergence(f"diverged at t = {self.step * self.dt:.6g} s: {out.reason}")


def graph_geoms(scn: mujoco.MjvScene, laplacian: np.ndarray, bases: np.ndarray, height: float) -> None:
    """Replace ``scn``'s geoms by the graph's arrows (sender j to receiver i) and the arm numbers.

    Arm ``i``'s number is drawn at ``height`` above its base; an edge ``i <- j`` is a bridge over
    the row: up from arm j, across at a height that grows with ``|i - j|`` (so that long edges pass
    over short ones), and an arrow down onto arm i. Opposite edges of a pair lie side by side.
    """
    scn.ngeom = 0
    eye, size0 = np.eye(3).ravel(), np.zeros(3)
    capacity = scn.maxgeom

    def add(kind: int, rgba: np.ndarray) -> mujoco.MjvGeom | None:
        if scn.ngeom >= capacity:
            return None
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, kind, size0, np.zeros(3), eye, rgba)
        scn.ngeom += 1
        return g

    for i, base in enumerate(bases):
        g = add(mujoco.mjtGeom.mjGEOM_SPHERE, LABEL_RGBA)
        if g is not None:
            g.size[:] = 0.01
            g.pos[:] = base + [0.0, 0.0, height]
            g.label = f"arm {i + 1}"
    receivers, senders = np.nonzero((np.asarray(laplacian) != 0) & ~np.eye(len(bases), dtype=bool))
    for i, j in zip(receivers.tolist(), senders.tolist()):
        side = 0.12 if i > j else -0.12  # i <- j and j <- i side by side
        lift = height + 0.25 + 0.18 * abs(i - j)
        top_j = bases[j] + [0.0, side, height + 0.1]
        top_i = bases[i] + [0.0, side, height + 0.1]
        up_j, up_i = top_j + [0, 0, lift - height], top_i + [0, 0, lift - height]
        for kind, a, b in (
            (mujoco.mjtGeom.mjGEOM_CAPSULE, top_j, up_j),
            (mujoco.mjtGeom.mjGEOM_CAPSULE, up_j, up_i),
            (mujoco.mjtGeom.mjGEOM_ARROW, up_i, top_i),
        ):
            g = add(kind, ARROW_RGBA)
            if g is not None:
                mujoco.mjv_connector(g, kind, 0.04, np.asarray(a, float), np.asarray(b, float))


def _frame_row(cam: mujoco.MjvCamera, bases: np.ndarray, height: float) -> None:
    """A free camera in front of the row (looking along +y, a little down), every arm and arrow in view."""
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = bases.mean(axis=0) + [0.0, 0.0, 0.5 * height]
    cam.azimuth, cam.elevation = 90.0, -12.0
    cam.distance = 0.75 * (np.ptp(bases[:, 0]) + 2 * height) + 1.0


def _overlay(t: float, graph: int, q_link: np.ndarray, paused: bool, speed: float) -> list[tuple]:
    keys = "Space: pause/resume   Right: step (paused)"
    state = "paused" if paused else f"running at {speed:g}x"
    left = "t\nsigma(t)\nlink spread\n"
    right = f"{t:.3f} s\n{graph + 1}\n{spread(q_link):.3e} rad\n"
    return [
        (mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT, left, right),
        (mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, state, keys),
    ]


def _render_threads(before: set[threading.Thread]) -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t not in before]


def watch(
    scenario: RobotScenario,
    *,
    duration: float | None = None,
    speed: float = 1.0,
    on_ready: Callable[[], None] | None = None,
) -> WatchResult:
    """Open MuJoCo's viewer on ``scenario`` and run it at ``speed`` times real time until ``duration``
    simulated seconds (default the scenario's), the window is closed, or the run diverges.

    Needs a display (GLFW opens a window); ``on_ready`` is called once the world is built and
    the window is open. Returns how it ended; the viewer is closed and its thread joined.
    """
    import mujoco.viewer

    duration = scenario.duration if duration is None else duration
    run = _Run(scenario, duration)
    w = run.world
    bases = w.base_positions()
    height = w.link_reach() + 0.3
    pause = _Pause()

    def on_key(key: int) -> None:
        if key == KEY_PAUSE:
            pause.paused = not pause.paused
        elif key == KEY_STEP and pause.paused:
            pause.steps += 1

    before = set(threading.enumerate())
    status, message = "completed", ""
    handle = mujoco.viewer.launch_passive(w.model, w.data, key_callback=on_key, show_left_ui=False, show_right_ui=False)
    threads = _render_threads(before)
    try:
        _frame_row(handle.cam, bases, height)
        if on_ready is not None:
            on_ready()
        sim_t, wall = 0.0, time.perf_counter()
        per_frame = max(1, math.ceil(STEP_S / run.dt))
        with run.stepper.installed():  # the control callback, only while the loop steps
            while handle.is_running() and run.step < run.n_steps:
                now = time.perf_counter()
                if pause.paused:
                    target = run.step + per_frame * pause.steps
                    pause.steps = 0
                else:
                    sim_t += (now - wall) * speed
                    target = max(run.step, int(sim_t / run.dt))
                wall = now
                with handle.lock():
                    run.advance(target)
                    q = w.data.qpos[w.link_qpos]
                    graph_geoms(handle.user_scn, run.plan.laplacians[run.graph], bases, height)
                handle.set_texts(_overlay(run.step * run.dt, run.graph, q, pause.paused, speed))
                handle.sync()
                time.sleep(max(0.0, FRAME_S - (time.perf_counter() - now)))
        if run.step < run.n_steps:
            status = "closed"
    except Divergence as e:
        status, message = "diverged", str(e)
    finally:
        handle.close()
        for t in threads:  # the render loop leaves at its next frame and destroys its window
            t.join(_JOIN_S)
    return WatchResult(run.step * run.dt, status, message)
