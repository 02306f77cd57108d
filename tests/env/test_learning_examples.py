"""The learning examples in examples/learning/ run and do what they say."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
LEARNING = ROOT / "examples" / "learning"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, LEARNING / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cem_improves_on_the_papers_gains_through_the_environment():
    cem = _module("cem_gains")
    history = cem.cem(iterations=2, population=4, duration=3.0, seed=0, log=lambda s: None)
    paper = history["paper"]["score"]
    assert paper > 3.0  # 3 s are too short for the paper's gains to agree: the score is 3 + log10(spread / 1e-3)
    best = history["iterations"][-1]["best_score"]
    assert best < paper, f"no candidate beat the paper's gains ({best} >= {paper})"
    assert np.isfinite(history["iterations"][-1]["mean_a"]).all()


def test_the_papers_gains_agree_and_the_score_is_the_time_to_agreement():
    cem = _module("cem_gains")
    import mjconsensus as mc

    env = mc.env.load("example1", duration=30.0)
    score, t = cem.episode_score(env, np.array([1.0, 3.0, 3.0]))
    assert t is not None and score == t and 20.0 < t < 30.0  # Example 1 agrees in about 26 s at 100 Hz
    assert cem.episode_score(env, np.array([1.0, 1.0, 0.5]))[1] is None  # not Hurwitz: not run, not agreed


def test_the_sb3_example_runs_or_says_it_is_skipped():
    done = subprocess.run(
        [sys.executable, str(LEARNING / "sb3_ppo.py"), "--steps", "256", "--duration", "0.5"],
        capture_output=True,
        text=True,
        timeout=600,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 0, done.stderr
    if importlib.util.find_spec("stable_baselines3") is None:
        assert done.stdout == "sb3_ppo: stable-baselines3 is not installed; skipped (pip install stable-baselines3)\n"
    else:
        assert done.stdout.startswith("sb3_ppo: 256 PPO steps; return of one deterministic episode ")


def test_the_sb3_plumbing_gives_a_bounded_normalised_action_and_a_flat_observation():
    env = _module("sb3_ppo").make_env(0.1)
    assert env.action_space.low.tolist() == [-1.0] * 5 and env.action_space.high.tolist() == [1.0] * 5
    obs, _ = env.reset(seed=0)
    assert obs.ndim == 1 and env.observation_space.contains(obs)
    steps, done = 0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(np.ones(5))  # u = +20 for every arm
        steps, done = steps + 1, terminated or truncated
    assert steps == 10 and truncated and np.isfinite(reward)
