"""Train a policy with stable-baselines3's PPO on the Gymnasium id ``mjconsensus/Example1-v0``.

The action is each arm's protocol input ``u`` (level "protocol"), bounded here to +-20 by
Gymnasium's ``ClipAction``/``RescaleAction`` (PPO samples actions in [-1, 1]); the observation is
the team's ``Dict`` flattened. This is the plumbing a learner needs, not a result: a few thousand
steps do not beat the paper's protocol. Skipped, with one line and exit status 0, where
stable-baselines3 is not installed (``pip install stable-baselines3``).

Run: python examples/learning/sb3_ppo.py [--steps 4096]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys

import mjconsensus  # noqa: F401  (registers mjconsensus/Example1-v0 with Gymnasium)

U_MAX = 20.0


def make_env(duration: float):
    """The registered id with the action bounded to +-U_MAX and rescaled to [-1, 1], the observation flat."""
    import gymnasium
    import numpy as np
    from gymnasium.wrappers import FlattenObservation, RescaleAction, TransformAction

    env = gymnasium.make("mjconsensus/Example1-v0", duration=duration)
    bounded = gymnasium.spaces.Box(-U_MAX, U_MAX, shape=env.action_space.shape, dtype=np.float64)
    env = TransformAction(env, lambda a: np.clip(np.asarray(a, float), -U_MAX, U_MAX), bounded)
    return FlattenObservation(RescaleAction(env, -1.0, 1.0))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=4096, help="PPO training steps")
    p.add_argument("--duration", type=float, default=5.0, help="episode length [s]")
    args = p.parse_args()
    if importlib.util.find_spec("stable_baselines3") is None:
        print("sb3_ppo: stable-baselines3 is not installed; skipped (pip install stable-baselines3)")
        return 0
    from stable_baselines3 import PPO

    env = make_env(args.duration)
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, seed=0, verbose=0)
    model.learn(total_timesteps=args.steps)
    obs, _ = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        done = terminated or truncated
    print(f"sb3_ppo: {args.steps} PPO steps; return of one deterministic episode {total:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
