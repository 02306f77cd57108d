"""Robot arms in MuJoCo: the consensus torque applied by a control callback.

MuJoCo calls ``mjcb_control`` in every forward pass, so at every RK4 stage, after the position
and velocity stages and before the actuators' dynamics (MuJoCo's ``mj_forwardSkip``). The
callback reads each arm by name-bound indices and applies, for every arm, the
feedback-linearising torque for the high-order protocol ``u_i`` of the active graph, using the
same functions as the reference (:func:`~mjconsensus.theory.protocols.state_feedback`,
:func:`~mjconsensus.theory.robot.linearising_torque`). The active graph is set between steps
from an integer step count, so it is constant within each step and switches exactly at each
switching instant.

What a physical arm adds (:mod:`mjconsensus.scenarios.robot_effects`, docs/robots.md) is in the
same callback: with ``measure = "link_angle"`` the arm's ``jointpos`` sensor gives ``y_i`` and
each arm's observer state ``s_i`` lives in the activations of four zero-force actuators with
integrator dynamics (``act_dot = ctrl``): the callback sets their ``ctrl`` to ``ds_i/dt``, which
MuJoCo's ``mj_fwdActuation`` then turns into ``act_dot`` in the same forward pass, so RK4
integrates the observers with the arms, stage by stage. RK4's later stages skip the sensors,
so a controller that evaluates at every stage refreshes them (``mj_sensorPos``). Sampling,
actuation and network delays, message loss, noise and quantisation follow
:mod:`mjconsensus.simulation.control_plan`.

Two interchangeable controllers compute all this:
:class:`~mjconsensus.simulation.controller.ConsensusController`, the readable numpy version in
a Python callback, and :class:`~mjconsensus.simulation.native.NativeController`,
the same formulas compiled to C and installed as a native callback, with a C loop that steps
many steps, checks for divergence and records ``qpos``/``qvel``/``act`` after every step
(see ``simulate_mujoco(controller=...)``). Both record, at the first stage of every step,
the torque they apply, ``u`` and the measured link angle.
"""

from __future__ import annotations

import contextlib
import re
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import replace

import mujoco
import numpy as np

from mjconsensus._util.signals import ctrl_c_flag
from mjconsensus.scenarios.types import INTEGRATORS as INTEGRATOR_NAMES
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.arms_world import OBSERVER_STATES, ArmsWorld
from mjconsensus.simulation.control_plan import ControlPlan
from mjconsensus.simulation.controller import ConsensusController, ControllerRecords
from mjconsensus.simulation.native import STOP_REASONS, NativeController, NativeUnavailable, active
from mjconsensus.simulation.trajectory import Trajectory
from mjconsensus.theory.robot import state_from_joints, torque_limit_reason
from mjconsensus.theory.schedules import graph_at_step, step_segments
from mjconsensus.theory.schedules import n_steps as schedule_steps

__all__ = [
    "control_callback",
    "ConsensusController",
    "ControllerRecords",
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
    """MuJoCo's warning counts of this run, by name (``BADQACC``, ...)."""
    return {name: int(d.warning[i].number) for i, name in enumerate(WARNING_NAMES)}


# Warnings that mean the numbers no longer mean anything (checked after every step).
_FATAL_WARNINGS = [
    (int(getattr(mujoco.mjtWarning, f"mjWARN_{n}")), n) for n in ("BADQPOS", "BADQVEL", "BADQACC", "BADCTRL", "INERTIA")
]


def in_arm_numbering(text: str, world: ArmsWorld) -> str:
    """MuJoCo's warning ``text`` with its 0-based ``DOF k`` and ``ACTUATOR k`` named by arm, 1..N.

    ``"... CTRL at ACTUATOR 2 ..."`` becomes ``"... CTRL at the motor of arm 3 (MuJoCo's ACTUATOR 2) ..."``;
    an observer's actuators (``observer_1..4``, one per estimated state) are named the same way.
    """
    names = {("ACTUATOR", int(a)): f"the motor of arm {i + 1}" for i, a in enumerate(world.actuator)}
    if world.observer_ctrl is not None:
        names.update(
            {
                ("ACTUATOR", int(first) + k): f"observer state {k + 1} of arm {i + 1}"
                for i, first in enumerate(world.observer_ctrl)
                for k in range(OBSERVER_STATES)
            }
        )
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


def _divergence_reason(
    ctrl: ConsensusController | NativeController, d: mujoco.MjData, torque_limit: float | None
) -> str | None:
    if ctrl.error is not None:
        return f"the controller raised {type(ctrl.error).__name__}: {ctrl.error}"
    bad = [name for i, name in _FATAL_WARNINGS if d.warning[i].number]
    if bad:
        return "MuJoCo warned " + ", ".join(bad)
    if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.act))):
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


def make_controller(
    kind: str, world: ArmsWorld, plan: ControlPlan, records: ControllerRecords | None = None
) -> tuple[ConsensusController | NativeController, str]:
    """``(controller, name)`` for ``kind`` in :data:`CONTROLLERS`.

    ``"auto"`` is the native (compiled) controller if it can be built here, else the Python
    one with a ``RuntimeWarning`` saying why; ``"native"`` raises
    :class:`~mjconsensus.simulation.native.NativeUnavailable` instead of falling back.
    """
    if kind not in CONTROLLERS:
        raise ValueError(f"unknown controller {kind!r}; expected one of {', '.join(CONTROLLERS)}")
    if kind in ("auto", "native"):
        try:
            return NativeController(world, plan, records), "native"
        except NativeUnavailable as e:
            if kind == "native":
                raise
            warnings.warn(
                f"native controller unavailable, using the (much slower) Python one: {e}", RuntimeWarning, stacklevel=3
            )
    return ConsensusController(world, plan, records), "python"


def _reuse_world(world: ArmsWorld, scenario: RobotScenario, dt: float, integrator: str) -> None:
    """Make ``world`` the scenario's: the same number of arms and observers; its simulated arms,
    ``[plant]``, dt and integrator are written in (:meth:`ArmsWorld.configure`) if the world was
    built from parameters, else (a world bound with :meth:`ArmsWorld.from_model`, never rewritten)
    they must be its own already (:meth:`ArmsWorld.differences`)."""
    if world.n_arms != scenario.n_agents:
        raise ValueError(f"world has {world.n_arms} arms, the scenario {scenario.n_agents}")
    if world.has_observers != scenario.observer:
        have = "has" if world.has_observers else "has no"
        raise ValueError(
            f"world {have} observer actuators, the scenario {'runs' if scenario.observer else 'runs no'} observers"
        )
    opt = world.model.opt
    if world.params is not None:
        world.configure(scenario.simulated_arms, dt=dt, integrator=integrator, plant=scenario.plant)
    elif opt.timestep != dt:
        raise ValueError(f"world has timestep {opt.timestep:g} s, expected dt = {dt:g} s")
    elif opt.integrator != INTEGRATORS[integrator]:
        raise ValueError(f"world integrates with {mujoco.mjtIntegrator(opt.integrator).name}, expected {integrator}")
    elif differences := world.differences(scenario.simulated_arms, scenario.plant):
        more = f" (and {len(differences) - 1} more)" if len(differences) > 1 else ""
        raise ValueError(
            f"the world (bound with ArmsWorld.from_model, not rewritten) is not the scenario's: {differences[0]}{more}"
        )
    mujoco.mj_resetData(world.model, world.data)


def _initial_estimates(ctrl: ConsensusController | NativeController, world: ArmsWorld, plan: ControlPlan) -> np.ndarray:
    """``s_i(0)``: the plan's, else each arm's first measured link angle (sample 0) and zeros."""
    if plan.s0 is not None:
        return plan.s0
    s0 = np.zeros((plan.n, 4))
    ctrl.prepare(0, 1)
    s0[:, 0] = ctrl.measure_link_angles(world.data.sensordata[world.link_sensor], 0)
    return s0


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
    keep_samples: bool = True,
) -> tuple[Trajectory, dict[str, int]]:
    """Run a :class:`RobotScenario` in MuJoCo (Example 1, or arms with the effects of docs/robots.md).

    Returns the trajectory sampled at every step (``joints``, ``states`` = the paper's ``x``
    computed from the true joints with the nominal model, ``estimates`` = the observers' ``s``
    if they run, and what the controller recorded at the first stage of each step: ``inputs``
    = ``u``, ``torques`` = the torque applied, ``measured`` = the measured link angle) and
    MuJoCo's warning counts. A diverging run (non-finite state, a MuJoCo
    BADQ*/BADCTRL/INERTIA warning, a torque asked for above ``scenario.torque_limit``) stops at
    once and the trajectory up to the last good sample is returned with ``status="diverged"``;
    Ctrl-C gives ``status="interrupted"``.

    ``controller``: ``"native"`` computes the torque in compiled C installed as MuJoCo's
    native callback and steps in C; ``"python"`` runs :class:`ConsensusController` in a Python
    callback, one ``mj_step`` per Python call; ``"auto"`` (default) is native where it can be
    built, else Python. Both give the same trajectory to rounding. ``world``: an
    :class:`ArmsWorld` to reuse (reset to ``q0``); it must have the scenario's number of arms and
    observers, and the scenario's arms, ``[plant]``, ``dt`` and integrator are written into it
    (:meth:`ArmsWorld.configure`), so a sweep compiles a world once per structure; a world bound
    with :meth:`ArmsWorld.from_model` is not rewritten and must hold them already (else ``ValueError``).
    ``trajectory.extra`` names the controller used (``"controller"``) and holds ``peak_torque``
    (largest |torque| applied, every stage of the steps taken: after saturation, and not the
    step that stopped a run), ``peak_torque_requested`` (the largest the controller asked for,
    that step included), the network's ``messages_sent`` / ``messages_lost`` (messages due at
    the samples of the steps taken) and ``stepping_s`` (the seconds of the stepping loop; the
    rest is set-up and the trajectory).

    ``on_chunk(done, samples)`` is called between chunks of steps (as ``progress`` is, and at
    least once per dwell interval), with the steps done so far and ``samples(a, b)``, which
    returns samples ``a..b-1`` (``b <= done``) as the final trajectory will have them (``extra``
    holds ``world`` and their ``qpos``): a live view takes the new samples when it wants them,
    at no cost when it does not.

    ``keep_samples=False`` (a sweep's case, whose outputs are summary rows): the trajectory is
    assembled at the first and last samples only (``extra["steps"]`` the steps taken), with the
    link angles of every sample in ``extra["link_angles"]`` (``(T, N)``, for the time to agreement).
    """
    duration = scenario.duration if duration is None else duration
    dt = scenario.dt if dt is None else dt
    integrator = scenario.integrator if integrator is None else integrator
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; expected one of {', '.join(INTEGRATORS)}")
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; expected one of {', '.join(CONTROLLERS)}")
    if dt != scenario.dt:
        scenario = replace(scenario, dt=dt)  # re-checks the sample period and delays on the new grid
    n_steps = schedule_steps(duration, dt)
    segments = step_segments(scenario.schedule, n_steps, dt)
    if world is None:
        world = ArmsWorld.for_scenario(scenario, dt=dt, integrator=integrator)
    else:
        _reuse_world(world, scenario, dt, integrator)
    m, d = world.model, world.data
    world.set_joints(scenario.q0)
    plan = ControlPlan.from_scenario(scenario, dt, steps=n_steps)
    records = ControllerRecords(n_steps + 1, scenario.n_agents)
    ctrl, kind = make_controller(controller, world, plan, records)
    fast: NativeController | None = None
    callback: Callable[[mujoco.MjModel, mujoco.MjData], None]
    if isinstance(ctrl, NativeController):
        fast, callback = ctrl, ctrl.callback
    else:
        callback = ctrl
    if world.observer_act is not None:
        d.act[world.observer_act[:, None] + np.arange(4)] = _initial_estimates(ctrl, world, plan)

    qpos = np.empty((n_steps + 1, m.nq))
    qvel = np.empty((n_steps + 1, m.nv))
    act = np.empty((n_steps + 1, m.na))
    gidx = np.empty(n_steps + 1, dtype=int)
    qpos[0], qvel[0], act[0] = d.qpos, d.qvel, d.act
    limit = scenario.torque_limit
    chunk = max(1, _CHUNK_ARM_STEPS // world.n_arms)
    done, status, message = 0, "completed", ""

    def samples(a: int, b: int) -> Trajectory:
        piece = _trajectory(world, scenario, plan, records, slice(a, b), qpos, qvel, act, gidx, dt)
        piece.extra.update(world=world, qpos=qpos[a:b])
        return piece

    with (
        control_callback(callback),
        ctrl_c_flag() as pressed,
        captured_mujoco_warnings() as texts,
    ):
        t_start = time.perf_counter()
        with contextlib.nullcontext() if fast is None else active(fast):
            try:
                for a, b, g in segments:
                    ctrl.graph = g
                    gidx[a:b] = g
                    k = a
                    while k < b:
                        n = min(chunk, b - k)
                        ctrl.prepare(k, k + n)
                        if fast is not None:
                            out = slice(k + 1, k + 1 + n)
                            got, code = fast.run(m, d, k, n, qpos[out], qvel[out], act[out], limit)
                            k = done = k + got
                            if pressed():
                                raise KeyboardInterrupt
                            if code:
                                reason = _divergence_reason(ctrl, d, limit) or STOP_REASONS[code]
                                raise Divergence(f"diverged at t = {d.time:.6g} s: {_with_texts(reason, texts, world)}")
                            if on_chunk is not None:
                                on_chunk(done, samples)
                            continue
                        for kk in range(k, k + n):
                            before = ctrl.tally()
                            ctrl.begin_step(kk)
                            mujoco.mj_step(m, d)
                            if ctrl.interrupted or pressed():
                                ctrl.restore(before)
                                raise KeyboardInterrupt
                            why = _divergence_reason(ctrl, d, limit)
                            if why is not None:  # the step is not kept; the torque it asked for is reported
                                ctrl.restore(replace(before, peak_requested=ctrl.max_abs_torque))
                                raise Divergence(f"diverged at t = {d.time:.6g} s: {_with_texts(why, texts, world)}")
                            qpos[kk + 1], qvel[kk + 1], act[kk + 1] = d.qpos, d.qvel, d.act
                            done = kk + 1
                        k += n
                        if on_chunk is not None:
                            on_chunk(done, samples)
                    if progress is not None:
                        progress(done, n_steps)
            except Divergence as e:
                status, message = "diverged", str(e)
            except KeyboardInterrupt:
                status, message = "interrupted", f"interrupted at t = {done * dt:.6g} s"
            stepping_s = time.perf_counter() - t_start
            gidx[done] = graph_at_step(scenario.schedule, done, dt)  # the step that would come next
            if records.recorded <= done:  # what the controller would apply from the last sample on
                _evaluate_last_sample(ctrl, world, done, gidx[done], qpos[done], qvel[done], act[done], dt)
    for text in texts:  # warnings that did not stop the run (e.g. a full contact buffer)
        text = in_arm_numbering(text, world)
        if text not in message:
            warnings.warn(f"MuJoCo: {text}", RuntimeWarning, stacklevel=2)
    n = done + 1
    rows: slice | np.ndarray = slice(0, n) if keep_samples else np.unique([0, n - 1])
    try:
        traj = _trajectory(world, scenario, plan, records, rows, qpos, qvel, act, gidx, dt)
    except MemoryError as e:  # the stepping is done: keep what the summary needs, the first and last samples
        rows = ends = np.unique([0, n - 1])
        traj = _trajectory(world, scenario, plan, records, ends, qpos, qvel, act, gidx, dt)
        traj.extra["steps"] = n - 1
        traj.extra["out_of_memory"] = (
            f"out of memory assembling the results of {n - 1:,} steps ({' '.join(str(e).split()) or 'MemoryError'}); "
            "the summary has the final state only (no time to agreement), the other outputs need every sample"
        )
    if not keep_samples:
        traj.extra.update(steps=n - 1, link_angles=np.asfortranarray(qpos[:n, world.link_qpos]))
    if status != "completed":
        traj = traj.truncated(len(traj.times), status=status, message=message)
    tally = ctrl.tally()
    traj.extra.update(
        world=world,
        qpos=qpos[rows],
        controller=kind,
        stepping_s=stepping_s,
        peak_torque=tally.peak_applied,
        peak_torque_requested=tally.peak_requested,
        messages_sent=tally.messages_sent,
        messages_lost=tally.messages_lost,
    )
    return traj, warning_counts(d)


def _evaluate_last_sample(ctrl, world: ArmsWorld, k: int, graph: int, qpos, qvel, act, dt: float) -> None:
    """One forward pass at the last recorded state, so the controller records its row ``k``.

    No step applies what it computes, so it counts for nothing: the peaks and the message counts
    are set back to what the steps taken made them."""
    m, d = world.model, world.data
    d.qpos[:], d.qvel[:], d.act[:] = qpos, qvel, act
    d.time = k * dt
    ctrl.graph = graph
    ctrl.prepare(k, k + 1)
    before = ctrl.tally()
    ctrl.begin_step(k)
    with np.errstate(all="ignore"):
        mujoco.mj_forward(m, d)
    ctrl.restore(before)


def _trajectory(world, scenario, plan, records, rows, qpos, qvel, act, gidx, dt) -> Trajectory:
    """The samples ``rows`` (a slice, or sample indices): true joints and states, the estimates, and
    what the controller recorded."""
    qpos, qvel, act, gidx = qpos[rows], qvel[rows], act[rows], gidx[rows]
    cols = (qpos[:, world.link_qpos], qvel[:, world.link_dof], qpos[:, world.rotor_qpos], qvel[:, world.rotor_dof])
    x = state_from_joints(*cols, plan.nominal)
    est = act[:, world.observer_act[:, None] + np.arange(4)] if plan.observer else None
    measured = None if scenario.sensing.ideal else records.measured[rows].copy()
    return Trajectory(
        np.arange(len(records.u))[rows] * dt,
        x,
        records.u[rows].copy(),
        gidx,
        estimates=est,
        joints=np.stack(cols, axis=-1),
        torques=records.torque[rows].copy(),
        measured=measured,
    )
