"""``mc.env.load``: the arms as a ``dm_env.Environment`` built on dm_control's ``rl.control``.

The environment is a :class:`dm_control.rl.control.Environment` with a :class:`ArmsTask` on a
``dm_control.mujoco.Physics`` that wraps the world's own ``MjData``, so dm_control's tools
(``physics.render``, named indexing, the viewer) see the arms. One ``step`` is one controller
sample: it is :meth:`ArmsEnvironment.step`, which calls the core directly instead of
``Physics.step`` (that one runs ``mj_step1`` once more per step, which would call a control
callback an extra time, and costs about 250 us of Python), so a step costs little beside MuJoCo.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import dm_env
import numpy as np
from dm_control.mujoco import Physics
from dm_control.mujoco.wrapper import core as wrapper
from dm_control.rl import control
from dm_env import specs

from mjconsensus.env.core import ArmsCore, core_for
from mjconsensus.env.scenario import scenario_for

__all__ = ["load", "ArmsTask", "ArmsEnvironment", "observation_spec"]


def observation_spec(core: ArmsCore) -> OrderedDict[str, specs.Array]:
    """The team observation's arrays, in order: ``x`` (N, 4), what is measured (N,) each,
    ``graph`` (N, N), ``inbox`` (N, N, 4) and ``inbox_valid`` (N, N)."""
    return OrderedDict(
        (name, specs.Array(np.shape(v), np.float64, name=name)) for name, v in core.observation().items()
    )


def action_spec(core: ArmsCore) -> specs.Array:
    """``u`` (N,) at level protocol (unbounded); torques (N,) at level torque, bounded where the motor saturates."""
    n, sat = core.n, core.plan.saturation
    if core.level == "torque" and np.isfinite(sat):
        return specs.BoundedArray((n,), np.float64, -sat, sat, name="torque")
    return specs.Array((n,), np.float64, name="u" if core.level == "protocol" else "torque")


class ArmsTask(control.Task):
    """The consensus task: apply each sample's action, observe, reward ``-spread``, stop on divergence."""

    def __init__(self, core: ArmsCore):
        self.core = core
        self.seed: int | None = None
        self.stop: str | None = None
        self._reward = 0.0

    def initialize_episode(self, physics: Physics) -> None:
        self.core.reset(self.seed)
        self.stop = None

    def before_step(self, action: Any, physics: Physics) -> None:
        out = self.core.step(action)
        self._reward, self.stop = out.reward, out.stop

    def action_spec(self, physics: Physics) -> specs.Array:
        return action_spec(self.core)

    def observation_spec(self, physics: Physics) -> OrderedDict[str, specs.Array]:
        return observation_spec(self.core)

    def get_observation(self, physics: Physics) -> OrderedDict[str, np.ndarray]:
        return self.core.observation()

    def get_reward(self, physics: Physics) -> float:
        return self._reward

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self.stop is not None else None


class ArmsEnvironment(control.Environment):
    """dm_control's environment, stepped by the core (see the module docstring).

    ``reset(seed=None)``: the episode's noise and loss draws from ``seed`` (None: the scenario's
    seeds, as ``mc.run``); the same seed gives the same episode. The episode is
    ``core.n_samples`` steps long (truncated there: discount 1) or ends early (discount 0) when
    the run diverges or a torque above the scenario's ``torque_limit`` is asked for; then
    ``task.stop`` says why in one line.
    """

    def __init__(self, core: ArmsCore):
        physics = Physics(wrapper.MjData(core.world.data))
        super().__init__(
            physics,
            ArmsTask(core),
            time_limit=core.n_samples * core.period * core.dt,
            n_sub_steps=core.period,
        )
        self._step_limit = core.n_samples  # exact, not a float quotient
        self.core = core

    def reset(self, seed: int | None = None) -> dm_env.TimeStep:
        self._task.seed = seed
        self._reset_next_step = False
        self._step_count = 0
        self._task.initialize_episode(self._physics)
        return dm_env.restart(self.core.observation())

    def step(self, action: Any) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        task = self._task
        task.before_step(action, self._physics)
        obs = self.core.observation()
        self._step_count += 1
        if task.stop is not None:
            self._reset_next_step = True
            return dm_env.TimeStep(dm_env.StepType.LAST, task._reward, 0.0, obs)
        if self._step_count >= self._step_limit:
            self._reset_next_step = True
            return dm_env.TimeStep(dm_env.StepType.LAST, task._reward, 1.0, obs)
        return dm_env.TimeStep(dm_env.StepType.MID, task._reward, 1.0, obs)

    def reward_spec(self) -> specs.Array:
        return specs.Array((), np.float64, name="reward")

    def discount_spec(self) -> specs.BoundedArray:
        return specs.BoundedArray((), np.float64, 0.0, 1.0, name="discount")


def load(
    scenario: Any,
    *,
    level: str = "protocol",
    control_rate_hz: float = 100,
    duration: float | None = None,
    reward: Any = "spread",
    **fields: Any,
) -> ArmsEnvironment:
    """A robot scenario as a ``dm_env.Environment``, one step per controller sample.

    ``scenario``: a shipped name, a scenario file, or a :class:`~mjconsensus.RobotScenario`.
    ``level``: ``"protocol"`` (the action is ``u`` (N,), the project applies the linearising
    torque) or ``"torque"`` (the action is the torques). ``control_rate_hz``: the sample rate,
    written into ``[controller] rate_hz`` (every other ``[controller]``, ``[sensing]``,
    ``[observer]``, ``[network]`` and ``[plant]`` effect applies as in ``mc.run``).
    ``duration``: the episode's simulated seconds (default the scenario's). ``reward``:
    ``"spread"`` (``-(max_i q_i - min_i q_i)`` of the true link angles after the step),
    ``"squared"`` (``-sum_i (q_i - mean q)^2``) or a function ``(q_link, action) -> float``.
    ``fields``: scenario fields, as ``mc.load`` takes them (``duration``/``dt``/``seed`` by
    name, others by dotted name: ``**{"network.delay_s": 0.02}``).
    """
    sc = scenario_for(scenario, fields)
    return ArmsEnvironment(core_for(sc, level=level, control_rate_hz=control_rate_hz, duration=duration, reward=reward))
