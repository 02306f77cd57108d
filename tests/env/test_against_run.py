"""The paper's protocol as a policy through the environments reproduces mc.run of the same scenario
at the same controller rate (the same physics and draws, not a re-implementation); each PettingZoo
agent sees nothing of an arm that is not its in-neighbour."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mjconsensus as mc

ROBOTS = Path(__file__).resolve().parents[2] / "examples" / "robots"
DURATION = 3.0  # s: 300 samples at 100 Hz, through the arms' whirl (spread about 30 rad)
# The same formulas on the same numbers: what differs is the summation order of the coupling
# (rounding, ~1e-16 per sample, grown by the transient); 1e-8 rad is the bound.
TOL_RAD = 1e-8
EFFECTS = {
    "network.delay_s": 0.02,
    "network.loss": 0.2,
    "controller.delay_s": 0.01,
    "sensing.noise_std": 1e-3,
    "sensing.encoder_counts": 4096,
    "plant.torque_saturation": 500.0,
}
CASES = {
    "ideal": ("example1", {}),
    "delay_loss_noise_saturation": ("example1", EFFECTS),
    "observer_delay_loss": (
        str(ROBOTS / "output_feedback.toml"),
        {"network.delay_s": 0.02, "network.loss": 0.2, "sensing.noise_std": 1e-4},
    ),
}


def _run_link_angles(sc, period: int) -> np.ndarray:
    res = mc.run(sc)
    assert res.trajectory.status == "completed"
    return res.trajectory.joints[::period, :, 0]


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_protocol_through_dm_env_is_mc_run(case):
    name, fields = CASES[case]
    env = mc.env.load(name, duration=DURATION, **fields)
    sc, core = env.core.scenario, env.core
    assert sc.controller.rate_hz == 100
    policy = mc.env.PaperProtocol.of(sc)
    ts = env.reset()
    q = [core.true_link_angles()]
    while not ts.last():
        ts = env.step(policy(ts.observation))
        q.append(core.true_link_angles())
    assert ts.discount == 1.0 and len(q) == core.n_samples + 1  # the whole episode, truncated at its end
    expected = _run_link_angles(sc, core.period)
    assert expected.shape == np.shape(q)
    err = np.abs(np.array(q) - expected).max()
    assert err <= TOL_RAD, f"{case}: max |q_env - q_run| = {err:.3g} rad"
    assert np.ptp(expected[-1]) > 1.0  # still far apart at 3 s: the comparison is through the transient
    if fields:
        assert core.messages_lost > 0  # the loss draws were taken (and matched)


def test_the_protocol_agent_by_agent_through_pettingzoo_is_mc_run():
    name, fields = CASES["delay_loss_noise_saturation"]
    par = mc.env.parallel_env(name, duration=DURATION, **fields)
    core = par.core
    policy = mc.env.PaperProtocol.of(core.scenario)
    obs, _ = par.reset()
    q = [core.true_link_angles()]
    while par.agents:
        obs, *_ = par.step({a: policy.agent(o) for a, o in obs.items()})
        q.append(core.true_link_angles())
    expected = _run_link_angles(core.scenario, core.period)
    assert np.abs(np.array(q) - expected).max() <= TOL_RAD


def test_a_different_protocol_gives_a_different_run():
    """The comparison above can fail: other gains through the environment are not mc.run's."""
    env = mc.env.load("example1", duration=1.0)
    sc = env.core.scenario
    policy = mc.env.PaperProtocol(sc.gains.K1 * 1.01, sc.gains.K2)
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts.observation))
    expected = _run_link_angles(sc, env.core.period)[-1]
    assert np.abs(env.core.true_link_angles() - expected).max() > 1e-4


def _in_neighbours(par, i: int) -> set[int]:
    c = par.core
    return set(np.flatnonzero(c.weights[c.graph][i]))


@pytest.mark.parametrize("delay", [0.0, 0.02])
def test_an_agent_sees_nothing_of_an_arm_that_is_not_its_in_neighbour(delay):
    """Two copies step the same actions; in one, arm k's state is perturbed. An agent whose
    in-neighbours (in the active graph) exclude k observes exactly the same; an in-neighbour of k
    observes the change (so the comparison can fail)."""
    fields = {"network.delay_s": delay}
    a, b = (mc.env.parallel_env("example1", duration=1.0, **fields) for _ in range(2))
    policy = mc.env.PaperProtocol.of(a.core.scenario)
    obs_a, _ = a.reset()
    b.reset()
    seen_unaffected = seen_affected = 0
    for step in range(40):
        actions = {ag: policy.agent(o) for ag, o in obs_a.items()}
        if step == 10:  # perturb arm k's link in copy b only; physics does not couple the arms
            k = 2
            w = b.core.world
            w.data.qpos[w.link_qpos[k]] += 0.3
        obs_a, *_ = a.step(actions)
        obs_b, *_ = b.step(actions)
        if step < 10:
            continue
        for i in range(5):
            if i == 2:
                continue
            agent = f"arm_{i + 1}"
            same = all(np.array_equal(obs_a[agent][key], obs_b[agent][key]) for key in obs_a[agent])
            hears_k = k in _in_neighbours(a, i) and bool(a.core.inbox_valid[i, k])
            # a message k sent after the perturbation (samples 11..) has arrived on edge i <- k
            now, lag, c = a.core.sample, round(delay * 100), a.core
            received_since = any(c.weights[c.sample_graph[s]][i, k] != 0 for s in range(11, now - lag + 1))
            if not hears_k:
                assert same, f"step {step}: {agent} saw something of arm {k + 1}, not its in-neighbour"
                seen_unaffected += 1
            elif received_since:
                assert not same, f"step {step}: {agent} hears arm {k + 1} but saw no change"
                seen_affected += 1
    assert seen_unaffected > 0 and seen_affected > 0
