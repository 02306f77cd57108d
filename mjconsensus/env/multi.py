"""``mc.env.parallel_env``: each arm a PettingZoo agent that sees only its own arm and its in-neighbours.

Agent ``arm_i`` observes (a ``Dict`` of ``Box``, the same shapes for every agent and every sample):
``x`` (4,) its state as its controller knows it; what it measures (``q_link``, and with
``measure = "joints"`` ``dq_link``, ``q_rotor``, ``dq_rotor``; each (1,)); and, over the N
possible senders j, ``inbox`` (N, 4) the last message it received from j, ``weights`` (N,)
``a_ij`` and ``mask`` (N,) 1 where j is an in-neighbour of i in the active graph and a message
from j has arrived, all three zero elsewhere (padded to N so the spaces are fixed). Nothing of
an arm that is not an in-neighbour now reaches it. It acts for itself: ``u_i`` (or its torque), (1,).
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mjconsensus.env.core import MESSAGE_SIZE, ArmsCore, core_for
from mjconsensus.env.scenario import scenario_for

__all__ = ["ArmsParallelEnv", "parallel_env"]


class ArmsParallelEnv(ParallelEnv):
    """The PettingZoo parallel environment of one robot scenario (see the module docstring)."""

    metadata = {"name": "mjconsensus_arms_v0", "render_modes": []}

    def __init__(self, core: ArmsCore):
        self.core = core
        n = core.n
        self.possible_agents = [f"arm_{i + 1}" for i in range(n)]
        self.agents: list[str] = []
        self._measured = list(core.measured)
        inf = np.inf
        box = lambda *shape, lo=-inf, hi=inf: spaces.Box(lo, hi, shape=shape, dtype=np.float64)
        obs: dict[str, spaces.Space] = {"x": box(MESSAGE_SIZE), **{name: box(1) for name in self._measured}}
        obs.update(inbox=box(n, MESSAGE_SIZE), weights=box(n), mask=box(n, lo=0.0, hi=1.0))
        self._obs_space = spaces.Dict(obs)
        sat = core.plan.saturation
        bound = sat if core.level == "torque" and np.isfinite(sat) else inf
        self._act_space = spaces.Box(-bound, bound, shape=(1,), dtype=np.float64)
        self._action = np.zeros(n)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        """Each agent's observation: views into arrays made fresh for this sample (so nothing an
        agent holds changes later), its own row of each."""
        c = self.core
        a = c.weights[c.graph]
        mask = (a != 0) * c.inbox_valid
        # Rows by iteration (views made in C), one list per array: x (4,), each measured channel
        # (1,), inbox (N, 4), weights and mask (N,).
        x = list(c.x.copy())
        measured = [list(ch) for ch in np.array([c.measured[name] for name in self._measured])[:, :, None]]
        inbox, weights, masks = list(c.inbox * mask[:, :, None]), list(a * mask), list(mask)
        names = self._measured
        out = {}
        for i, agent in enumerate(self.agents):
            o = {"x": x[i]}
            for name, ch in zip(names, measured):
                o[name] = ch[i]
            o["inbox"], o["weights"], o["mask"] = inbox[i], weights[i], masks[i]
            out[agent] = o
        return out

    def _set_actions(self, actions: dict[str, Any]) -> None:
        """Each agent's action (its first number; 0 for an agent that is done) into the team's (N,)."""
        if len(actions) == len(self.possible_agents):  # every agent acts, one number each (the common case)
            with contextlib.suppress(TypeError, ValueError, KeyError):
                self._action[:] = np.array([actions[a] for a in self.possible_agents], dtype=float).reshape(-1)
                return
        for i, agent in enumerate(self.possible_agents):
            self._action[i] = np.asarray(actions[agent], dtype=float).reshape(-1)[0] if agent in actions else 0.0

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Back to the scenario's start; ``seed`` seeds the episode's noise and loss draws."""
        self.core.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"an action is needed for every agent; missing {', '.join(missing)}")
        self._set_actions(actions)
        out = self.core.step(self._action)
        terminated = out.stop is not None
        truncated = not terminated and self.core.done
        obs = self._observations()
        agents = self.agents
        rewards = dict.fromkeys(agents, out.reward)
        info = {"stop": out.stop} if terminated else {}
        terms = dict.fromkeys(agents, terminated)
        truncs = dict.fromkeys(agents, truncated)
        infos = dict.fromkeys(agents, info)
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos


def parallel_env(
    scenario: Any,
    *,
    level: str = "protocol",
    control_rate_hz: float = 100,
    duration: float | None = None,
    reward: Any = "spread",
    **fields: Any,
) -> ArmsParallelEnv:
    """A robot scenario as a PettingZoo ``ParallelEnv``, agents ``arm_1 .. arm_N``; the keywords are
    those of :func:`mjconsensus.env.load`. Every agent gets the team's reward."""
    sc = scenario_for(scenario, fields)
    return ArmsParallelEnv(core_for(sc, level=level, control_rate_hz=control_rate_hz, duration=duration, reward=reward))
