"""``mjconsensus bench`` rows of the environments (mc.env): one step at 100 Hz on Example 1's 5 arms.

Each row is the time of one environment step (one controller sample: ``period`` MuJoCo steps
with the torque held, the measurement, the messages, the observation) beside raw physics of the
same MuJoCo steps (``mj_step`` on the same world, zero control, in one call). The policy is
the paper's protocol; its own time is not counted (it is the user's). Times are the process's
CPU time (``time.process_time``), not wall time: on a machine shared with other jobs the wall
time of a step holds the time others had the core, which the ratio is not about. Rows: ``dm_env_step``
(:func:`mjconsensus.env.load`), ``gymnasium_step`` (the registered id through shimmy's
adapter, Gymnasium's wrappers included; no target), ``pettingzoo_step``
(:func:`mjconsensus.env.parallel_env`, one dict entry per agent).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

__all__ = ["bench_env", "ENV_TARGETS", "format_env"]

ENV_TARGETS = {"env_dm_env_step": 1.5, "env_pettingzoo_step": 2.0}  # issue 21: ratio to raw physics


def _raw(core) -> float:
    import mujoco

    core.reset()
    m, d = core.world.model, core.world.data
    d.ctrl[:] = 0.0
    t0 = time.process_time()
    mujoco.mj_step(m, d, core.n_samples * core.period)
    return time.process_time() - t0


def _dm_episode(env, policy) -> float:
    ts, spent = env.reset(), 0.0
    while not ts.last():
        u = policy(ts.observation)
        t0 = time.process_time()
        ts = env.step(u)
        spent += time.process_time() - t0
    return spent


def _gym_episode(env, policy) -> float:
    obs, _ = env.reset(seed=None)
    spent, done = 0.0, False
    while not done:
        u = policy(obs)
        t0 = time.process_time()
        obs, _, terminated, truncated, _ = env.step(u)
        spent += time.process_time() - t0
        done = terminated or truncated
    return spent


def _pz_episode(env, policy) -> float:
    obs, _ = env.reset()
    spent = 0.0
    while env.agents:
        actions = {a: policy.agent(o) for a, o in obs.items()}
        t0 = time.process_time()
        obs, *_ = env.step(actions)
        spent += time.process_time() - t0
    return spent


def bench_env(duration: float = 10.0, repeat: int = 5, log: Callable[[str], None] | None = None) -> dict:
    """The rows (see the module docstring), each the median over ``repeat`` episodes of ``duration`` s."""
    import mjconsensus.env as mce
    from mjconsensus.env.gym import make_registered

    log = log or (lambda s: None)
    dm = mce.load("example1", duration=duration)
    gym = make_registered("mjconsensus/Example1-v0", duration=duration)
    pz = mce.parallel_env("example1", duration=duration)
    policy = mce.PaperProtocol.of(dm.core.scenario)
    steps = dm.core.n_samples
    times: dict[str, list[float]] = {"raw_physics": [], "dm_env_step": [], "gymnasium_step": [], "pettingzoo_step": []}
    for r in range(repeat):
        times["raw_physics"].append(_raw(dm.core))
        times["dm_env_step"].append(_dm_episode(dm, policy))
        times["gymnasium_step"].append(_gym_episode(gym, policy))
        times["pettingzoo_step"].append(_pz_episode(pz, policy))
        log(f"env bench {r + 1}/{repeat}: " + ", ".join(f"{k} {v[-1] / steps * 1e6:.1f} us" for k, v in times.items()))
    raw = times["raw_physics"]
    rows = {
        name: {
            "us_per_env_step": float(np.median(t)) / steps * 1e6,
            "ratio": float(np.median([a / b for a, b in zip(t, raw)])),
        }
        for name, t in times.items()
    }
    return {
        "scenario": "example1",
        "n_arms": dm.core.n,
        "control_rate_hz": 1 / (dm.core.period * dm.core.dt),
        "physics_steps_per_env_step": dm.core.period,
        "env_steps": steps,
        "rows": rows,
    }


def format_env(res: dict) -> list[str]:
    """The rows as lines of the bench table."""
    lines = [
        f"Environments: {res['scenario']}, {res['n_arms']} arms, {res['control_rate_hz']:g} Hz control "
        f"({res['physics_steps_per_env_step']} MuJoCo steps per env step), {res['env_steps']} env steps",
        f"  {'row':<24}{'us/env step':>12}{'ratio':>8}",
    ]
    for name, row in res["rows"].items():
        lines.append(f"  {name:<24}{row['us_per_env_step']:>12.1f}{row['ratio']:>8.3f}")
    return lines
