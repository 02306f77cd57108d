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

The steps are taken by a :class:`~mjconsensus.simulation.stepper.Stepper`: the compiled
controller (:class:`~mjconsensus.simulation.native.NativeController`, a C loop that steps many
steps, checks for divergence and records ``qpos``/``qvel``/``act`` after every step), the
readable numpy one in a Python callback
(:class:`~mjconsensus.simulation.controller.ConsensusController`), or a user's
``mc.Controller`` once per sample with C stepping in between (see
``simulate_mujoco(controller=...)``). Each records, at the first stage of every step, the
torque it applies, ``u`` and the measured link angle. :func:`simulate_mujoco` is the loop over
the schedule's segments and chunks of steps: build, step, handle the outcome, report, assemble.
"""

from __future__ import annotations

import re
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from typing import NamedTuple

import mujoco
import numpy as np

from mjconsensus._util.signals import ctrl_c_flag
from mjconsensus.scenarios.types import INTEGRATORS as INTEGRATOR_NAMES
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.arms_world import OBSERVER_STATES, ArmsWorld
from mjconsensus.simulation.control_plan import ControlPlan
from mjconsensus.simulation.controller import ConsensusController, ControllerRecords
from mjconsensus.simulation.interface import Controller
from mjconsensus.simulation.request import CONTROLLERS, check_mujoco_options
from mjconsensus.simulation.result import MujocoResult
from mjconsensus.simulation.stepper import Rows, SampledStepper, Stepper, control_callback, make_stepper
from mjconsensus.simulation.trajectory import Trajectory
from mjconsensus.theory.robot import state_from_joints
from mjconsensus.theory.schedules import graph_at_step, step_segments
from mjconsensus.theory.schedules import n_steps as schedule_steps

__all__ = [
    "control_callback",
    "ConsensusController",
    "ControllerRecords",
    "simulate_mujoco",
    "CONTROLLERS",
    "warning_counts",
    "INTEGRATORS",
    "Divergence",
    "prepare_run",
    "RunSetup",
]

INTEGRATORS = {name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}") for name in INTEGRATOR_NAMES}
WARNING_NAMES = [mujoco.mjtWarning(i).name.removeprefix("mjWARN_") for i in range(mujoco.mjtWarning.mjNWARNING)]


class Divergence(RuntimeError):
    """The run left the range where its result means anything."""


@contextmanager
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
        world.configure(
            scenario.simulated_arms, dt=dt, integrator=integrator, plant=scenario.plant, models=scenario.model_files
        )
    elif opt.timestep != dt:
        raise ValueError(f"world has timestep {opt.timestep:g} s, expected dt = {dt:g} s")
    elif opt.integrator != INTEGRATORS[integrator]:
        raise ValueError(f"world integrates with {mujoco.mjtIntegrator(opt.integrator).name}, expected {integrator}")
    elif differences := world.differences(scenario.simulated_arms, scenario.plant, scenario.model_files):
        more = f" (and {len(differences) - 1} more)" if len(differences) > 1 else ""
        raise ValueError(
            f"the world (bound with ArmsWorld.from_model, not rewritten) is not the scenario's: {differences[0]}{more}"
        )
    mujoco.mj_resetData(world.model, world.data)


# Steps per call into the native loop: about N * steps <= this, so Ctrl-C (seen between
# calls) answers within ~50 ms however long a dwell interval is.
_CHUNK_ARM_STEPS = 20_000


def simulate_mujoco(
    scenario: RobotScenario,
    *,
    duration: float | None = None,
    dt: float | None = None,
    integrator: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    controller: str | Controller = "auto",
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
    BADQ*/BADCTRL/INERTIA warning, a torque asked for above ``scenario.torque_limit``, a user
    controller that raised or returned a bad action) stops at once and the trajectory up to the
    last good sample is returned with ``status="diverged"``; Ctrl-C gives ``status="interrupted"``.

    ``controller``: ``"native"`` computes the torque in compiled C installed as MuJoCo's
    native callback and steps in C; ``"python"`` runs :class:`ConsensusController` in a Python
    callback, one ``mj_step`` per Python call; ``"auto"`` (default) is native where it can be
    built, else Python. Both give the same trajectory to rounding. An
    :class:`~mjconsensus.simulation.interface.Controller` (``mc.Controller``) is called at each
    controller sample, MuJoCo stepping in C between samples with its action held (at every
    integrator stage when ``rate_hz = 0``). ``world``: an
    :class:`ArmsWorld` to reuse (reset to ``q0``); it must have the scenario's number of arms and
    observers, and the scenario's arms, ``[plant]``, ``dt`` and integrator are written into it
    (:meth:`ArmsWorld.configure`), so a sweep compiles a world once per structure; a world bound
    with :meth:`ArmsWorld.from_model` is not rewritten and must hold them already (else ``ValueError``).
    A scenario with ``[controller] python = "file.py:Class"`` runs that class (built with
    ``params``) when ``controller`` is ``"auto"``.
    ``trajectory.mujoco`` (:class:`~mjconsensus.simulation.result.MujocoResult`) holds the world,
    ``qpos``, the controller used, the peaks, the message counts, the stepping time and the warnings.

    ``on_chunk(done, samples)`` is called between chunks of steps (as ``progress`` is, and at
    least once per dwell interval), with the steps done so far and ``samples(a, b)``, which
    returns samples ``a..b-1`` (``b <= done``) as the final trajectory will have them (its
    ``mujoco`` holds ``world`` and their ``qpos``): a live view takes the new samples when it
    wants them, at no cost when it does not.

    ``keep_samples=False`` (a sweep's case, whose outputs are summary rows): the trajectory is
    assembled at the first and last samples only (``mujoco.steps`` the steps taken), with the
    link angles of every sample in ``mujoco.link_angles`` (``(T, N)``, for the time to agreement).
    """
    run = prepare_run(scenario, controller, duration=duration, dt=dt, integrator=integrator, world=world)
    scenario, world, plan, records, rows, stepper, n_steps = run
    d, dt = world.data, plan.dt
    gidx = np.empty(n_steps + 1, dtype=int)
    chunk = max(1, _CHUNK_ARM_STEPS // world.n_arms)
    done, status, message = 0, "completed", ""

    def samples(a: int, b: int) -> Trajectory:
        piece = _trajectory(world, scenario, plan, records, slice(a, b), rows.qpos, rows.qvel, rows.act, gidx, dt)
        return replace(piece, mujoco=MujocoResult(world, rows.qpos[a:b], stepper.name))

    with stepper.installed(), ctrl_c_flag() as pressed, captured_mujoco_warnings() as texts:
        t_start = time.perf_counter()
        try:
            for a, b, g in step_segments(scenario.schedule, n_steps, dt):
                gidx[a:b] = g
                while done < b:
                    out = stepper.advance(done, min(chunk, b - done), g)
                    done = out.done
                    if out.interrupted or pressed():
                        raise KeyboardInterrupt
                    if out.reason is not None:
                        reason = _with_texts(out.reason, texts, world)
                        raise Divergence(f"diverged at t = {d.time:.6g} s: {reason}")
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
            stepper.evaluate_last(done, int(gidx[done]))
    for text in texts:  # warnings that did not stop the run (e.g. a full contact buffer)
        text = in_arm_numbering(text, world)
        if text not in message:
            warnings.warn(f"MuJoCo: {text}", RuntimeWarning, stacklevel=2)
    traj, kept, oom = _assembled(world, scenario, plan, records, rows, gidx, done, dt, keep_samples)
    if status != "completed":
        traj = traj.truncated(len(traj.times), status=status, message=message)
    tally, counts = stepper.tally(), warning_counts(d)
    report = MujocoResult(
        world=world,
        qpos=rows.qpos[kept],
        controller=stepper.name,
        stepping_s=stepping_s,
        peak_torque=tally.peak_applied,
        peak_torque_requested=tally.peak_requested,
        messages_sent=tally.messages_sent,
        messages_lost=tally.messages_lost,
        warnings=counts,
        steps=done,
        out_of_memory=oom,
        link_angles=None if keep_samples else np.asfortranarray(rows.qpos[: done + 1, world.link_qpos]),
    )
    return replace(traj, mujoco=report), counts


class RunSetup(NamedTuple):
    """A run ready to step: what :func:`prepare_run` builds."""

    scenario: RobotScenario
    world: ArmsWorld
    plan: ControlPlan
    records: ControllerRecords
    rows: Rows
    stepper: Stepper
    n_steps: int


def prepare_run(
    scenario: RobotScenario,
    controller: str | Controller = "auto",
    *,
    duration: float | None = None,
    dt: float | None = None,
    integrator: str | None = None,
    world: ArmsWorld | None = None,
    external: str | None = None,
) -> RunSetup:
    """The world at ``q0`` (built, or ``world`` reused), the plan, the records and the stepper of a run
    (as :func:`simulate_mujoco` takes them); ``external``: a level, for a stepper whose actions come
    from outside (:class:`~mjconsensus.simulation.session.SampleSession`) instead of ``controller``."""
    duration = scenario.duration if duration is None else duration
    dt = scenario.dt if dt is None else dt
    integrator = scenario.integrator if integrator is None else integrator
    check_mujoco_options(scenario, controller=controller, integrator=integrator)  # as mc.run's request does
    if dt != scenario.dt:
        scenario = replace(scenario, dt=dt)  # re-checks the sample period and delays on the new grid
    if external is None:
        controller = _scenario_controller(scenario, controller)
    n_steps = schedule_steps(duration, dt)
    if world is None:
        world = ArmsWorld.for_scenario(scenario, dt=dt, integrator=integrator)
    else:
        _reuse_world(world, scenario, dt, integrator)
    d = world.data
    world.set_joints(scenario.q0)
    plan = ControlPlan.from_scenario(scenario, dt, steps=n_steps)
    records = ControllerRecords(n_steps + 1, scenario.n_agents)
    rows = Rows.empty(world.model, n_steps)
    if external is not None:
        stepper: Stepper = SampledStepper(world, plan, rows, scenario.torque_limit, records, None, external)
    else:
        stepper = make_stepper(controller, world, plan, rows, scenario.torque_limit, records)
    if world.observer_act is not None:
        d.act[world.observer_act[:, None] + np.arange(4)] = stepper.initial_estimates()
    rows.keep(0, d)
    return RunSetup(scenario, world, plan, records, rows, stepper, n_steps)


def _assembled(world, scenario, plan, records, rows: Rows, gidx, done: int, dt: float, keep_samples: bool = True):
    """``(trajectory, rows kept, out-of-memory reason)``: every sample ``0..done`` (with
    ``keep_samples``), or the first and last only, which the summary needs: without
    ``keep_samples``, or if every sample does not fit in memory (the stepping is done)."""
    kept: slice | np.ndarray = slice(0, done + 1) if keep_samples else np.unique([0, done])
    try:
        return _trajectory(world, scenario, plan, records, kept, rows.qpos, rows.qvel, rows.act, gidx, dt), kept, None
    except MemoryError as e:
        kept = np.unique([0, done])
        traj = _trajectory(world, scenario, plan, records, kept, rows.qpos, rows.qvel, rows.act, gidx, dt)
        oom = (
            f"out of memory assembling the results of {done:,} steps ({' '.join(str(e).split()) or 'MemoryError'}); "
            "the summary has the final state only (no time to agreement), the other outputs need every sample"
        )
        return traj, kept, oom


def _scenario_controller(scenario: RobotScenario, controller: str | Controller) -> str | Controller:
    """The controller to run: the scenario's own (``[controller] python``, built here: a sweep's
    worker imports the file itself) unless one is given."""
    spec = scenario.controller.python
    if not spec or not isinstance(controller, str):  # "auto" here: check_mujoco_options refused any other name
        return controller
    from mjconsensus.scenarios.user_code import make_controller

    return make_controller(spec, scenario.controller.params)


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
