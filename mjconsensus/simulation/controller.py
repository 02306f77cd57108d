"""The readable controller: the body of MuJoCo's control callback, in numpy.

:class:`ConsensusController` runs the stages of :mod:`mjconsensus.simulation.stages` (measure,
transmit, actuate) around a protocol, an :class:`~mjconsensus.simulation.interface.Controller`:
the built-in one (:class:`~mjconsensus.simulation.controllers.Consensus`, the Python twin of
:class:`~mjconsensus.simulation.native.NativeController`) or a user's. It is called at every
integrator stage, so it is the one path for ``rate_hz = 0`` (a user controller is then called
at every stage: many Python calls per step); with ``rate_hz > 0`` a user controller runs once
per sample with the stepping in C (:class:`~mjconsensus.simulation.stepper.SampledStepper`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.control_plan import ControlPlan, Draws, Tally, first_sample, quantise
from mjconsensus.simulation.interface import (
    Controller,
    RunInfo,
    check_controller,
    checked_action,
    checked_messages,
    start_controller,
)
from mjconsensus.simulation.stages import Actuation, Network, actuate_saturate, linearised_input, measure
from mjconsensus.theory.protocols import observer_derivative, state_feedback
from mjconsensus.theory.robot import Values, linearising_torque, state_from_joints

__all__ = ["ConsensusController", "ControllerRecords", "run_info"]


def run_info(plan: ControlPlan) -> RunInfo:
    """What a controller is told of the run before its first sample."""
    return RunInfo(
        n=plan.n,
        dt=plan.dt,
        sample_period=0.0 if plan.continuous else plan.period * plan.dt,
        K1=plan.K1,
        K2=plan.K2,
        K3=plan.K3,
        arms=plan.nominal,
        laplacians=plan.laplacians,
        observer=plan.observer,
    )


class ControllerRecords:
    """What a controller records at the first stage of each step ``k``, row ``k`` (``(rows, N)``).

    ``torque``: the torque applied (after saturation), ``u``: the protocol input it realises,
    ``measured``: the link angle as the controller measured it (noise, quantisation, held between
    samples). ``recorded``: rows written so far (steps ``0 .. recorded - 1``).
    """

    def __init__(self, rows: int, n: int):
        self.torque = np.full((rows, n), np.nan)
        self.u = np.full((rows, n), np.nan)
        self.measured = np.full((rows, n), np.nan)
        self.recorded = 0


class ConsensusController:
    """The callback body, readable: measure, transmit, the protocol, actuate (the linearising torque).

    Built from a :class:`~mjconsensus.simulation.control_plan.ControlPlan` and a ``protocol``
    (an :class:`~mjconsensus.simulation.interface.Controller`; default the built-in
    :class:`~mjconsensus.simulation.controllers.Consensus`). The stepping loop sets ``graph`` (an
    index into the plan's Laplacians) between steps and calls :meth:`begin_step` before each
    step, :meth:`prepare` before a run of steps (it fetches their random draws).
    ``max_abs_torque`` is the largest torque asked for since construction, ``peak_applied`` the
    largest applied (after the motor's saturation); :meth:`tally` and :meth:`restore` read and
    reset them with the message counts.
    """

    def __init__(
        self,
        world: ArmsWorld,
        plan: ControlPlan,
        records: ControllerRecords | None = None,
        protocol: Controller | None = None,
    ):
        if plan.observer and not world.has_observers:
            raise ValueError("the plan runs observers, the world has no observer actuators")
        self.user = protocol is not None  # a user's action is checked to be finite
        if protocol is None:
            from mjconsensus.simulation.controllers import Consensus

            protocol = Consensus()
        self.protocol = check_controller(protocol)
        self.torque_level = protocol.level == "torque"
        self._who_act, self._who_message = (f"controller {type(protocol).__name__}.{f}" for f in ("act", "message"))
        self.world, self.plan = world, plan
        self.K1, self.K2 = plan.K1, plan.K2
        n = plan.n
        # Sparse for many arms, so a step costs O(edges), not O(N^2); dense is quicker for a few.
        if n > 64:
            from scipy import sparse  # here, not at the top: a run with the compiled controller does not import scipy

            self.laplacians = [sparse.csr_matrix(L) for L in plan.laplacians]
        else:
            self.laplacians = list(plan.laplacians)
        self.adjacency = plan.adjacency
        self.records = records
        self.draws = Draws(plan)
        self.network = Network(plan)
        self.actuation = Actuation(plan)
        self.graph = 0
        self.step = 0
        self.stage = 0
        self.max_abs_torque = 0.0
        self.peak_applied = 0.0
        self.error: BaseException | None = None
        self.interrupted = False
        self.y = np.zeros(n)
        self._noise: np.ndarray | None = None
        self._lost: np.ndarray | None = None
        self._draw_base = 0
        if plan.K3 is not None:
            assert world.observer_act is not None and world.observer_ctrl is not None  # checked above
            self._act = world.observer_act[:, None] + np.arange(4)
            self._obs_ctrl = world.observer_ctrl[:, None] + np.arange(4)
            self._A, self._B, self._C = plan.chain
            self._K3 = plan.K3
        start_controller(protocol, run_info(plan))

    @property
    def messages_sent(self) -> int:
        return self.network.messages_sent

    @property
    def messages_lost(self) -> int:
        return self.network.messages_lost

    @property
    def tau_applied(self) -> np.ndarray:
        return self.actuation.tau

    @property
    def u_applied(self) -> np.ndarray:
        return self.actuation.u

    # --- driven by the stepping loop --------------------------------------------------------
    def prepare(self, first_step: int, stop_step: int) -> None:
        """Fetch the draws of the samples taken on steps ``first_step .. stop_step - 1``."""
        a, b = first_sample(first_step, self.plan.period), first_sample(stop_step, self.plan.period)
        self._noise, self._lost = self.draws.take(a, b)
        self._draw_base = a

    def begin_step(self, k: int) -> None:
        """Step ``k`` is next: its first forward pass is its first integrator stage."""
        self.step, self.stage = k, 0

    def tally(self) -> Tally:
        """The peaks and message counts so far."""
        n = self.network
        return Tally(self.peak_applied, self.max_abs_torque, n.messages_sent, n.messages_lost)

    def restore(self, t: Tally) -> None:
        """Set the peaks and message counts back to ``t`` (a step or a pass the run does not keep)."""
        self.peak_applied, self.max_abs_torque = t.peak_applied, t.peak_requested
        self.network.messages_sent, self.network.messages_lost = t.messages_sent, t.messages_lost

    def measure_link_angles(self, true_angles: np.ndarray, sample: int) -> np.ndarray:
        """What the encoders read at ``sample``: the angles plus noise, quantised."""
        y = np.array(true_angles, dtype=float)
        if self._noise is not None:
            y = y + self.plan.noise_std * self._noise[sample - self._draw_base][:, 0]
        return quantise(y, self.plan.angle_step)

    # --- the protocol ------------------------------------------------------------------------
    def torque(self, q1: Values, dq1: Values, q2: Values, dq2: Values) -> np.ndarray:
        """The ideal torque for exactly measured joints and an ideal network (``(N,)`` arrays)."""
        p = self.plan.nominal
        x = state_from_joints(q1, dq1, q2, dq2, p)
        u = state_feedback(x, self.laplacians[self.graph], self.K1, self.K2)
        return linearising_torque(q1, dq1, q2, dq2, u, p)

    def _evaluate(self, m, d, sample: int, first: bool) -> None:
        plan, w, proto = self.plan, self.world, self.protocol
        noise = None if self._noise is None else self._noise[sample - self._draw_base]
        if plan.observer:
            if not first:  # RK4's later stages do not compute sensors: read the encoder at this stage
                mujoco.mj_sensorPos(m, d)
            true, est = [d.sensordata[w.link_sensor]], d.act[self._act]
        else:
            true, est = [d.qpos[w.link_qpos], d.qvel[w.link_dof], d.qpos[w.rotor_qpos], d.qvel[w.rotor_dof]], None
        obs, joints = measure(plan, true, est, noise, float(d.time), sample, self.adjacency[self.graph])
        if plan.ideal_network:
            self.network.transmit_ideal(checked_messages(self._who_message, proto.message(obs), plan.n, obs.t))
        elif first:
            lost = None if self._lost is None else self._lost[sample - self._draw_base]
            messages = checked_messages(self._who_message, proto.message(obs), plan.n, obs.t)
            self.network.transmit_delay(sample, self.graph, messages, lost)
        action = checked_action(self._who_act, proto.act(obs, self.network.inbox()), plan.n, obs.t, finite=self.user)
        if self.torque_level:
            tau, u = action, linearised_input(joints[0], joints[1], joints[2], joints[3], action, plan.nominal)
        else:
            tau, u = linearising_torque(joints[0], joints[1], joints[2], joints[3], action, plan.nominal), action
        peak = float(np.max(np.abs(tau)))
        if not peak <= self.max_abs_torque:  # also catches NaN
            self.max_abs_torque = peak
        self.y = obs.q_link
        self.actuation.actuate_delay(sample, tau, u)
        self.actuation.actuate_hold(sample)

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        plan, w = self.plan, self.world
        first = self.stage == 0
        self.stage += 1
        try:
            if plan.continuous or (first and self.step % plan.period == 0):
                self._evaluate(m, d, self.step // plan.period, first)
            tau = self.tau_applied
            if plan.observer:
                ds = observer_derivative(d.act[self._act], self.u_applied, self.y, self._K3, self._A, self._B, self._C)
                d.ctrl[self._obs_ctrl] = ds
        except KeyboardInterrupt:  # Ctrl-C landed in here: the stepping loop re-raises it after this step
            self.interrupted = True
            return
        except BaseException as e:  # the run stops after this step (which it does not keep)
            self.error = e
            tau = self.tau_applied  # held: no MuJoCo warning about a torque nobody asked for
        d.ctrl[w.actuator] = tau
        applied = actuate_saturate(tau, plan.saturation)  # what MuJoCo's ctrlrange lets through
        peak = float(np.max(np.abs(applied)))
        if not peak <= self.peak_applied:
            self.peak_applied = peak
        r = self.records
        if first and r is not None and self.step < len(r.torque):
            r.torque[self.step], r.u[self.step], r.measured[self.step] = applied, self.u_applied, self.y
            r.recorded = self.step + 1
