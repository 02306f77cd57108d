"""What a physical arm and a real network add (docs/robots.md): each effect's signature in the simulation.

Every test runs Example 1's arms in MuJoCo with one effect switched on through the scenario file's
dotted fields, and checks what that effect must do to the simulated physics or to what the
controller sees, with tolerances from the method (RK4's error, Simpson's rule, binomial and
chi-square bounds) or from rounding.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from ci_requirements import needs_native, require_native
from scipy.integrate import simpson

import mjconsensus as mc
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.memory import estimate_run_memory
from mjconsensus.simulation.mujoco_engine import simulate_mujoco
from mjconsensus.theory.protocols import state_feedback
from mjconsensus.theory.robot import linearising_torque, state_from_joints

EPS = np.finfo(float).eps


def arms(duration: float, **fields) -> mc.RobotScenario:
    """Example 1 for ``duration`` s with the given dotted fields (``plant__damping`` for ``plant.damping``)."""
    return mc.load("example1", duration=duration, fields={k.replace("__", "."): v for k, v in fields.items()})


def energies(world: ArmsWorld, joints: np.ndarray) -> np.ndarray:
    """MuJoCo's energy (potential + kinetic, all arms) at each ``(T, N, 4)`` joint sample."""
    m = world.model
    d = mujoco.MjData(m)
    flags = m.opt.enableflags
    m.opt.enableflags = flags | int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    out = np.empty(len(joints))
    try:
        for k, q in enumerate(joints):
            d.qpos[world.link_qpos], d.qvel[world.link_dof] = q[:, 0], q[:, 1]
            d.qpos[world.rotor_qpos], d.qvel[world.rotor_dof] = q[:, 2], q[:, 3]
            mujoco.mj_forward(m, d)
            out[k] = d.energy[0] + d.energy[1]
    finally:
        m.opt.enableflags = flags
    return out


def test_damping_dissipates_energy_at_the_rate_damping_times_velocity_squared():
    """Motor off: dE/dt = -b (dq_link^2 + dq_rotor^2), MuJoCo's energy against the integral."""
    b, dt, T = 0.3, 1e-3, 3.0
    sc = arms(T, plant__damping=b)
    world = ArmsWorld.for_scenario(sc)
    m, d = world.model, world.data
    world.set_joints(sc.q0)
    joints = [world.joints()]
    for _ in range(int(round(T / dt))):
        mujoco.mj_step(m, d)  # no callback installed: zero torque
        joints.append(world.joints())
    joints = np.array(joints)
    E = energies(world, joints)
    rate = b * (joints[:, :, 1] ** 2 + joints[:, :, 3] ** 2).sum(axis=1)
    dissipated = simpson(rate, dx=dt)
    # Simpson's error: T h^4 / 180 max|f''''| (f'''' from the samples' fourth differences); RK4's
    # own error at 1 ms is far below it. The energy lost is ~59 J, so the check is to ~1e-9.
    f4 = np.abs(np.diff(rate, 4)).max() / dt**4
    tol = 2 * T * dt**4 / 180 * f4 + 1e-9 * abs(dissipated)
    assert dissipated > 1.0  # the arms swing and lose a good part of their energy
    assert abs((E[0] - E[-1]) - dissipated) < tol
    without = arms(T)
    assert ArmsWorld.for_scenario(without).model.dof_damping.max() == 0  # and the ideal arm has none


def test_energy_balance_under_a_saturated_sample_and_hold_torque():
    """Held torque, no damping: each step's energy gain is tau_k (q_rotor(k+1) - q_rotor(k)), and |tau| <= 20."""
    sat = 20.0
    sc = arms(1.0, plant__torque_saturation=sat, controller__rate_hz=1000.0)
    tr, _ = simulate_mujoco(sc)
    assert tr.status == "completed"
    tau = tr.torques
    assert np.abs(tau).max() <= sat and tr.mujoco.peak_torque == sat  # the protocol asks for ~2000 N m
    world = tr.mujoco.world
    np.testing.assert_array_equal(world.model.actuator_ctrlrange[world.actuator], [[-sat, sat]] * 5)
    E = energies(world, tr.joints)
    work = (tau[:-1] * np.diff(tr.joints[:, :, 2], axis=0)).sum(axis=1)
    # RK4's local error per step at 1 ms, on energies of 660-690 J: well below 1e-9 J.
    np.testing.assert_allclose(np.diff(E), work, rtol=0, atol=1e-9)


def test_sampled_torque_is_constant_between_samples():
    sc = arms(0.5, controller__rate_hz=100.0)  # a sample every 10 steps
    tr, _ = simulate_mujoco(sc)
    blocks = tr.torques[:-1].reshape(50, 10, 5)
    assert np.all(blocks == blocks[:, :1])  # held: equal, not close
    assert np.all(np.abs(np.diff(blocks[:, 0], axis=0)).max(axis=1) > 0)  # and a new value at each sample
    # The held torque is the protocol's at the sample, applied from the joints sampled then.
    p = sc.arm_params
    cols = np.moveaxis(tr.joints[::10][:-1], -1, 0)
    x = state_from_joints(*cols, p)
    L = sc.schedule.laplacians()
    u = np.stack([state_feedback(x[s], L[tr.graph_index[10 * s]], sc.gains.K1, sc.gains.K2) for s in range(50)])
    np.testing.assert_allclose(blocks[:, 0], linearising_torque(*cols, u, p), rtol=1e-12, atol=1e-9)


def _replayed_inputs(sc, tr, period: int, delay: int, lost: np.ndarray | None = None):
    """``(rows, u, bound)``: u at each sample rebuilt from the recorded states by the network's model.

    At each sample every edge of that sample's graph carries ``K2 x_j``, which arrives ``delay``
    samples later unless ``lost[arrival, i, j]``; the protocol uses, on each edge of the active
    graph, the last message that has arrived on it. ``bound``: what evaluating the same sums of
    products in another order may change, ``32 eps`` times the sum of the magnitudes of every term
    (Higham's bound, a few eps per operation, over the ~16 operations of each term; x3 and x4 by
    their own terms, since q1 - q2 cancels).
    """
    n = sc.n_agents
    rows = np.arange(0, len(tr.times) - 1, period)
    x, q = tr.states[rows], tr.joints[rows]
    K1, K2 = np.asarray(sc.gains.K1), np.asarray(sc.gains.K2)
    xbar = x @ K2
    p = sc.arm_params
    size = np.stack(  # |terms| of each component of x
        [
            np.abs(q[..., 0]),
            np.abs(q[..., 1]),
            (np.abs(p.mgl * np.sin(q[..., 0])) + p.stiffness * (np.abs(q[..., 0]) + np.abs(q[..., 2])))
            / p.link_inertia,
            (np.abs(p.mgl * q[..., 1] * np.cos(q[..., 0])) + p.stiffness * (np.abs(q[..., 1]) + np.abs(q[..., 3])))
            / p.link_inertia,
        ],
        axis=-1,
    )
    W = [np.where(np.eye(n, dtype=bool), 0.0, np.asarray(g.weights, float)) for g in sc.schedule.graphs]
    last = np.full((n, n), np.nan)  # last[i, j]: the last K2 x_j that arrived at i on the edge j -> i
    u, bound = np.empty_like(xbar), np.empty_like(xbar)
    for s, row in enumerate(rows):
        if s >= delay:
            arrives = W[tr.graph_index[rows[s - delay]]] != 0  # the edges that were on when it was sent
            if lost is not None:
                arrives &= ~lost[s]
            last = np.where(arrives, xbar[s - delay][None, :], last)
        Wg = W[tr.graph_index[row]]
        used = (Wg != 0) & ~np.isnan(last)
        u[s] = x[s] @ K1 - np.where(used, Wg * (xbar[s][:, None] - last), 0.0).sum(axis=1)
        sizes = size[s] @ np.abs(K2)
        neighbours = np.where(used, np.abs(Wg) * (sizes[:, None] + sizes[None, :]), 0.0).sum(axis=1)
        bound[s] = 32 * EPS * (size[s] @ np.abs(K1) + neighbours)
    return rows, u, bound


@pytest.mark.parametrize("rate_hz", [0.0, 200.0])
def test_network_delay_shifts_a_neighbours_message_by_exactly_the_delay(rate_hz):
    """u_i uses the K2 x_j sent `delay` samples earlier on an edge that was on then, the last such one:
    checked against the recorded states, sample by sample, across the switches of 0.4 s."""
    delay_samples = 7
    step_s = 1e-3 if rate_hz == 0 else 1 / rate_hz
    sc = arms(0.4, controller__rate_hz=rate_hz, network__delay_s=delay_samples * step_s)
    tr, _ = simulate_mujoco(sc)
    period = 1 if rate_hz == 0 else int(round(1 / (rate_hz * sc.dt)))
    rows, expected, bound = _replayed_inputs(sc, tr, period, delay_samples)
    assert np.all(np.abs(tr.inputs[rows] - expected) <= bound)


def test_actuation_delay_applies_each_sample_that_much_later():
    sc = arms(0.3, controller__rate_hz=100.0, controller__delay_s=0.03)  # three samples
    tr, _ = simulate_mujoco(sc)
    ideal, _ = simulate_mujoco(arms(0.3, controller__rate_hz=100.0))
    assert np.all(tr.torques[:30] == 0)  # nothing computed has arrived yet
    # While the arms coast (zero torque) the delayed run differs; the torque applied at sample s
    # is the one computed from the joints at sample s - 3.
    p, L = sc.arm_params, sc.schedule.laplacians()
    for s in range(3, 30):
        q = np.moveaxis(tr.joints[10 * (s - 3)], -1, 0)
        u = state_feedback(state_from_joints(*q, p), L[tr.graph_index[10 * (s - 3)]], sc.gains.K1, sc.gains.K2)
        np.testing.assert_allclose(tr.torques[10 * s], linearising_torque(*q, u, p), rtol=1e-12, atol=1e-9)
    assert np.abs(ideal.torques[:30]).max() > 1


def test_realised_loss_matches_the_probability_within_a_binomial_bound():
    loss = 0.2
    sc = arms(2.0, network__loss=loss, network__seed=11)
    tr, _ = simulate_mujoco(sc)
    n, lost = tr.mujoco.messages_sent, tr.mujoco.messages_lost
    assert n == 3 * 2000  # the three edges of the active graph, one message each per step taken
    assert abs(lost - n * loss) <= 5 * math.sqrt(n * loss * (1 - loss))  # 5 sigma
    s = mc.summary(mc.run(sc))
    assert s["messages_lost_fraction"] == pytest.approx(lost / n) and s["seeds"] == {"network": 11}


@pytest.mark.parametrize("controller", ["python", "native"])
def test_the_row_recorded_after_the_last_step_counts_for_nothing(controller):
    """The torque, u and y at t = T are recorded, but no step applies them: they add no message and no peak."""
    if controller == "native":
        require_native()
    sc = arms(0.3, controller__rate_hz=100.0, network__loss=0.2)  # 30 samples; the torque still rises at T
    tr, _ = simulate_mujoco(sc, controller=controller)
    applied = np.abs(tr.torques[:-1]).max()  # held within each step: every stage applies the recorded row
    assert np.abs(tr.torques[-1]).max() > applied  # so counting the last row would show
    assert tr.mujoco.peak_torque == applied
    assert tr.mujoco.messages_sent == 3 * 30  # three edges on at each sample


@pytest.mark.parametrize("delay", [0, 3])
def test_each_edge_uses_the_last_message_that_arrived_on_it(delay):
    """Half the messages lost: u rebuilt from the recorded states and the seeded loss draws, sample by sample."""
    from mjconsensus.simulation.control_plan import ControlPlan, Draws

    sc = arms(0.35, network__loss=0.5, network__seed=4, network__delay_s=delay * 1e-3)
    tr, _ = simulate_mujoco(sc)
    plan = ControlPlan.from_scenario(sc, sc.dt)
    samples = len(tr.times) - 1
    drawn = Draws(plan).take(0, samples)[1]  # (samples, union edges), the controllers' own draws
    lost = np.zeros((samples, 5, 5), dtype=bool)
    lost[:, plan.edges[:, 0], plan.edges[:, 1]] = drawn
    rows, expected, bound = _replayed_inputs(sc, tr, 1, delay, lost)
    assert np.all(np.abs(tr.inputs[rows] - expected) <= bound)
    # Counted on the edges that were on when each message was sent, as it arrives.
    due = [plan.graph_edges[g].edge for g in tr.graph_index[: samples - delay]]
    assert tr.mujoco.messages_sent == sum(len(e) for e in due)
    assert tr.mujoco.messages_lost == sum(int(drawn[s + delay, e].sum()) for s, e in enumerate(due))


def test_a_network_that_loses_every_message_leaves_each_arm_alone():
    sc = arms(0.3, network__loss=1.0)
    tr, _ = simulate_mujoco(sc)
    np.testing.assert_allclose(tr.inputs, tr.states @ sc.gains.K1, rtol=0, atol=1e-9)  # no coupling term
    assert tr.mujoco.messages_lost == tr.mujoco.messages_sent > 0


def test_measurement_noise_has_the_requested_standard_deviation():
    std = 0.01
    sc = arms(2.0, sensing__noise_std=std, sensing__seed=5)
    tr, _ = simulate_mujoco(sc)
    e = (tr.measured - tr.joints[:, :, 0]).ravel()  # one draw per arm and step
    n = e.size
    assert abs(e.mean()) < 5 * std / math.sqrt(n)
    assert abs(e.std() / std - 1) < 5 / math.sqrt(2 * n)  # the sample std's own spread, 5 sigma
    again, _ = simulate_mujoco(sc)
    np.testing.assert_array_equal(again.measured, tr.measured)  # seeded


def test_quantised_angles_are_multiples_of_the_encoder_step():
    counts = 1024
    step = 2 * np.pi / counts
    for measure in ("joints", "link_angle"):
        extra = {"observer__roots": [-8.0, -10.0, -12.0, -14.0]} if measure == "link_angle" else {}
        sc = arms(0.5, sensing__encoder_counts=counts, sensing__measure=measure, **extra)
        tr, _ = simulate_mujoco(sc)
        k = tr.measured / step
        np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-9)
        assert np.abs(tr.measured - tr.joints[:, :, 0]).max() <= step / 2 * (1 + 1e-9)
        assert len(np.unique(np.round(k))) > 10


def test_neutral_settings_reproduce_the_ideal_run():
    base, _ = simulate_mujoco(arms(2.0))
    neutral = arms(
        2.0,
        sensing__noise_std=0.0,
        sensing__encoder_counts=0,
        controller__rate_hz=0.0,
        controller__delay_s=0.0,
        network__delay_s=0.0,
        network__loss=0.0,
        plant__damping=0.0,
        plant__frictionloss=0.0,
        plant__armature=0.0,
        plant__torque_saturation=math.inf,
        plant__mismatch=0.0,
    )
    tr, _ = simulate_mujoco(neutral)
    np.testing.assert_array_equal(tr.joints, base.joints)
    # A motor range above every torque asked for changes the model (ctrllimited), not the run.
    wide, _ = simulate_mujoco(arms(2.0, plant__torque_saturation=1e6))
    assert wide.mujoco.world.model.actuator_ctrllimited[0]
    np.testing.assert_array_equal(wide.joints, base.joints)
    # And the ideal run is still today's: the exact reference to RK4's error at 1 ms.
    ref = mc.run(arms(2.0), engine="reference").trajectory
    assert np.abs(tr.joints - ref.joints).max() < 1e-8


def test_mismatch_changes_the_simulated_arms_only_and_is_seeded():
    sc = arms(0.2, plant__mismatch=0.05, plant__seed=3)
    nominal, plant = sc.arm_params, sc.plant_params
    for name in ("mass", "com_length", "link_inertia", "rotor_inertia", "stiffness"):
        rel = getattr(plant, name) / getattr(nominal, name) - 1
        assert np.all(np.abs(rel) <= 0.05) and np.all(rel != 0)
    assert np.all(plant.link_inertia >= plant.mass * plant.com_length**2)
    assert plant.gravity.tolist() == nominal.gravity.tolist()
    world = ArmsWorld.for_scenario(sc)
    m = world.model
    links = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"arm_{i}/link") for i in range(1, 6)]
    np.testing.assert_allclose(m.body_mass[links], plant.mass, rtol=1e-12)
    again = arms(0.2, plant__mismatch=0.05, plant__seed=3)
    assert again.simulated_arms == sc.simulated_arms
    assert arms(0.2, plant__mismatch=0.05, plant__seed=4).simulated_arms != sc.simulated_arms
    # The controller keeps the nominal model: the torque at t = 0 is the ideal run's.
    tr, _ = simulate_mujoco(sc)
    ideal, _ = simulate_mujoco(arms(0.2))
    np.testing.assert_allclose(tr.torques[0], ideal.torques[0], rtol=1e-13)
    assert np.abs(tr.joints[-1] - ideal.joints[-1]).max() > 1e-4


def test_unequal_arms_each_with_its_own_controller_model_still_agree():
    """Each controller knows its own arm exactly, so each x_i obeys the chain: Theorem 1 still holds."""
    sc = mc.load(
        "example1",
        duration=60.0,
        fields={"agent.mass": [1.5, 1.2, 1.0, 1.4, 1.1], "agent.stiffness": [2.5, 3.0, 2.0, 2.8, 2.2]},
    )
    tr, _ = simulate_mujoco(sc)
    ref = mc.run(sc, engine="reference").trajectory  # the reference handles unequal arms exactly
    assert np.ptp(tr.joints[-1, :, 0]) < 1e-6
    assert np.abs(tr.joints - ref.joints).max() < 1e-5
    p = sc.arm_params
    np.testing.assert_allclose(
        tr.joints[-1, :, 2], tr.joints[-1, :, 0] + p.mgl * np.sin(tr.joints[-1, :, 0]) / p.stiffness, atol=1e-6
    )


def _everything(duration: float, continuous: bool) -> mc.RobotScenario:
    fields = {
        "sensing.measure": "link_angle",
        "observer.roots": [-8.0, -10.0, -12.0, -14.0],
        "sensing.noise_std": 1e-4,
        "sensing.encoder_counts": 65536,
        "network.delay_s": 0.002 if continuous else 0.004,
        "network.loss": 0.05,
        "plant.damping": 0.01,
        "plant.frictionloss": 0.01,
        "plant.armature": 0.01,
        "plant.torque_saturation": 300.0,
        "plant.mismatch": 0.05,
        "agent.link_inertia": [1.0, 1.1, 1.0, 1.2, 1.0],
    }
    if not continuous:
        fields.update({"controller.rate_hz": 500.0, "controller.delay_s": 0.002})
    return mc.load("example1", duration=duration, fields=fields)


OBSERVER = {"sensing.measure": "link_angle", "observer.roots": [-4.0, -5.0, -6.0, -7.0]}  # output_feedback.toml's
EQUIVALENCE_CASES = {  # each effect alone, then the combinations where the controllers' code paths meet
    "ideal": {},
    "observer": OBSERVER,  # with an ideal network: examples/robots/output_feedback.toml
    "observer-noise-quantised": {**OBSERVER, "sensing.noise_std": 1e-3, "sensing.encoder_counts": 4096},
    "joint-noise": {"sensing.noise_std": 1e-3},  # four channels per arm: C reads noise + 4 i
    "joint-quantisation": {"sensing.encoder_counts": 1024},  # link and rotor angles
    "sampling": {"controller.rate_hz": 500.0},  # ideal network
    "actuation-delay": {"controller.rate_hz": 500.0, "controller.delay_s": 0.004},
    "network-delay": {"network.delay_s": 0.003},  # joint sensing
    "network-loss": {"network.loss": 0.2},
    "sampled-network": {"controller.rate_hz": 500.0, "network.delay_s": 0.004, "network.loss": 0.2},
    "plant": {"plant.damping": 0.05, "plant.frictionloss": 0.05, "plant.armature": 0.05, "plant.mismatch": 0.05},
    "saturation": {"plant.torque_saturation": 300.0},
}


def _equivalence_case(name: str, duration: float) -> mc.RobotScenario:
    if name in ("everything-every-stage", "everything-sampled"):
        return _everything(duration, name == "everything-every-stage")
    return mc.load("example1", duration=duration, fields=EQUIVALENCE_CASES[name])


@needs_native
@pytest.mark.parametrize("case", [*EQUIVALENCE_CASES, "everything-every-stage", "everything-sampled"])
def test_both_controllers_give_the_same_run(case):
    """The same plan and draws through the Python and the C controller: the same run to rounding.

    Bound: one evaluation's rounding of the same sums of products in another order, ``32 eps``
    of the largest value (a few eps per operation over the ~16 of each term, as in
    :func:`_replayed_inputs`). A step's rounding does not build up over the run: 0.35 s is short
    against the closed loop's time constants (the chain's poles at -1, the observer's at -4 to -7),
    and each step's torque is computed afresh from the state. Seen: at most 2.3 eps (saturation)."""
    sc = _equivalence_case(case, 0.35)  # crosses three switches
    world = ArmsWorld.for_scenario(sc)
    fast, wf = simulate_mujoco(sc, controller="native", world=world)
    slow, ws = simulate_mujoco(sc, controller="python", world=world)
    assert fast.mujoco.controller == "native" and slow.mujoco.controller == "python"
    assert fast.status == slow.status == "completed" and wf == ws
    np.testing.assert_array_equal(fast.graph_index, slow.graph_index)
    for name in ("joints", "estimates", "torques", "inputs", "measured"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert np.abs(a - b).max() <= 32 * EPS * max(1.0, np.abs(b).max()), name
    for key in ("messages_sent", "messages_lost"):
        assert getattr(fast.mujoco, key) == getattr(slow.mujoco, key)
    assert fast.mujoco.peak_torque == pytest.approx(slow.mujoco.peak_torque, rel=1e-12)


def test_reference_engine_refuses_effects_with_the_field_named():
    sc = arms(1.0, network__delay_s=0.002)
    with pytest.raises(
        ValueError, match=r"^scenario '\w+': network\.delay_s: the reference engine simulates the ideal arms only"
    ):
        mc.run(sc, engine="reference")
    with pytest.raises(
        mc.ScenarioError, match=r"plant\.damping \(overridden\): the reference engine simulates the ideal arms only"
    ):
        mc.load("example1", fields={"engine": "reference", "plant.damping": 0.1})


def test_draws_are_the_same_however_a_run_is_chunked():
    """Both controllers and every chunking read the same draw for each sample (the first one twice)."""
    from mjconsensus.simulation.control_plan import ControlPlan, Draws

    sc = arms(0.1, sensing__noise_std=0.1, network__loss=0.3)
    plan = ControlPlan.from_scenario(sc, sc.dt)
    whole = Draws(plan).take(0, 100)
    parts = Draws(plan)
    first = parts.take(0, 1)  # the initial estimate's sample, then the run from sample 0
    pieces = [parts.take(a, b) for a, b in ((0, 30), (30, 31), (31, 97), (97, 97), (98, 100))]
    for k in (0, 1):
        np.testing.assert_array_equal(first[k], whole[k][:1])
        np.testing.assert_array_equal(np.concatenate([p[k] for p in pieces]), np.delete(whole[k], 97, axis=0))
    assert whole[1].mean() == pytest.approx(0.3, abs=0.1)
    with pytest.raises(ValueError, match="draws before 98 are gone"):
        parts.take(50, 60)


@pytest.mark.parametrize("controller", ["python", "native"])
def test_a_delay_longer_than_the_run_costs_what_the_run_can_use(controller):
    """Nothing sent arrives within 0.1 s, so the buffers hold the run's 101 samples, not 1e10."""
    from mjconsensus.simulation.control_plan import ControlPlan

    if controller == "native":
        require_native()
    sc = arms(0.1, network__delay_s=1e7, controller__delay_s=1e6)
    plan = ControlPlan.from_scenario(sc, sc.dt, steps=100)
    assert plan.network_delay == plan.actuation_delay == 101
    tr, _ = simulate_mujoco(sc, controller=controller)
    assert tr.status == "completed" and tr.mujoco.messages_sent == 0
    assert np.all(tr.torques == 0)  # no torque computed has arrived
    need = estimate_run_memory(sc, "mujoco")
    assert need.other["network delay"] == 102 * 6 * 8 and need.other["actuation delay"] == 102 * 10 * 8
