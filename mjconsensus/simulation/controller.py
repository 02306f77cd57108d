"""The readable consensus controller: the body of MuJoCo's control callback, in numpy.

:class:`ConsensusController` measures, estimates, exchanges messages, computes the protocol
``u`` and the linearising torque for all arms at once, as
:mod:`mjconsensus.simulation.control_plan` describes; its compiled twin is
:class:`~mjconsensus.simulation.native.NativeController`. The stepping loop of
:func:`~mjconsensus.simulation.mujoco_engine.simulate_mujoco` drives either.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.control_plan import ControlPlan, Draws, Tally, first_sample, quantise
from mjconsensus.theory.protocols import observer_derivative, state_feedback
from mjconsensus.theory.robot import Values, joints_from_state, linearising_torque, state_from_joints

__all__ = ["ConsensusController", "ControllerRecords"]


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
    """The callback body, readable: measure, estimate, exchange, protocol ``u``, linearising torque.

    Built from a :class:`~mjconsensus.simulation.control_plan.ControlPlan`. The stepping loop
    sets ``graph`` (an index into the plan's Laplacians) between steps and calls
    :meth:`begin_step` before each step, :meth:`prepare` before a run of steps (it fetches
    their random draws). ``max_abs_torque`` is the largest torque asked for since construction,
    ``peak_applied`` the largest applied (after the motor's saturation); :meth:`tally` and
    :meth:`restore` read and reset them with the message counts.
    """

    def __init__(self, world: ArmsWorld, plan: ControlPlan, records: ControllerRecords | None = None):
        if plan.observer and not world.has_observers:
            raise ValueError("the plan runs observers, the world has no observer actuators")
        self.world, self.plan = world, plan
        self.K1, self.K2 = plan.K1, plan.K2
        n = plan.n
        # Sparse for many arms, so a step costs O(edges), not O(N^2); dense is quicker for a few.
        if n > 64:
            from scipy import sparse  # here, not at the top: a run with the compiled controller does not import scipy

            self.laplacians = [sparse.csr_matrix(L) for L in plan.laplacians]
        else:
            self.laplacians = list(plan.laplacians)
        self.records = records
        self.draws = Draws(plan)
        self.graph = 0
        self.step = 0
        self.stage = 0
        self.max_abs_torque = 0.0
        self.peak_applied = 0.0
        self.error: BaseException | None = None
        self.interrupted = False
        self.tau_applied = np.zeros(n)
        self.u_applied = np.zeros(n)
        self.y = np.zeros(n)
        self._noise: np.ndarray | None = None
        self._lost: np.ndarray | None = None
        self._draw_base = 0
        d_net, d_act = plan.network_delay, plan.actuation_delay
        self._sent = np.full((d_net + 1, n), np.nan)  # K2 x_j sent at each sample, a ring
        self._sent_graph = np.zeros(d_net + 1, dtype=int)  # the graph whose edges carried them
        self._last = np.full(plan.n_edges, np.nan)  # last message received on each edge; NaN: none yet
        self._fifo = np.zeros((d_act + 1, 2, n))  # (torque, u) computed at each sample, a ring
        self.messages_sent = 0
        self.messages_lost = 0
        if plan.K3 is not None:
            assert world.observer_act is not None and world.observer_ctrl is not None  # checked above
            self._act = world.observer_act[:, None] + np.arange(4)
            self._obs_ctrl = world.observer_ctrl[:, None] + np.arange(4)
            self._A, self._B, self._C = plan.chain
            self._K3 = plan.K3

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
        return Tally(self.peak_applied, self.max_abs_torque, self.messages_sent, self.messages_lost)

    def restore(self, t: Tally) -> None:
        """Set the peaks and message counts back to ``t`` (a step or a pass the run does not keep)."""
        self.peak_applied, self.max_abs_torque, self.messages_sent, self.messages_lost = (
            t.peak_applied,
            t.peak_requested,
            t.messages_sent,
            t.messages_lost,
        )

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

    def _measure(
        self, m: mujoco.MjModel, d: mujoco.MjData, sample: int, first: bool
    ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
        """``(x, joints, y)``: the agent states the protocol uses, the joints the torque uses, the link angles."""
        w, plan = self.world, self.plan
        if plan.observer:
            if not first:  # RK4's later stages do not compute sensors: read the encoder at this stage
                mujoco.mj_sensorPos(m, d)
            y = self.measure_link_angles(d.sensordata[w.link_sensor], sample)
            s = d.act[self._act]
            return s, list(joints_from_state(s, plan.nominal).T), y
        q = [d.qpos[w.link_qpos], d.qvel[w.link_dof], d.qpos[w.rotor_qpos], d.qvel[w.rotor_dof]]
        if self._noise is not None:
            noise = self._noise[sample - self._draw_base]
            q = [q[c] + plan.noise_std * noise[:, c] for c in range(4)]
        q[0], q[2] = quantise(q[0], plan.angle_step), quantise(q[2], plan.angle_step)
        return state_from_joints(q[0], q[1], q[2], q[3], plan.nominal), q, q[0]

    def _exchange(self, xbar: np.ndarray, sample: int) -> None:
        """Send ``K2 x_j`` on each edge active now; deliver what was sent ``network_delay`` samples ago, unless lost."""
        ring = self.plan.network_delay + 1
        self._sent[sample % ring], self._sent_graph[sample % ring] = xbar, self.graph
        sent_at = sample - self.plan.network_delay
        if sent_at < 0:
            return
        e = self.plan.graph_edges[self._sent_graph[sent_at % ring]]  # the edges that were on when it was sent
        message = self._sent[sent_at % ring][e.senders]
        if self._lost is not None:
            lost = self._lost[sample - self._draw_base][e.edge]
            message = np.where(lost, self._last[e.edge], message)
            self.messages_lost += int(lost.sum())
        self._last[e.edge] = message
        self.messages_sent += len(e.edge)

    def _coupling(self, xbar: np.ndarray) -> np.ndarray:
        """``sum_j alpha^{ij} (xbar_i - xbar_j)`` over the active graph, ``xbar_j`` the last message received."""
        e = self.plan.graph_edges[self.graph]
        received = self._last[e.edge]
        have = ~np.isnan(received)
        rows = e.receivers[have]
        return np.bincount(rows, e.weights[have] * (xbar[rows] - received[have]), minlength=self.plan.n)

    def _evaluate(self, m, d, sample: int, first: bool) -> None:
        plan = self.plan
        x, joints, y = self._measure(m, d, sample, first)
        if plan.ideal_network:
            u = state_feedback(x, self.laplacians[self.graph], self.K1, self.K2)
        else:
            xbar = x @ self.K2
            if first:
                self._exchange(xbar, sample)
            u = x @ self.K1 - self._coupling(xbar)
        tau = linearising_torque(joints[0], joints[1], joints[2], joints[3], u, plan.nominal)
        peak = float(np.max(np.abs(tau)))
        if not peak <= self.max_abs_torque:  # also catches NaN
            self.max_abs_torque = peak
        self.y = y
        if plan.continuous:
            self.tau_applied, self.u_applied = tau, u
            return
        delay = plan.actuation_delay
        self._fifo[sample % (delay + 1)] = (tau, u)
        if sample >= delay:
            self.tau_applied, self.u_applied = self._fifo[(sample - delay) % (delay + 1)]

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
        except BaseException as e:
            self.error = e
            tau = np.full(w.n_arms, np.nan)
        d.ctrl[w.actuator] = tau
        applied = np.clip(tau, -plan.saturation, plan.saturation)  # what MuJoCo's ctrlrange lets through
        peak = float(np.max(np.abs(applied)))
        if not peak <= self.peak_applied:
            self.peak_applied = peak
        r = self.records
        if first and r is not None and self.step < len(r.torque):
            r.torque[self.step], r.u[self.step], r.measured[self.step] = applied, self.u_applied, self.y
            r.recorded = self.step + 1
