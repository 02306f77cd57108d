"""A MuJoCo run stepped one controller sample at a time, each sample's action supplied from outside.

For environments (dm_env, Gymnasium, PettingZoo) and any loop that decides the action itself::

    sess = SampleSession(scenario, level="protocol")   # [controller] rate_hz > 0
    obs = sess.reset()
    while not sess.done:
        inbox = sess.transmit(obs.x)                    # optional: this sample's messages, (N, M)
        out = sess.step(u)                              # (N,) action; steps to the next sample
        obs = sess.observation

Every effect of the scenario applies as in :func:`~mjconsensus.simulation.mujoco_engine.simulate_mujoco`
with a user ``mc.Controller`` (the same :class:`~mjconsensus.simulation.stepper.SampledStepper`,
the same draws): ``[sensing]`` in the observation, ``[network]`` in the inbox, the linearising
torque (protocol level), actuation delay, zero-order hold and saturation in the step.

The compiled control callback is installed at the first :meth:`step` and left installed after
it (installing it at every sample would cost more than the sample's Python); the session's
controller is active only during :meth:`step`, and the callback does nothing while none is, so
MuJoCo steps of other models are left alone. Anything that installs a callback the project's
way (``control_callback``: ``mc.run``, another stepper) removes it first; :meth:`reset`,
:meth:`close`, leaving a ``with`` block and the interpreter's exit remove it too. Several
sessions can live in one process and be stepped in turn (not from threads at once).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.controller import run_info
from mjconsensus.simulation.interface import LEVELS, Inbox, Observation, RunInfo, checked_action, checked_messages
from mjconsensus.simulation.mujoco_engine import prepare_run
from mjconsensus.simulation.stepper import Outcome, SampledStepper, keep_callback, release_callback
from mjconsensus.simulation.trajectory import Trajectory
from mjconsensus.theory.schedules import step_segments

__all__ = ["SampleSession"]


class SampleSession:
    """One run of ``scenario`` (``[controller] rate_hz > 0``), one controller sample per :meth:`step`.

    ``level``: ``"protocol"`` (actions are ``u``) or ``"torque"`` (actions are torques [N m]).
    ``duration``, ``dt``, ``integrator``: overrides of the scenario's. ``world``: an
    :class:`~mjconsensus.simulation.arms_world.ArmsWorld` to reuse (as ``simulate_mujoco`` does).
    Attributes: ``info`` (:class:`~mjconsensus.simulation.interface.RunInfo`), ``n_samples``,
    ``sample`` (the next sample to act on), ``done``, ``status`` (``"running"``, ``"completed"``,
    ``"diverged"``) and ``message`` (why it diverged).
    """

    def __init__(
        self,
        scenario: RobotScenario,
        *,
        level: str = "protocol",
        duration: float | None = None,
        dt: float | None = None,
        integrator: str | None = None,
        world: ArmsWorld | None = None,
    ):
        if level not in LEVELS:
            raise ValueError(f"level must be one of {', '.join(map(repr, LEVELS))}, got {level!r}")
        dt = scenario.dt if dt is None else dt
        if scenario.controller.continuous:
            raise ValueError(
                "a session steps one controller sample at a time: [controller] rate_hz must be > 0 "
                "(with rate_hz = 0 the controller acts at every integrator stage)"
            )
        self.level = level
        self._duration, self._dt, self._integrator = duration, dt, integrator
        self._scenario, self._world = scenario, world
        self.reset()

    def reset(self) -> Observation:
        """Back to ``q0`` (and the initial estimates), sample 0, fresh draws; the first observation."""
        release_callback()
        run = prepare_run(
            self._scenario,
            duration=self._duration,
            dt=self._dt,
            integrator=self._integrator,
            world=self._world,
            external=self.level,
        )
        self.scenario, self.world, self.plan, self.records, self.rows, stepper, self.n_steps = run
        self._world = self.world  # the next reset reuses it
        assert isinstance(stepper, SampledStepper)
        self.stepper = stepper
        self.info: RunInfo = run_info(self.plan)
        self.n_samples = -(-self.n_steps // self.plan.period)
        self._graphs = np.empty(self.n_steps + 1, dtype=int)
        for a, b, g in step_segments(self.scenario.schedule, self.n_steps, self.plan.dt):
            self._graphs[a:b] = g
        self._graphs[self.n_steps] = self._graphs[self.n_steps - 1]
        self.steps_done, self.status, self.message = 0, "running", ""
        self._sent = False
        self._n, self._period = self.plan.n, self.plan.period
        self._observe()
        return self.observation

    def close(self) -> None:
        """Remove the MuJoCo control callback :meth:`step` left installed (the session stays usable)."""
        release_callback()

    def __enter__(self) -> SampleSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def sample(self) -> int:
        return self.steps_done // self.plan.period

    @property
    def done(self) -> bool:
        return self.status != "running"

    @property
    def t(self) -> float:
        return self.steps_done * self.plan.dt

    def _observe(self) -> None:
        k = self.steps_done
        self.stepper.fast.prepare_sample(k, self.n_steps)
        self.observation: Observation = self.stepper.observe(k, int(self._graphs[k]))

    def transmit(self, messages: np.ndarray) -> Inbox:
        """This sample's ``(N, M)`` messages (a NaN row: that arm sends nothing) over ``[network]``;
        returns the inbox the arms then hold (the network's arrays, updated in place)."""
        self._running()
        if self._sent:
            raise RuntimeError("transmit() was already called at this sample")
        m = checked_messages("transmit(messages): messages", messages, self._n, self.t)
        self._sent = True
        return self.stepper.transmit(self.observation, m)

    def inbox(self) -> Inbox:
        """The messages the arms hold now."""
        return self.stepper.network.inbox()

    def step(self, action: np.ndarray) -> Outcome:
        """Apply ``action`` (``(N,)``: ``u``, or torques at torque level) from this sample, step to
        the next one (or the end); :attr:`observation` is then the next sample's."""
        if self.status != "running":
            self._running()
        k, period, stepper = self.steps_done, self._period, self.stepper
        fast = stepper.fast
        fast.action[:] = checked_action("step(action): action", action, self._n, k * self.plan.dt)
        stop = min(self.n_steps, k - k % period + period)
        keep_callback(fast.callback)
        fast.activate()
        try:
            out = stepper.steps(k, stop - k)
        finally:
            fast.deactivate()
        self.steps_done, self._sent = out.done, False
        if out.reason is not None:
            self.status, self.message = "diverged", f"diverged at t = {self.world.data.time:.6g} s: {out.reason}"
        elif self.steps_done >= self.n_steps:
            self.status = "completed"
        if not self.done:
            self._observe()
        return out

    def _running(self) -> None:
        if self.done:
            raise RuntimeError(f"the session has ended ({self.status}); call reset()")

    def trajectory(self) -> Trajectory:
        """The samples so far (steps ``0 .. steps_done``), as ``simulate_mujoco`` returns them."""
        from mjconsensus.simulation.mujoco_engine import _trajectory
        from mjconsensus.simulation.result import MujocoResult

        n, r = self.steps_done + 1, self.rows
        traj = _trajectory(
            self.world,
            self.scenario,
            self.plan,
            self.records,
            slice(0, n),
            r.qpos,
            r.qvel,
            r.act,
            self._graphs,
            self.plan.dt,
        )
        if self.status == "diverged":
            traj = traj.truncated(n, status="diverged", message=self.message)
        t = self.stepper.tally()
        report = MujocoResult(
            self.world,
            r.qpos[:n],
            self.stepper.name,
            peak_torque=t.peak_applied,
            peak_torque_requested=t.peak_requested,
            messages_sent=t.messages_sent,
            messages_lost=t.messages_lost,
            steps=n - 1,
        )
        return replace(traj, mujoco=report)
