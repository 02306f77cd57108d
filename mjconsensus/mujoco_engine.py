"""Example 1 in MuJoCo: the consensus torque applied by a control callback.

The callback runs at every RK4 stage (MuJoCo calls ``mjcb_control`` from each forward
pass), reads the joints by name-bound indices, and applies, for every arm, the
feedback-linearising torque for the high-order protocol ``u_i`` of the active graph, using
the same functions as the reference (:func:`~mjconsensus.protocols.state_feedback`,
:func:`~mjconsensus.robot.linearising_torque`). The active graph is set between steps from
an integer step count, so it is constant within each step and switches exactly at each
switching instant.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from .arms import ArmsWorld
from .protocols import state_feedback
from .robot import RobotParams, linearising_torque, state_from_joints
from .scenarios import RobotScenario
from .schedules import step_segments
from .trajectory import Trajectory

__all__ = [
    "control_callback",
    "ConsensusController",
    "simulate_mujoco",
    "warning_counts",
    "INTEGRATORS",
    "Divergence",
]

INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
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
        self.laplacians = [np.asarray(L, float) for L in laplacians]
        self.graph = 0
        self.max_abs_torque = 0.0
        self.error: BaseException | None = None

    def torque(self, q1, dq1, q2, dq2) -> np.ndarray:
        x = state_from_joints(q1, dq1, q2, dq2, self.params)
        u = state_feedback(x, self.laplacians[self.graph], self.K1, self.K2)
        return linearising_torque(q1, dq1, q2, dq2, u, self.params)

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        w = self.world
        try:
            tau = self.torque(d.qpos[w.link_qpos], d.qvel[w.link_dof], d.qpos[w.rotor_qpos], d.qvel[w.rotor_dof])
        except BaseException as e:  # noqa: BLE001 - an exception must not die inside MuJoCo's C call
            self.error = e
            tau = np.full(w.n_arms, np.nan)
        d.ctrl[w.actuator] = tau
        peak = float(np.max(np.abs(tau)))
        if not peak <= self.max_abs_torque:  # also catches NaN
            self.max_abs_torque = peak


def warning_counts(d: mujoco.MjData) -> dict[str, int]:
    return {name: int(d.warning[i].number) for i, name in enumerate(WARNING_NAMES)}


def _divergence_reason(ctrl: ConsensusController, d: mujoco.MjData, torque_limit: float | None) -> str | None:
    if ctrl.error is not None:
        return f"the controller raised {type(ctrl.error).__name__}: {ctrl.error}"
    bad = [n for n, c in warning_counts(d).items() if c and n in ("BADQPOS", "BADQVEL", "BADQACC", "BADCTRL", "INERTIA")]
    if bad:
        return "MuJoCo warned " + ", ".join(bad)
    if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
        return "the state became non-finite"
    if not np.isfinite(ctrl.max_abs_torque):
        return "the torque became non-finite"
    if torque_limit is not None and ctrl.max_abs_torque > torque_limit:
        return f"a torque of {ctrl.max_abs_torque:.4g} N m exceeded the limit of {torque_limit:g} N m"
    return None


@dataclass(frozen=True)
class _Log:
    qpos: np.ndarray
    qvel: np.ndarray


def simulate_mujoco(
    scenario: RobotScenario,
    *,
    duration: float | None = None,
    dt: float | None = None,
    integrator: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Trajectory, dict[str, int]]:
    """Run Example 1 (or any :class:`RobotScenario`) in MuJoCo.

    Returns the trajectory sampled at every step (``joints``, ``states`` = the paper's ``x``
    computed from the joints, ``inputs`` = protocol ``u``, ``torques``) and MuJoCo's warning
    counts. A diverging run (non-finite state, a MuJoCo BADQ*/BADCTRL warning, a torque
    above ``scenario.torque_limit``) stops at once and the trajectory up to the last good
    sample is returned with ``status="diverged"``; Ctrl-C gives ``status="interrupted"``.
    """
    from .reference import n_steps_for

    duration = scenario.duration if duration is None else duration
    dt = scenario.dt if dt is None else dt
    integrator = scenario.integrator if integrator is None else integrator
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; expected one of {', '.join(INTEGRATORS)}")
    n_steps = n_steps_for(duration, dt)
    segments = step_segments(scenario.schedule, n_steps, dt)
    p = scenario.params
    world = ArmsWorld.create(p, scenario.n_agents, dt=dt, integrator=integrator)
    m, d = world.model, world.data
    world.set_joints(scenario.q0)
    ctrl = ConsensusController(world, p, scenario.gains.K1, scenario.gains.K2, scenario.schedule.laplacians())

    qpos = np.empty((n_steps + 1, m.nq))
    qvel = np.empty((n_steps + 1, m.nv))
    gidx = np.empty(n_steps + 1, dtype=int)
    qpos[0], qvel[0] = d.qpos, d.qvel
    done, status, message = 0, "completed", ""
    with control_callback(ctrl):
        try:
            for a, b, g in segments:
                ctrl.graph = g
                gidx[a:b] = g
                for k in range(a, b):
                    mujoco.mj_step(m, d)
                    reason = _divergence_reason(ctrl, d, scenario.torque_limit)
                    if reason is not None:
                        raise Divergence(f"diverged at t = {d.time:.6g} s: {reason}")
                    qpos[k + 1], qvel[k + 1] = d.qpos, d.qvel
                    done = k + 1
                if progress is not None:
                    progress(done, n_steps)
        except Divergence as e:
            status, message = "diverged", str(e)
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted at t = {done * dt:.6g} s"
    n = done + 1
    gidx[done] = gidx[done - 1] if done else scenario.schedule.index_at(0.0)
    traj = _trajectory(world, ctrl, scenario, qpos[:n], qvel[:n], gidx[:n], dt)
    if status != "completed":
        traj = traj.truncated(n, status=status, message=message)
    traj.extra["world"] = world
    traj.extra["qpos"] = qpos[:n]
    return traj, warning_counts(d)


def _trajectory(world, ctrl, scenario, qpos, qvel, gidx, dt) -> Trajectory:
    """States, inputs and torques at the samples, computed with the controller's own functions."""
    joints = np.stack([qpos[:, world.link_qpos], qvel[:, world.link_dof], qpos[:, world.rotor_qpos], qvel[:, world.rotor_dof]], axis=-1)
    p = scenario.params
    x = state_from_joints(*np.moveaxis(joints, -1, 0), p)
    u = np.empty(joints.shape[:2])
    for g, L in enumerate(ctrl.laplacians):
        sel = gidx == g
        if sel.any():
            u[sel] = x[sel] @ ctrl.K1 - (x[sel] @ ctrl.K2) @ L.T
    tau = linearising_torque(*np.moveaxis(joints, -1, 0), u, p)
    return Trajectory(np.arange(len(qpos)) * dt, x, u, gidx, joints=joints, torques=tau)
