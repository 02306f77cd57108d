"""The arms stepped one controller sample at a time, for the environments: on ``SampleSession``.

:class:`ArmsCore` is what every environment of :mod:`mjconsensus.env` steps. It drives
:class:`~mjconsensus.simulation.session.SampleSession`, the simulation layer's run stepped one
controller sample at a time with the action from outside (the same stepper, stages and draws
as ``mc.run`` with a ``mc.Controller``), so every effect of the scenario applies exactly as in
``mc.run``. At each sample (every ``period`` time steps, at ``rate_hz``):

1. the session measures (``[sensing]``: noise, then quantisation; with ``[observer]`` the
   estimate ``s_i`` is the agent's state and only the link angle is measured);
2. every arm broadcasts its state ``x_j`` (M = 4 numbers) on the edges of the graph active at
   the sample (``session.transmit``): a message arrives ``[network] delay_s`` later unless it is
   lost, and the inbox holds, per edge ``i <- j``, the last message that has arrived;
3. the action, ``u`` (level ``"protocol"``: the linearising torque for ``u`` is computed from the
   measured joints, or the joints recovered from the estimate) or the torques (level
   ``"torque"``), is delayed by ``[controller] delay_s`` and held while C steps MuJoCo to the next
   sample (``[plant]`` saturation by MuJoCo's ``ctrlrange``; observers integrated stage by stage).

The messages carry ``x_j`` (the built-in controller sends ``K2 x_j``), so that a policy may weigh
the components as it likes; the paper's protocol multiplies by ``K2`` itself
(:class:`~mjconsensus.env.policies.PaperProtocol`).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.interface import Observation
from mjconsensus.simulation.session import SampleSession
from mjconsensus.theory.schedules import graph_at_step, step_segments

__all__ = ["ArmsCore", "LEVELS", "MESSAGE_SIZE", "Outcome", "core_for", "REWARDS"]

LEVELS = ("protocol", "torque")
MESSAGE_SIZE = 4  # a message is the sender's state x_j


@dataclass(frozen=True)
class Outcome:
    """What one sample's action led to: ``reward``; ``stop`` is None, or why the episode ended
    early (diverged, torque limit), in one line."""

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
    return ArmsCore(scenario, level=level, control_rate_hz=float(control_rate_hz), duration=duration, reward=reward)


def _spread_reward(q_link: np.ndarray, action: np.ndarray) -> float:
    q = q_link.tolist()  # a few arms: Python's max/min beat numpy's call overhead
    return -float(max(q) - min(q))


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a slice when it is an arithmetic progression (a view instead of a fancy-index copy)."""
    if len(index) > 1:
        step = int(index[1] - index[0])
        if step > 0 and np.array_equal(index, np.arange(index[0], index[0] + step * len(index), step)):
            return slice(int(index[0]), int(index[0]) + step * (len(index) - 1) + 1, step)
    return index


def _squared_reward(q_link: np.ndarray, action: np.ndarray) -> float:
    return -float(np.square(q_link - q_link.mean()).sum())


REWARDS = {"spread": _spread_reward, "squared": _squared_reward}


class ArmsCore:
    """One robot scenario's arms, stepped one controller sample at a time (see the module docstring).

    Attributes: ``scenario`` (with ``[controller] rate_hz`` set to the control rate), ``session``
    (the :class:`~mjconsensus.simulation.session.SampleSession`), ``world``, ``plan``, ``n`` arms,
    ``period`` (time steps per sample), ``n_samples`` (the samples of an episode: steps of the
    environment), ``sample`` (the sample the observation is of), ``weights`` (per graph, (N, N)
    ``a_ij``), ``sample_graph`` (the graph of each sample) and, at the current sample, ``x``,
    ``measured``, ``inbox`` (N, N, 4) and ``inbox_valid`` (N, N, 1.0 where a message has arrived).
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
        self.session = SampleSession(sc, level=level)
        self.world, self.plan = self.session.world, self.session.plan
        self.n, self.period = self.plan.n, self.plan.period
        self.n_samples = self.session.n_samples
        n_steps = self.session.n_steps
        graph_of_step = np.empty(n_steps + 1, dtype=int)
        for a, b, g in step_segments(sc.schedule, n_steps, sc.dt):
            graph_of_step[a:b] = g
        graph_of_step[n_steps] = graph_at_step(sc.schedule, n_steps, sc.dt)  # the one after the last step
        self.sample_graph = graph_of_step[:: self.period].copy()
        self.weights: list[np.ndarray] = list(self.plan.adjacency)
        w = self.world
        self._qpos, self._link = w.data.qpos, _as_slice(w.link_qpos)  # a view of MjData's array, taken once
        self._seed: int | None = None
        self._observe()

    # --- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Back to the scenario's initial state, at sample 0. ``seed``: the noise and loss draws of
        the episode come from it (None: the scenario's ``[sensing]`` and ``[network]`` seeds, as in ``mc.run``)."""
        if seed == self._seed:
            self.session.reset()
        else:
            sc = self.scenario
            if seed is not None:
                noise_seed, loss_seed = (int(s) for s in np.random.SeedSequence(seed).generate_state(2))
                sc = replace(
                    sc, sensing=replace(sc.sensing, seed=noise_seed), network=replace(sc.network, seed=loss_seed)
                )
            self.session = SampleSession(sc, level=self.level, world=self.world)
            self.plan, self._seed = self.session.plan, seed
        self._observe()

    @property
    def sample(self) -> int:
        """The sample the current observation is of."""
        return self.session.sample

    @property
    def graph(self) -> int:
        """The index of the graph active at the current sample."""
        return int(self.sample_graph[self.sample])

    @property
    def done(self) -> bool:
        """The episode has ended (its last sample reached, or early)."""
        return self.session.done

    @property
    def messages_sent(self) -> int:
        return self.session.stepper.network.messages_sent

    @property
    def messages_lost(self) -> int:
        return self.session.stepper.network.messages_lost

    # --- one sample ------------------------------------------------------------------------
    def _observe(self) -> None:
        """The current sample's measurement, and its messages sent over the network."""
        sess = self.session
        if sess.done:  # the last observation of the episode: measured, nothing more sent
            k = sess.steps_done
            sess.stepper.fast.prepare(k, k + 1)
            self._take(sess.stepper.observe(k, self.graph))
            return
        obs = sess.observation
        self._take(obs)
        inbox = sess.transmit(obs.x)
        self.inbox_valid = valid = inbox.valid.astype(float)
        self.inbox = inbox.value * valid[:, :, None]  # zero where nothing has arrived

    def _take(self, obs: Observation) -> None:
        self.x = obs.x
        if obs.dq_link is None:  # [observer]: only the link angle is measured
            self.measured = {"q_link": obs.q_link}
        else:
            assert obs.q_rotor is not None and obs.dq_rotor is not None  # measured with dq_link
            self.measured = {
                "q_link": obs.q_link,
                "dq_link": obs.dq_link,
                "q_rotor": obs.q_rotor,
                "dq_rotor": obs.dq_rotor,
            }
        if not hasattr(self, "inbox"):
            self.inbox, self.inbox_valid = np.zeros((self.n, self.n, MESSAGE_SIZE)), np.zeros((self.n, self.n))

    def step(self, action: np.ndarray) -> Outcome:
        """Apply ``action`` ((N,) u or torques) at the current sample, hold it to the next sample,
        and observe it. A bad action (shape, not finite) raises ``ValueError`` in one line."""
        a = action if type(action) is np.ndarray and action.dtype == np.float64 else np.asarray(action, dtype=float)
        out = self.session.step(a)
        if out.reason is not None:
            # The episode ends early: the reward counts the last kept state once for every sample
            # left (the arms would stay where they are), so that ending an episode early never pays.
            q = self.session.rows.qpos[out.done][self._link]
            left = self.n_samples - out.done // self.period
            return Outcome(left * self.reward_fn(q, a), self.session.message)
        reward = self.reward_fn(self._qpos[self._link], a)
        self._observe()
        return Outcome(reward)

    # --- what the arms know ------------------------------------------------------------------
    def observation(self) -> OrderedDict[str, np.ndarray]:
        """The whole team's observation at the current sample (arrays of its own, made anew at each
        sample; ``graph`` a copy)."""
        out = OrderedDict(x=self.x, **self.measured)
        out["graph"] = self.weights[self.sample_graph[self.session.sample]].copy()
        out["inbox"], out["inbox_valid"] = self.inbox, self.inbox_valid
        return out

    def true_link_angles(self) -> np.ndarray:
        """The arms' true link angles now (N,) [rad] (what the reward is computed from, not what is measured)."""
        return self._qpos[self._link].copy()
