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
        mask = (c.weights[c.graph] != 0) * c.inbox_valid
        inbox = c.inbox * mask[:, :, None]
        weights = c.weights[c.graph] * mask
        x = c.x.copy()
        measured = np.stack([c.measured[name] for name in self._measured], axis=1)  # (N, channels)
        names = self._measured
        out = {}
        for i, agent in enumerate(self.agents):
            o = {"x": x[i]}
            for k, name in enumerate(names):
                o[name] = measured[i, k : k + 1]
            o["inbox"], o["weights"], o["mask"] = inbox[i], weights[i], mask[i]
            out[agent] = o
        return out

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Back to the scenario's start; ``seed`` seeds the episode's noise and loss draws."""
        self.core.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"an action is needed for every agent; missing {', '.join(missing)}")
        for i, agent in enumerate(self.possible_agents):
            self._action[i] = np.asarray(actions[agent], dtype=float).reshape(-1)[0] if agent in actions else 0.0
        out = self.core.step(self._action)
        terminated = out.stop is not None
        truncated = not terminated and self.core.done
        obs = self._observations()
        agents = self.agents
        rewards = {a: out.reward for a in agents}
        info = {"stop": out.stop} if terminated else {}
        terms = {a: terminated for a in agents}
        truncs = {a: truncated for a in agents}
        infos = {a: info for a in agents}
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
