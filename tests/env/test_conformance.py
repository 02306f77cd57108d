"""The ecosystems' own conformance checks on the project's environments: dm_env's
EnvironmentTestMixin, Gymnasium's check_env, PettingZoo's parallel_api_test."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import mjconsensus as mc

SHORT = 0.25  # s: 25 samples at 100 Hz, so the action sequences below reach the end of an episode


class TestDmEnvProtocolLevel(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return mc.env.load("example1", duration=SHORT, **{"network.delay_s": 0.02, "network.loss": 0.1})

    def make_action_sequence(self):
        for _ in range(60):  # past the end of an episode (a LAST, then a FIRST)
            yield self.make_action()


class TestDmEnvTorqueLevel(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """Torque level on a saturating motor: the action spec is bounded by the saturation."""

    def make_object_under_test(self):
        return mc.env.load("example1", level="torque", duration=SHORT, **{"plant.torque_saturation": 50.0})

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        spec = self.environment.action_spec()
        for _ in range(60):
            yield rng.uniform(spec.minimum, spec.maximum, size=spec.shape)

    def test_the_action_spec_is_the_saturation(self):
        spec = self.environment.action_spec()
        np.testing.assert_array_equal(spec.minimum, -50.0)
        np.testing.assert_array_equal(spec.maximum, 50.0)


def test_gymnasium_check_env_on_the_registered_id():
    env = gymnasium.make("mjconsensus/Example1-v0", duration=SHORT)
    assert isinstance(env.observation_space, gymnasium.spaces.Dict)
    assert all(isinstance(s, gymnasium.spaces.Box) for s in env.observation_space.values())
    assert isinstance(env.action_space, gymnasium.spaces.Box)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    # check_env warns where it finds something it dislikes; expected: u is unbounded at protocol
    # level (the contract: bounded only where the motor saturates), so not normalised either
    expected = ("infinity", "symmetric and normalized")
    others = [str(w.message) for w in caught if not any(e in str(w.message) for e in expected)]
    assert others == []
    env.close()


def test_gymnasium_seeded_resets_repeat_an_episode_with_noise():
    env = gymnasium.make("mjconsensus/Example1-v0", duration=SHORT, **{"sensing.noise_std": 1e-3})

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs["q_link"]]
        for _ in range(5):
            obs, *_ = env.step(np.zeros(5))
            out.append(obs["q_link"])
        return np.array(out)

    a, b, c = episode(1), episode(1), episode(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)  # the seed sets the noise draws


def test_pettingzoo_parallel_api_test():
    par = mc.env.parallel_env("example1", duration=SHORT, **{"network.delay_s": 0.02, "network.loss": 0.1})
    parallel_api_test(par, num_cycles=40)
    assert par.possible_agents == [f"arm_{i}" for i in range(1, 6)]


@pytest.mark.parametrize("make", [mc.env.load, mc.env.parallel_env])
def test_bad_keywords_are_one_line_errors(make):
    with pytest.raises(ValueError, match="level must be one of protocol, torque, got 'joint'"):
        make("example1", level="joint")
    with pytest.raises(ValueError, match="control_rate_hz must be a positive number"):
        make("example1", control_rate_hz=0)
    with pytest.raises(ValueError, match="the environments need robot arms"):
        make("example2")


def test_a_torque_over_the_limit_ends_the_episode_with_discount_0_and_a_reason():
    """Example 1's protocol asks for up to 2230 N m in its first seconds: with agent.torque_limit =
    100 N m the episode terminates (discount 0, the reason in one line) long before its end, and
    the last reward counts the spread then for every sample left."""
    env = mc.env.load("example1", duration=5.0, **{"agent.torque_limit": 100.0})
    policy = mc.env.PaperProtocol.of(env.core.scenario)
    ts, steps = env.reset(), 0
    while not ts.last():
        ts, steps = env.step(policy(ts.observation)), steps + 1
    assert ts.discount == 0.0 and steps < env.core.n_samples
    assert "exceeded the limit of 100 N m" in env.task.stop and "\n" not in env.task.stop
    left = env.core.n_samples - steps + 1
    spread = np.ptp(env.core.session.rows.qpos[env.core.session.steps_done][env.core.world.link_qpos])
    assert ts.reward == pytest.approx(-left * spread, rel=1e-12)
    # without the limit the same episode runs to its end (a truncation: discount 1)
    env = mc.env.load("example1", duration=5.0)
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts.observation))
    assert ts.discount == 1.0 and env.task.stop is None
