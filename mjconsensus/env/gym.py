"""The arms as a Gymnasium environment: shimmy's dm_control adapter on :func:`mjconsensus.env.load`.

``gymnasium.make("mjconsensus/Example1-v0")`` (ids registered by
:mod:`mjconsensus.env.registration`) or :func:`make` build it. The spaces are shimmy's
translation of the dm_env specs: a ``Dict`` of ``Box`` observations and a ``Box`` action.
Only ``reset(seed=...)`` is added: shimmy seeds its own generator, and the episode's draws
must come from the seed too.
"""

from __future__ import annotations

from typing import Any

import gymnasium
from shimmy.dm_control_compatibility import DmControlCompatibilityV0
from shimmy.utils.dm_env import dm_env_step2gym_step

from mjconsensus.env.dm import ArmsEnvironment, load

__all__ = ["ArmsGymEnv", "make", "make_registered"]


class ArmsGymEnv(DmControlCompatibilityV0):
    """shimmy's ``DmControlCompatibilityV0`` whose ``reset(seed=s)`` also seeds the episode's draws."""

    def __init__(self, env: ArmsEnvironment, render_mode: str | None = None):
        super().__init__(env, render_mode=render_mode)
        self.core = env.core

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        gymnasium.Env.reset(self, seed=seed)
        obs, _, _, _, info = dm_env_step2gym_step(self._env.reset(seed=seed))
        return obs, info


def make(scenario: Any = "example1", *, render_mode: str | None = None, **kwargs: Any) -> ArmsGymEnv:
    """The Gymnasium environment of ``scenario``; ``kwargs`` as :func:`mjconsensus.env.load`."""
    return ArmsGymEnv(load(scenario, **kwargs), render_mode=render_mode)


def make_registered(env_id: str = "mjconsensus/Example1-v0", **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)`` once the ids are registered: Gymnasium's wrappers included."""
    from mjconsensus.env.registration import register_envs

    register_envs()
    return gymnasium.make(env_id, **kwargs)
