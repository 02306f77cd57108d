"""Example 1 in MuJoCo: the consensus torque applied by a control callback.

The callback runs at every RK4 stage (MuJoCo calls ``mjcb_control`` from each forward
pass), reads the joints by name-bound indices, and applies, for every arm, the
feedback-linearising torque for the high-order protocol ``u_i`` of the active graph, using
the same functions as the reference (:func:`~mjconsensus.protocols.state_feedback`,
:func:`~mjconsensus.robot.linearising_torque`). The active graph is set between steps from
an integer step count, so it is constant within each step and switches exactly at each
switching instant.

Two interchangeable controllers compute that torque: :class:`ConsensusController`, the
readable numpy version in a Python callback, and :class:`~mjconsensus.native.NativeController`,
the same formulas compiled to C and installed as a native callback, with a C loop that steps
a whole dwell interval, checks for divergence and records ``qpos``/``qvel`` after every step
(see ``simulate_mujoco(controller=...)``).
"""

from __future__ import annotations

import contextlib
import re
import warnings
from collections.abc import Callable, Iterator

import mujoco
import numpy as np
from scipy import sparse

from mjconsensus._util.signals import ctrl_c_flag
from mjconsensus.scenarios.types import INTEGRATORS as INTEGRATOR_NAMES
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.trajectory import Trajectory
from mjconsensus.theory.protocols import apply_by_graph, state_feedback
from mjconsensus.theory.robot import RobotParams, linearising_torque, state_from_joints, torque_limit_reason
from mjconsensus.theory.schedules import graph_at_step, step_segments
from mjconsensus.theory.schedules import n_steps as schedule_steps

__all__ = [
    "control_callback",
    "ConsensusController",
    "simulate_mujoco",
    "make_controller",
    "CONTROLLERS",
    "warning_counts",
    "INTEGRATORS",
    "Divergence",
]

INTEGRATORS = {name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}") for name in INTEGRATOR_NAMES}
WARNING_NAMES = [mujoco.mjtWarning(i).name.removeprefix("mjWARN_") for i in range(mujoco.mjtWarning.mjNWARNING)]


class Divergence(RuntimeError):
    """The run left the range where its result means anything."""


@contextlib.contextmanager
def control_callback(fn: Callable[[mujoco.MjModel, mujoco.MjData], None]) -> Iterator[None]:
    """Install ``fn`` as MuJoCo's process-global control callback; always remove it after."""
    if mujoco.get_mjcb_control() is not None:
        raise RuntimeError("a MuJoCo control callback is already installed in this process")
    mujoco.set_mjcb_control(fn)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(None)


class ConsensusController:
    """The callback body: protocol ``u`` of the active graph, then the linearising torque.

    ``graph`` (an index into ``laplacians``) is set by the stepping loop between steps.
    ``max_abs_torque`` keeps the largest torque applied since the last reset.
    """

    def __init__(self, world: ArmsWorld, params: RobotParams, K1, K2, laplacians):
        self.world = world
        self.params = params
        self.K1 = np.asarray(K1, float)
        self.K2 = np.asarray(K2, float)
        # Sparse for many arms, so a step costs O(edges), not O(N^2); dense is quicker for a few.
        self.laplacians = [
            sparse.csr_matrix(L, dtype=float) if np.shape(L)[0] > 64 else np.asarray(L, float) for L in laplacians
        ]
        self.graph = 0
        self.max_abs_torque = 0.0
        self.error: BaseException | None = None
        self.interrupted = False

    def torque(self, q1, dq1, q2, dq2) -> np.ndarray:
        x = state_from_joints(q1, dq1, q2, dq2, self.params)
        u = state_feedback(x, self.laplacians[self.graph], self.K1, self.K2)
        return linearising_torque(q1, dq1, q2, dq2, u, self.params)

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        w = self.world
        try:
            tau = self.torque(d.qpos[w.link_qpos], d.qvel[w.link_dof], d.qpos[w.rotor_qpos], d.qvel[w.rotor_dof])
        except KeyboardInterrupt:  # Ctrl-C landed in here: the stepping loop re-raises it after this step
            self.interrupted = True
            return
        except BaseException as e:
            self.error = e
            tau = np.full(w.n_arms, np.nan)
        d.ctrl[w.actuator] = tau
        peak = float(np.max(np.abs(tau)))
        if not peak <= self.max_abs_torque:  # also catches NaN
            self.max_abs_torque = peak


@contextlib.contextmanager
def captured_mujoco_warnings() -> Iterator[list[str]]:
    """Collect MuJoCo's warning texts during the block (instead of dm_control's absl log lines).

    MuJoCo sends a warning's text once per run, at its first occurrence; the counts stay in
    ``d.warning``. The handler in place before is restored, also after a failure.
    """
    texts: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(texts.append)
    try:
        yield texts
    finally:
        mujoco.set_mju_user_warning(previous)


def warning_counts(d: mujoco.MjData) -> dict[str, int]:
    return {name: int(d.warning[i].number) for i, name in enumerate(WARNING_NAMES)}


# Warnings that mean the numbers no longer mean anything (checked after every step).
_FATAL_WARNINGS = [
    (int(getattr(mujoco.mjtWarning, f"mjWARN_{n}")), n) for n in ("BADQPOS", "BADQVEL", "BADQACC", "BADCTRL", "INERTIA")
]


def in_arm_numbering(text: str, world: ArmsWorld) -> str:
    """MuJoCo's warning ``text`` with its 0-based ``DOF k`` and ``ACTUATOR k`` named by arm, 1..N.

    ``"... CTRL at ACTUATOR 2 ..."`` becomes ``"... CTRL at the motor of arm 3 (MuJoCo's ACTUATOR 2) ..."``.
    """
    names = {("ACTUATOR", int(a)): f"the motor of arm {i + 1}" for i, a in enumerate(world.actuator)}
    names.update({("DOF", int(v)): f"the link hinge of arm {i + 1}" for i, v in enumerate(world.link_dof)})
    names.update({("DOF", int(v)): f"the rotor hinge of arm {i + 1}" for i, v in enumerate(world.rotor_dof)})

    def named(m: re.Match) -> str:
        what = names.get((m.group(1), int(m.group(2))))
        return m.group(0) if what is None else f"{what} (MuJoCo's {m.group(0)})"

    return re.sub(r"\b(ACTUATOR|DOF) (\d+)\b", named, text)


def _with_texts(reason: str, texts: list[str], world: ArmsWorld) -> str:
    """A MuJoCo-warning reason with MuJoCo's own words (which say the DOF or actuator), arms 1..N."""
    if reason.startswith("MuJoCo warned") and texts:
        return f"{reason} ({' '.join(in_arm_numbering(t, world) for t in texts)})"
    return reason


def _divergence_reason(ctrl: ConsensusController, d: mujoco.MjData, torque_limit: float | None) -> str | None:
    if ctrl.error is not None:
        return f"the controller raised {type(ctrl.error).__name__}: {ctrl.error}"
    bad = [name for i, name in _FATAL_WARNINGS if d.warning[i].number]
    if bad:
        return "MuJoCo warned " + ", ".join(bad)
    if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
        return "the state became non-finite"
    if not np.isfinite(ctrl.max_abs_torque):
        return "the torque became non-finite"
    if torque_limit is not None and ctrl.max_abs_torque > torque_limit:
        return torque_limit_reason(ctrl.max_abs_torque, torque_limit)
    return None


CONTROLLERS = ("auto", "native", "python")
# Steps per call into the native loop: about N * steps <= this, so Ctrl-C (seen between
# calls) answers within ~50 ms however long a dwell interval is.
_CHUNK_ARM_STEPS = 20_000


def make_controller(kind: str, world: ArmsWorld, params: RobotParams, K1, K2, laplacians):
    """``(controller, name)`` for ``kind`` in :data:`CONTROLLERS`.

    ``"auto"`` is the native (compiled) controller if it can be built here, else the Python
    one with a ``RuntimeWarning`` saying why; ``"native"`` raises
    :class:`~mjconsensus.native.NativeUnavailable` instead of falling back.
    """
    if kind not in CONTROLLERS:
        raise ValueError(f"unknown controller {kind!r}; expected one of {', '.join(CONTROLLERS)}")
    if kind in ("auto", "native"):
        from mjconsensus.simulation.native import NativeController, NativeUnavailable

        try:
            return NativeController(world, params, K1, K2, laplacians), "native"
        except NativeUnavailable as e:
            if kind == "native":
                raise
            warnings.warn(
                f"native controller unavailable, using the (much slower) Python one: {e}", RuntimeWarning, stacklevel=3
            )
    return ConsensusController(world, params, K1, K2, laplacians), "python"


def _check_world(world: ArmsWorld, n_arms: int, dt: float, integrator: str) -> None:
    opt = world.model.opt
    if world.n_arms != n_arms:
        raise ValueError(f"world has {world.n_arms} arms, the scenario {n_arms}")
    if opt.timestep != dt:
        raise ValueError(f"world has timestep {opt.timestep:g} s, expected dt = {dt:g} s")
    if opt.integrator != INTEGRATORS[integrator]:
        raise ValueError(f"world integrates with {mujoco.mjtIntegrator(opt.integrator).name}, expected {integrator}")


def simulate_mujoco(
    scenario: RobotScenario,
    *,
    duration: float | None = None,
    dt: float | None = None,
    integrator: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    controller: str = "auto",
    world: ArmsWorld | None = None,
    on_chunk: Callable[[int, Callable[[int, int], Trajectory]], None] | None = None,
) -> tuple[Trajectory, dict[str, int]]:
    """Run Example 1 (or any :class:`RobotScenario`) in MuJoCo.

    Returns the trajectory sampled at every step (``joints``, ``states`` = the paper's ``x``
    computed from the joints, ``inputs`` = protocol ``u``, ``torques``) and MuJoCo's warning
    counts. A diverging run (non-finite state, a MuJoCo BADQ*/BADCTRL/INERTIA warning, a torque
    above ``scenario.torque_limit``) stops at once and the trajectory up to the last good
    sample is returned with ``status="diverged"``; Ctrl-C gives ``status="interrupted"``.

    ``controller``: ``"native"`` computes the torque in compiled C installed as MuJoCo's
    native callback and steps whole dwell intervals in C; ``"python"`` runs
    :class:`ConsensusController` in a Python callback, one ``mj_step`` per Python call;
    ``"auto"`` (default) is native where it can be built, else Python. Both give the same
    trajectory to rounding. ``world``: an :class:`ArmsWorld` to reuse (reset to ``q0``);
    it must have the scenario's arms, ``dt`` and integrator. ``trajectory.extra`` names the
    controller used (``"controller"``).

    ``on_chunk(done, samples)`` is called between chunks of steps (as ``progress`` is), with the
    steps done so far and ``samples(a, b)``, which returns samples ``a..b-1`` (``b <= done``)
    as the final trajectory will have them (``extra`` holds ``world`` and their ``qpos``):
    a live view can take the new samples when it wants them, at no cost when it does not.
    """
    duration = scenario.duration if duration is None else duration
    dt = scenario.dt if dt is None else dt
    integrator = scenario.integrator if integrator is None else integrator
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; expected one of {', '.join(INTEGRATORS)}")
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; expected one of {', '.join(CONTROLLERS)}")
    n_steps = schedule_steps(duration, dt)
    segments = step_segments(scenario.schedule, n_steps, dt)
    p = scenario.params
    if world is None:
        world = ArmsWorld.create(p, scenario.n_agents, dt=dt, integrator=integrator)
    else:
        _check_world(world, scenario.n_agents, dt, integrator)
        mujoco.mj_resetData(world.model, world.data)
    m, d = world.model, world.data
    world.set_joints(scenario.q0)
    laplacians = scenario.schedule.laplacians()
    ctrl, kind = make_controller(controller, world, p, scenario.gains.K1, scenario.gains.K2, laplacians)

    qpos = np.empty((n_steps + 1, m.nq))
    qvel = np.empty((n_steps + 1, m.nv))
    gidx = np.empty(n_steps + 1, dtype=int)
    qpos[0], qvel[0] = d.qpos, d.qvel
    limit = scenario.torque_limit
    done, status, message = 0, "completed", ""

    def samples(a: int, b: int) -> Trajectory:
        piece = _trajectory(
            world, ctrl, scenario, laplacians, qpos[a:b], qvel[a:b], gidx[a:b], dt, times=np.arange(a, b) * dt
        )
        piece.extra.update(world=world, qpos=qpos[a:b])
        return piece

    with (
        control_callback(ctrl.callback if kind == "native" else ctrl),
        ctrl_c_flag() as pressed,
        captured_mujoco_warnings() as texts,
    ):
        try:
            if kind == "native":
                from mjconsensus.simulation.native import STOP_REASONS, active

                chunk = max(1, _CHUNK_ARM_STEPS // world.n_arms)
                with active(ctrl):
                    for a, b, g in segments:
                        ctrl.graph = g
                        gidx[a:b] = g
                        k = a
                        while k < b:
                            n = min(chunk, b - k)
                            got, code = ctrl.run(m, d, n, qpos[k + 1 : k + 1 + n], qvel[k + 1 : k + 1 + n], limit)
                            k = done = k + got
                            if pressed():
                                raise KeyboardInterrupt
                            if code:
                                reason = _divergence_reason(ctrl, d, limit) or STOP_REASONS[code]
                                raise Divergence(f"diverged at t = {d.time:.6g} s: {_with_texts(reason, texts, world)}")
                            if on_chunk is not None:
                                on_chunk(done, samples)
                        if progress is not None:
                            progress(done, n_steps)
            else:
                for a, b, g in segments:
                    ctrl.graph = g
                    gidx[a:b] = g
                    for k in range(a, b):
                        mujoco.mj_step(m, d)
                        if ctrl.interrupted or pressed():
                            raise KeyboardInterrupt
                        why = _divergence_reason(ctrl, d, limit)
                        if why is not None:
                            raise Divergence(f"diverged at t = {d.time:.6g} s: {_with_texts(why, texts, world)}")
                        qpos[k + 1], qvel[k + 1] = d.qpos, d.qvel
                        done = k + 1
                    if on_chunk is not None:
                        on_chunk(done, samples)
                    if progress is not None:
                        progress(done, n_steps)
        except Divergence as e:
            status, message = "diverged", str(e)
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted at t = {done * dt:.6g} s"
    for text in texts:  # warnings that did not stop the run (e.g. a full contact buffer)
        if text not in message:
            warnings.warn(f"MuJoCo: {in_arm_numbering(text, world)}", RuntimeWarning, stacklevel=2)
    n = done + 1
    gidx[done] = graph_at_step(scenario.schedule, done, dt)  # the step that would come next
    rows: slice | np.ndarray = slice(0, n)
    try:
        traj = _trajectory(world, ctrl, scenario, laplacians, qpos[rows], qvel[rows], gidx[rows], dt)
    except MemoryError as e:  # the stepping is done: keep what the summary needs, the first and last samples
        rows = ends = np.unique([0, n - 1])
        traj = _trajectory(world, ctrl, scenario, laplacians, qpos[ends], qvel[ends], gidx[ends], dt, times=ends * dt)
        traj.extra["steps"] = n - 1
        traj.extra["out_of_memory"] = (
            f"out of memory assembling the results of {n - 1:,} steps ({' '.join(str(e).split()) or 'MemoryError'}); "
            "the summary has the final state only (no time to agreement), the other outputs need every sample"
        )
    if status != "completed":
        traj = traj.truncated(len(traj.times), status=status, message=message)
    traj.extra["world"] = world
    traj.extra["qpos"] = qpos[rows]
    traj.extra["controller"] = kind
    return traj, warning_counts(d)


def _trajectory(world, ctrl, scenario, laplacians, qpos, qvel, gidx, dt, *, times=None) -> Trajectory:
    """States, inputs and torques at the samples (at ``times``, default ``k dt``), computed with
    the controller's own functions."""
    cols = (qpos[:, world.link_qpos], qvel[:, world.link_dof], qpos[:, world.rotor_qpos], qvel[:, world.rotor_dof])
    p = scenario.params
    x = state_from_joints(*cols, p)
    # The protocol for all samples of one graph at once; sparse L: O(edges) per sample.
    sparse_laps = [sparse.csr_matrix(L) for L in laplacians]
    u = apply_by_graph(lambda xs, L: state_feedback(xs, L, ctrl.K1, ctrl.K2), gidx, sparse_laps, x)
    tau = linearising_torque(*cols, u, p)
    times = np.arange(len(qpos)) * dt if times is None else np.asarray(times, float)
    return Trajectory(times, x, u, gidx, joints=np.stack(cols, axis=-1), torques=tau)
