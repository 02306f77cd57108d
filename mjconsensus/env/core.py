"""The arms stepped one controller sample at a time, for the environments: measure, exchange, act, hold.

:class:`ArmsCore` is what every environment of :mod:`mjconsensus.env` steps. It runs the same
world, plan and draws as ``mc.run`` (:class:`~mjconsensus.simulation.arms_world.ArmsWorld`,
:class:`~mjconsensus.simulation.control_plan.ControlPlan`,
:class:`~mjconsensus.simulation.control_plan.Draws`) with the sampled controller of
docs/robots.md, but the protocol is the caller's: at each sample ``s`` (every ``period`` time
steps, at ``rate_hz``) the core

1. measures (``[sensing]``: noise, then quantisation; with ``[observer]`` the estimate ``s_i`` is
   the agent's state and only the link angle is measured);
2. transmits: every arm broadcasts its state ``x_j`` (M = 4 numbers) on the edges of the graph
   active at the sample; a message arrives ``[network] delay_s`` later unless it is lost
   (``loss``), and the inbox holds, per edge ``i <- j``, the last message that has arrived;
3. takes the action: ``u`` (level ``"protocol"``: the linearising torque for ``u`` is computed
   from the measured joints, or the joints recovered from the estimate) or the torques (level
   ``"torque"``), delays it by ``[controller] delay_s`` and holds it;
4. steps MuJoCo ``period`` times with the torque held (``mj_step`` with ``nstep``, no Python
   between steps; MuJoCo's ``ctrlrange`` applies ``[plant]`` saturation). With ``[observer]``
   a Python control callback integrates the observers with the arms, stage by stage, as
   ``mc.run`` does.

These are the formulas and draws of :class:`~mjconsensus.simulation.controller.ConsensusController`,
so the paper's protocol as a policy reproduces ``mc.run`` of the same scenario at the same
``rate_hz`` (tests/env). The messages carry ``x_j`` rather than the built-in controller's
``K2 x_j``, so that a policy may weigh the components as it likes; the paper's protocol
multiplies by ``K2`` itself (:class:`~mjconsensus.env.policies.PaperProtocol`).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import mujoco
import numpy as np

from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.control_plan import CHANNELS, ControlPlan, Draws, quantise
from mjconsensus.simulation.mujoco_engine import _FATAL_WARNINGS, control_callback
from mjconsensus.theory.protocols import observer_derivative
from mjconsensus.theory.robot import (
    ArmParams,
    RobotParams,
    joints_from_state,
    linearising_torque,
    state_from_joints,
    torque_limit_reason,
)
from mjconsensus.theory.schedules import graph_at_step, step_segments
from mjconsensus.theory.schedules import n_steps as schedule_steps

__all__ = ["ArmsCore", "LEVELS", "MESSAGE_SIZE", "Outcome", "core_for"]

LEVELS = ("protocol", "torque")
MESSAGE_SIZE = 4  # a message is the sender's state x_j
_BLOCK = 512  # samples of draws fetched at once


@dataclass(frozen=True)
class Outcome:
    """What one sample's action led to: ``reward``; ``stop`` is None, or why the episode ended
    early (diverged, torque limit), the state then being the one before the step."""

    reward: float
    stop: str | None = None


def core_for(
    scenario: RobotScenario, *, level: str, control_rate_hz: float, duration: float | None, reward: object
) -> ArmsCore:
    """Check the environment keywords (one line each) and build the core."""
    if level not in LEVELS:
        raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    if not (isinstance(control_rate_hz, (int, float)) and np.isfinite(control_rate_hz) and control_rate_hz > 0):
        raise ValueError(f"control_rate_hz must be a positive number [Hz], got {control_rate_hz!r}")
    if duration is not None and not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number [s] or None, got {duration!r}")
    if not (reward in REWARDS or callable(reward)):
        raise ValueError(f"reward must be one of {', '.join(REWARDS)} or a function (q_link, action) -> float")
    if level == "torque" and scenario.observer:
        raise ValueError(
            "level='torque' with an [observer]: the observer needs the u a torque realises; use 'protocol'"
        )
    return ArmsCore(scenario, level=level, control_rate_hz=float(control_rate_hz), duration=duration, reward=reward)


def _spread_reward(q_link: np.ndarray, action: np.ndarray) -> float:
    return -float(q_link.max() - q_link.min())


def _squared_reward(q_link: np.ndarray, action: np.ndarray) -> float:
    return -float(np.square(q_link - q_link.mean()).sum())


REWARDS = {"spread": _spread_reward, "squared": _squared_reward}


class ArmsCore:
    """One robot scenario's arms, stepped one controller sample at a time (see the module docstring).

    Attributes: ``scenario`` (with ``[controller] rate_hz`` set to the control rate), ``world``,
    ``plan``, ``n`` arms, ``period`` (time steps per sample), ``n_samples`` (the samples of an
    episode: steps of the environment), ``sample`` (the sample the observation is of).
    """

    def __init__(
        self, scenario: RobotScenario, *, level: str, control_rate_hz: float, duration: float | None, reward: object
    ):
        sc = replace(scenario, controller=replace(scenario.controller, rate_hz=control_rate_hz))
        if duration is not None:
            sc = replace(sc, duration=float(duration))
        self.scenario, self.level, self.dt = sc, level, sc.dt
        self.reward_fn: Callable[[np.ndarray, np.ndarray], float] = (
            REWARDS[reward] if isinstance(reward, str) else reward  # type: ignore[assignment]
        )
        n_steps = schedule_steps(sc.duration, sc.dt)
        self.plan = plan = ControlPlan.from_scenario(sc, sc.dt, steps=n_steps)
        self.n, self.period = plan.n, plan.period
        self.n_samples = n_steps // plan.period
        self.world = ArmsWorld.for_scenario(sc)
        self.measure_joints = sc.sensing.measure == "joints" and not sc.observer
        # the graph of each sample (of the step the sample is taken on), and each graph's weights (N, N)
        graph_of_step = np.empty(n_steps + 1, dtype=int)
        for a, b, g in step_segments(sc.schedule, n_steps, sc.dt):
            graph_of_step[a:b] = g
        graph_of_step[n_steps] = graph_at_step(sc.schedule, n_steps, sc.dt)  # the one after the last step
        self.sample_graph = graph_of_step[:: plan.period][: self.n_samples + 1].copy()
        self.weights: list[np.ndarray] = []
        for L in plan.laplacians:
            adjacency = -np.array(L, float)
            np.fill_diagonal(adjacency, 0.0)
            adjacency.setflags(write=False)
            self.weights.append(adjacency)
        self._flat_edge = plan.edges[:, 0] * self.n + plan.edges[:, 1]  # union edge -> i * N + j
        w = self.world
        self._act = None if w.observer_act is None else w.observer_act[:, None] + np.arange(4)
        self._obs_ctrl = None if w.observer_ctrl is None else w.observer_ctrl[:, None] + np.arange(4)
        self._chain = plan.chain
        # The controller's model of the arms: one RobotParams when every arm's is the same (the
        # formulas then broadcast scalars, the same numbers with fewer array operations).
        nominal = plan.nominal
        same = all(np.all(getattr(nominal, f.name) == getattr(nominal, f.name)[0]) for f in fields(RobotParams))
        self._nominal: RobotParams | ArmParams = nominal.arm(0) if same and self.n else nominal
        self._fatal = np.array([i for i, _ in _FATAL_WARNINGS])
        d = w.data  # views of its arrays, taken once (each attribute access makes a new one)
        self._qpos, self._qvel, self._actv, self._ctrl, self._warnings = d.qpos, d.qvel, d.act, d.ctrl, d.warning.number
        self._link_q, self._link_v, self._rotor_q, self._rotor_v = w.link_qpos, w.link_dof, w.rotor_qpos, w.rotor_dof
        self.seeds = (plan.noise_seed, plan.loss_seed)
        self.reset()

    # --- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Back to the scenario's initial state, at sample 0. ``seed``: the noise and loss draws of
        the episode come from it (None: the scenario's ``[sensing]`` and ``[network]`` seeds, as in ``mc.run``)."""
        plan = self.plan
        if seed is not None:
            noise_seed, loss_seed = (int(s) for s in np.random.SeedSequence(seed).generate_state(2))
            plan = replace(plan, noise_seed=noise_seed, loss_seed=loss_seed)
        self.draws = Draws(plan)
        self._drawn = (0, 0)
        m, d = self.world.model, self.world.data
        mujoco.mj_resetData(m, d)
        self.world.set_joints(self.scenario.q0)
        n, ring = self.n, plan.network_delay + 1
        self.sample = 0
        self.messages_sent = self.messages_lost = 0
        self.peak_requested = 0.0
        self._sent = np.full((ring, n, MESSAGE_SIZE), np.nan)
        self._sent_graph = np.zeros(ring, dtype=int)
        self._fifo = np.zeros((plan.actuation_delay + 1, 2, n))
        self.tau_applied = np.zeros(n)
        self.u_applied = np.zeros(n)
        self.inbox = np.zeros((n, n, MESSAGE_SIZE))  # inbox[i, j]: the last message i received from j
        self.inbox_valid = np.zeros((n, n))  # 1 once a message has arrived on i <- j
        self._inbox_flat = self.inbox.reshape(n * n, MESSAGE_SIZE)
        self._valid_flat = self.inbox_valid.reshape(n * n)
        if self._act is not None:
            s0 = plan.s0
            if s0 is None:  # each arm's first measured link angle, then zeros (as mc.run)
                s0 = np.zeros((n, 4))
                s0[:, 0] = self._measure_angle(d.qpos[self.world.link_qpos], self._noise_row(0))
            d.act[self._act] = s0
        mujoco.mj_forward(m, d)
        self._observe()

    @property
    def graph(self) -> int:
        """The index of the graph active at the current sample."""
        return int(self.sample_graph[self.sample])

    @property
    def done(self) -> bool:
        """The episode's last sample is reached."""
        return self.sample >= self.n_samples

    # --- one sample ------------------------------------------------------------------------
    def _draw_rows(self, s: int) -> int:
        a, b = self._drawn
        if not a <= s < b:
            a, b = s, s + _BLOCK
            self._noise, self._lost = self.draws.take(a, b)
            self._drawn = (a, b)
        return s - a

    def _noise_row(self, s: int) -> np.ndarray | None:
        r = self._draw_rows(s)
        return None if self._noise is None else self._noise[r]

    def _measure_angle(self, angle: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        y = np.array(angle, dtype=float)
        if noise is not None:
            y = y + self.plan.noise_std * noise[:, 0]
        return quantise(y, self.plan.angle_step)

    def _observe(self) -> None:
        """Measure at the current sample, send each arm's state, deliver what is due: the observation."""
        plan, w, d, s = self.plan, self.world, self.world.data, self.sample
        noise = self._noise_row(s)
        if self._act is not None:
            self.y = self._measure_angle(d.qpos[w.link_qpos], noise)
            x = d.act[self._act].copy()
            self.joints = list(joints_from_state(x, self._nominal).T)
            self.measured = {"q_link": self.y}
        else:
            qpos, qvel = self._qpos, self._qvel
            q = [qpos[self._link_q], qvel[self._link_v], qpos[self._rotor_q], qvel[self._rotor_v]]
            if noise is not None:
                q = [q[c] + plan.noise_std * noise[:, c] for c in range(4)]
            q[0], q[2] = quantise(q[0], plan.angle_step), quantise(q[2], plan.angle_step)
            x = state_from_joints(q[0], q[1], q[2], q[3], self._nominal)
            self.y, self.joints = q[0], q
            self.measured = dict(zip(CHANNELS, q)) if self.measure_joints else {"q_link": q[0]}
        self.x = x
        self._exchange(x, s)

    def _exchange(self, x: np.ndarray, s: int) -> None:
        """As the built-in controller's exchange, for messages of ``MESSAGE_SIZE`` numbers; the inbox
        is written where a message arrives."""
        plan = self.plan
        ring = plan.network_delay + 1
        self._sent[s % ring], self._sent_graph[s % ring] = x, self.sample_graph[s]
        sent_at = s - plan.network_delay
        if sent_at < 0:
            return
        e = plan.graph_edges[self._sent_graph[sent_at % ring]]  # the edges that were on when it was sent
        message, where = self._sent[sent_at % ring][e.senders], self._flat_edge[e.edge]
        self.messages_sent += len(e.edge)
        if self._lost is not None:
            arrived = ~self._lost[self._draw_rows(s)][e.edge]
            self.messages_lost += len(arrived) - int(arrived.sum())
            message, where = message[arrived], where[arrived]
        self._inbox_flat[where] = message
        self._valid_flat[where] = 1.0

    def _observer_callback(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        assert self._act is not None and self._obs_ctrl is not None
        A, B, C = self._chain
        K3 = self.plan.K3
        assert K3 is not None  # observers run
        d.ctrl[self._obs_ctrl] = observer_derivative(d.act[self._act], self.u_applied, self.y, K3, A, B, C)

    def step(self, action: np.ndarray) -> Outcome:
        """Apply ``action`` ((N,) u or torques) at the current sample, hold it for ``period`` steps,
        and observe the next sample."""
        plan, w = self.plan, self.world
        m, d = w.model, w.data
        a = np.asarray(action, dtype=float)
        if a.shape != (self.n,):
            raise ValueError(f"action must have shape ({self.n},) (one per arm), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a}")
        if self.level == "protocol":
            q = self.joints
            u, tau = a, linearising_torque(q[0], q[1], q[2], q[3], a, self._nominal)
        else:
            u, tau = np.full(self.n, np.nan), a
        peak = float(np.abs(tau).max())
        if not peak <= self.peak_requested:
            self.peak_requested = peak
        limit = self.scenario.torque_limit
        if not np.isfinite(peak):
            return self._stopped(a, "the torque became non-finite")
        if limit is not None and peak > limit:
            return self._stopped(a, torque_limit_reason(peak, limit))
        qpos, qvel, act = self._qpos, self._qvel, self._actv
        before = qpos.copy(), qvel.copy(), act.copy(), d.time
        s, delay = self.sample, plan.actuation_delay
        self._fifo[s % (delay + 1), 0], self._fifo[s % (delay + 1), 1] = tau, u
        if s >= delay:
            self.tau_applied, self.u_applied = self._fifo[(s - delay) % (delay + 1)]
        self._ctrl[w.actuator] = self.tau_applied
        if self._act is None:
            mujoco.mj_step(m, d, self.period)
        else:
            with control_callback(self._observer_callback):
                mujoco.mj_step(m, d, self.period)
        stop = self._divergence(d)
        if stop is not None:  # the step is not kept (as in mc.run): back to the state before it
            why = f"diverged at t = {d.time:.6g} s: {stop}"
            qpos[:], qvel[:], act[:], d.time = before
            return self._stopped(a, why)
        reward = self.reward_fn(qpos[self._link_q], a)
        self.sample += 1
        self._observe()
        return Outcome(reward)

    def _stopped(self, action: np.ndarray, why: str) -> Outcome:
        """The episode ends early at the current sample: its reward counts for every sample left
        (the arms would stay where they are), so ending an episode early never pays."""
        left = self.n_samples - self.sample
        return Outcome(left * self.reward_fn(self.world.data.qpos[self.world.link_qpos], action), why)

    def _divergence(self, d: mujoco.MjData) -> str | None:
        if self._warnings[self._fatal].any():
            return "MuJoCo warned " + ", ".join(name for i, name in _FATAL_WARNINGS if d.warning[i].number)
        # A non-finite qpos or qvel is a BADQPOS/BADQVEL warning already (MuJoCo checks them every step);
        # the observers' states are not checked by MuJoCo (a sum overflows only past 1e308).
        if self._act is not None and not math.isfinite(self._actv.sum()):
            return "the state became non-finite"
        return None

    # --- what the arms know ------------------------------------------------------------------
    def observation(self) -> OrderedDict[str, np.ndarray]:
        """The whole team's observation at the current sample (arrays of its own: ``x`` is made anew
        at each sample, the rest copied)."""
        out = OrderedDict(x=self.x)
        out.update((name, v.copy()) for name, v in self.measured.items())  # the torque uses these arrays
        out["graph"] = self.weights[self.graph].copy()
        out["inbox"] = self.inbox.copy()
        out["inbox_valid"] = self.inbox_valid.copy()
        return out

    def true_link_angles(self) -> np.ndarray:
        """The arms' true link angles now (N,) [rad] (what the reward is computed from, not what is measured)."""
        return self.world.data.qpos[self.world.link_qpos].copy()
