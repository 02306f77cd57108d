"""The arms as environments: dm_env (dm_control), Gymnasium and PettingZoo (docs/environments.md).

The layer above ``simulation``: one controller sample per step, on the simulation layer's
``SampleSession`` (the stepper, stages and draws of ``mc.run``; :mod:`~mjconsensus.env.core`).
Names are imported on first use, so ``import mjconsensus`` (and ``mjconsensus.env``) imports
neither MuJoCo nor the RL libraries::

    env = mc.env.load("example1")                  # dm_env.Environment (dm_control rl.control)
    gym_env = gymnasium.make("mjconsensus/Example1-v0")
    par = mc.env.parallel_env("example1")          # PettingZoo ParallelEnv, agents arm_1..arm_N
    policy = mc.env.PaperProtocol.of(mc.load("example1"))
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__all__ = ["load", "parallel_env", "make_gym", "PaperProtocol", "register_envs", "env_ids"]

_EXPORTS = {
    "load": ("mjconsensus.env.dm", "load"),
    "parallel_env": ("mjconsensus.env.multi", "parallel_env"),
    "make_gym": ("mjconsensus.env.gym", "make"),
    "PaperProtocol": ("mjconsensus.env.policies", "PaperProtocol"),
    "register_envs": ("mjconsensus.env.registration", "register_envs"),
    "env_ids": ("mjconsensus.env.registration", "env_ids"),
}


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'mjconsensus.env' has no attribute {name!r}")
    module, attr = _EXPORTS[name]
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from mjconsensus.env.dm import load
    from mjconsensus.env.gym import make as make_gym
    from mjconsensus.env.multi import parallel_env
    from mjconsensus.env.policies import PaperProtocol
    from mjconsensus.env.registration import env_ids, register_envs
