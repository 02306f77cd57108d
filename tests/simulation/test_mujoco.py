"""The MuJoCo demo of Example 1: the plant is the paper's plant, and consensus is reached."""

import warnings

import mujoco
import numpy as np
import pytest

from mjconsensus.scenarios import examples as scenarios
from mjconsensus.simulation import reference
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.mujoco_engine import control_callback, simulate_mujoco
from mjconsensus.theory.robot import RobotParams, static_rotor_angle

# One xdist worker for the whole module: its module fixture (a full-length run) is computed once.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("example1_mujoco_runs")]


@pytest.fixture(scope="module")
def example1_runs():
    """One full-length MuJoCo run of Example 1 at dt = 1 ms and the exact reference."""
    sc = scenarios.example1()
    traj, warnings = simulate_mujoco(sc)
    return sc, traj, warnings, reference.simulate(sc)


def test_parameters_read_back_from_compiled_model():
    p = RobotParams(mass=1.3, gravity=9.7, rotor_inertia=2.1, link_inertia=1.4, com_length=0.7, stiffness=3.3)
    w = ArmsWorld.create(p, 3)
    m, d = w.model, w.data
    rng = np.random.default_rng(0)
    q = rng.uniform(-3, 3, size=(3, 4))
    w.set_joints(q)
    np.testing.assert_array_equal(w.joints(), q)  # the named readouts, arm 1 first
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    # Mass matrix: diagonal I for links, J for rotors, no coupling (coaxial hinges on a fixed base).
    expected = np.zeros((m.nv, m.nv))
    expected[w.link_dof, w.link_dof] = p.link_inertia
    expected[w.rotor_dof, w.rotor_dof] = p.rotor_inertia
    np.testing.assert_allclose(M, expected, atol=1e-12)
    # Gravity: qfrc_bias holds +M g L sin(q_link) on the link (no velocity terms for a hinge
    # about a fixed axis), nothing on the rotor.
    np.testing.assert_allclose(d.qfrc_bias[w.link_dof], p.mass * p.gravity * p.com_length * np.sin(q[:, 0]), atol=1e-12)
    np.testing.assert_allclose(d.qfrc_bias[w.rotor_dof], 0, atol=1e-12)
    # Spring: -k (q1 - q2) on the link, +k (q1 - q2) on the rotor.
    spring = p.stiffness * (q[:, 0] - q[:, 2])
    np.testing.assert_allclose(d.qfrc_passive[w.link_dof], -spring, atol=1e-12)
    np.testing.assert_allclose(d.qfrc_passive[w.rotor_dof], spring, atol=1e-12)
    # Motor: unit gear on the rotor.
    d.ctrl[w.actuator] = np.arange(1, 4)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qfrc_actuator[w.rotor_dof], np.arange(1, 4), atol=1e-12)
    np.testing.assert_allclose(d.qfrc_actuator[w.link_dof], 0, atol=1e-12)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.allclose(m.opt.gravity, (0, 0, -p.gravity))


def test_arm_names_prefixed_per_arm():
    w = ArmsWorld.create(RobotParams(), 5)
    names = [mujoco.mj_id2name(w.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(w.model.njnt)]
    assert sorted(names) == sorted(f"arm_{i}/{j}" for i in range(1, 6) for j in ("link", "rotor"))
    assert w.model.ntendon == 5 and w.model.nu == 5


def test_final_joint_agreement(example1_runs):
    sc, traj, warnings, _ = example1_runs
    q_link, dq_link, q_rotor, dq_rotor = traj.joints[-1].T
    assert traj.status == "completed"
    assert np.ptp(q_link) < 1e-6
    assert np.ptp(q_rotor) < 1e-6
    assert np.max(np.abs(dq_link)) < 1e-6 and np.max(np.abs(dq_rotor)) < 1e-6
    # Static equilibrium of the flexible joint.
    np.testing.assert_allclose(q_rotor, static_rotor_angle(q_link, sc.params), atol=1e-6)
    assert all(v == 0 for v in warnings.values())


def test_mujoco_matches_reference(example1_runs):
    _, traj, _, ref = example1_runs
    # RK4 at 1 ms: global error O(dt^4) ~ 1e-10 here; the requirement is 1e-5 rad.
    err = np.abs(traj.joints - ref.joints)
    assert err[-1, :, [0, 2]].max() < 1e-5
    assert err[:, :, [0, 2]].max() < 1e-5


def test_rk4_converges_at_fourth_order():
    """Halving dt divides the MuJoCo-vs-exact error by about 2^4 = 16."""
    sc = scenarios.example1(duration=2.0)
    errs = []
    for dt in (0.01, 0.005):
        traj, _ = simulate_mujoco(sc, dt=dt)
        ref = reference.simulate(sc, dt=dt)
        errs.append(np.abs(traj.joints[-1] - ref.joints[-1]).max())
    assert 10 < errs[0] / errs[1] < 24


def test_graph_switches_on_step_count():
    sc = scenarios.example1(duration=0.5)
    traj, _ = simulate_mujoco(sc)
    # sigma(t) = mod(10 t, 3) + 1: G1 on steps 0..99, G2 on 100..199, G3 on 200..299, G1 ...;
    # the last sample, t = 0.5 s, is itself a switch: to G3, sigma(0.5).
    expected = (np.arange(len(traj.times)) // 100) % 3
    assert expected[-1] == 2
    np.testing.assert_array_equal(traj.graph_index, expected)


def test_callback_removed_after_run_and_after_failure():
    sc = scenarios.example1(duration=0.05)
    simulate_mujoco(sc)
    assert mujoco.get_mjcb_control() is None

    def boom(done, total):
        raise RuntimeError("progress hook failed")

    with pytest.raises(RuntimeError, match="progress hook failed"):
        simulate_mujoco(sc, progress=boom)
    assert mujoco.get_mjcb_control() is None

    with pytest.raises(ZeroDivisionError):
        with control_callback(lambda m, d: None):
            assert mujoco.get_mjcb_control() is not None
            1 / 0  # noqa: B018
    assert mujoco.get_mjcb_control() is None


def test_deterministic():
    sc = scenarios.example1(duration=0.5)
    a, _ = simulate_mujoco(sc)
    b, _ = simulate_mujoco(sc)
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.torques, b.torques)


def test_torque_limit_stops_run():
    from dataclasses import replace

    sc = replace(scenarios.example1(duration=1.0), torque_limit=1.0)
    traj, _ = simulate_mujoco(sc)
    assert traj.status == "diverged"
    assert "exceeded the limit" in traj.message
    assert len(traj.times) < 1001
    assert mujoco.get_mjcb_control() is None


@pytest.mark.parametrize("engine", ["mujoco", "reference"])
def test_last_sample_uses_the_graph_that_starts_there(engine):
    """A run ending on a switch: its last input and torque are the next step's, under sigma(t_end)."""

    def run(duration):
        sc = scenarios.example1(duration=duration)
        return simulate_mujoco(sc)[0] if engine == "mujoco" else reference.simulate(sc)

    short, long = run(1.0), run(1.2)
    assert short.graph_index[-1] == 1  # sigma(1.0) = mod(10, 3) + 1 = 2, not G1 of the step before
    assert short.graph_index[-1] == long.graph_index[1000]
    np.testing.assert_array_equal(short.inputs[-1], long.inputs[1000])
    np.testing.assert_array_equal(short.torques[-1], long.torques[1000])


def test_mujoco_warning_texts_go_into_the_message_not_the_log(caplog):
    """dm_control logs MuJoCo's warnings through absl; during a run they are ours to report."""
    from dataclasses import replace

    before = mujoco.get_mju_user_warning()
    q0 = scenarios.example1().q0.copy()
    q0[0, 1] = 1e300  # the first step overflows: BADQVEL
    with np.errstate(over="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("error")  # the texts are in the message: none is warned about again
        traj, _ = simulate_mujoco(replace(scenarios.example1(duration=0.1), q0=q0))
    assert traj.status == "diverged"
    assert "MuJoCo warned BADQVEL" in traj.message and "QVEL" in traj.message.split("(", 1)[1]  # MuJoCo's text
    assert not [r for r in caplog.records if "QVEL" in r.getMessage()]
    assert mujoco.get_mju_user_warning() is before


def test_a_mujoco_warning_that_does_not_stop_the_run_becomes_a_python_warning():
    def progress(done, total):  # stands in for MuJoCo sending a warning during the run
        if done == 100:
            mujoco.get_mju_user_warning()("Pre-allocated constraint buffer is full.")

    with pytest.warns(RuntimeWarning, match="MuJoCo: Pre-allocated constraint buffer is full"):
        traj, _ = simulate_mujoco(scenarios.example1(duration=0.3), progress=progress)
    assert traj.status == "completed"


def test_the_loaders_inertia_floor_keeps_mujoco_clear_of_its_inertia_warning():
    """mj_factorI warns INERTIA when a pivot of the mass matrix is below mjMINVAL; the rotor's pivot
    is J, computed with rounding: at J = mjMINVAL it comes out below and warns, at the loader's
    floor (MIN_INERTIA) it does not, and it is J to a relative 1e-5."""
    from mjconsensus.theory.robot import MIN_INERTIA

    assert MIN_INERTIA == 1000 * mujoco.mjMINVAL
    for J, warns in ((mujoco.mjMINVAL, True), (MIN_INERTIA, False)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            w = ArmsWorld.create(RobotParams(rotor_inertia=J), 2)  # MjSpec.compile warns as MuJoCo does
        assert any("Inertia matrix is too close to singular" in str(c.message) for c in caught) == warns, J
        mujoco.mj_forward(w.model, w.data)
        assert (w.data.warning[mujoco.mjtWarning.mjWARN_INERTIA].number > 0) == warns, J
    pivots = w.data.qLD[w.model.dof_Madr[w.rotor_dof]]
    np.testing.assert_allclose(pivots, MIN_INERTIA, rtol=1e-5)


def test_mujoco_warning_texts_are_named_by_arm():
    """MuJoCo numbers DOFs and actuators from 0 in its own order; messages name arms 1..N."""
    from mjconsensus.scenarios.examples import example1
    from mjconsensus.simulation.arms_world import ArmsWorld
    from mjconsensus.simulation.mujoco_engine import in_arm_numbering

    sc = example1()
    world = ArmsWorld.create(sc.params, 3)
    for i in range(3):
        act, link, rotor = int(world.actuator[i]), int(world.link_dof[i]), int(world.rotor_dof[i])
        text = f"Nan, Inf or huge value in CTRL at ACTUATOR {act}. The simulation is unstable."
        assert f"at the motor of arm {i + 1} (MuJoCo's ACTUATOR {act})." in in_arm_numbering(text, world)
        assert f"the link hinge of arm {i + 1} (MuJoCo's DOF {link})" in in_arm_numbering(f"QACC at DOF {link}.", world)
        assert f"the rotor hinge of arm {i + 1}" in in_arm_numbering(f"QVEL at DOF {rotor}.", world)
    assert in_arm_numbering("at DOF 17.", world) == "at DOF 17."  # not a DOF of this world: left alone
