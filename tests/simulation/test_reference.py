"""The exact reference: independence of dt, recorded inputs, and Example 1 against the
nonlinear equations of motion integrated by DOP853."""

from __future__ import annotations

import numpy as np
import pytest
from robot_formulas import printed_torque

from mjconsensus.scenarios.examples import example1, example2, example3
from mjconsensus.simulation import reference
from mjconsensus.theory.protocols import state_feedback

EPS = np.finfo(float).eps


def test_example1_reference_agrees_with_nonlinear_ode():
    """The exact linear reference mapped to joints is the limit of the DOP853 solutions
    of the equations of motion as rtol, atol -> 0.

    DOP853's global error scales with its tolerance (the runs below show it), so the
    error of the rtol = atol = 1e-11 run is estimated by its distance to a 1e-13 run, whose
    own error is a hundred times smaller. The reference must be within twice that estimate
    (plus its own rounding), and the 1e-13 run must be closer still.
    """
    sc = example1(duration=5.0)
    tr = reference.simulate(sc, dt=0.1)  # samples at the switch instants
    t11, q11 = reference.simulate_robot_ode(sc, rtol=1e-11, atol=1e-11)
    t13, q13 = reference.simulate_robot_ode(sc, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(t11, tr.times, atol=1e-12)
    np.testing.assert_array_equal(t11, t13)
    estimate = np.abs(q11 - q13).max()
    rounding = 1e3 * EPS * np.abs(tr.joints).max()  # 50 exact steps of a 20-dim linear map
    err11 = np.abs(tr.joints - q11).max()
    err13 = np.abs(tr.joints - q13).max()
    assert estimate < 1e-11 * 1e4 * np.abs(q11).max()  # the solver did reach its tolerance
    assert err11 <= 2 * estimate + rounding
    assert err13 <= 0.1 * err11 + rounding
    # the motion is not trivial: the links travel and agree only later
    assert np.ptp(tr.joints[:, :, 0]) > 1.0


def test_ode_with_printed_torque_departs_from_reference(monkeypatch):
    """The same comparison fails with the printed eq. robotcontrol."""
    sc = example1(duration=1.0)
    tr = reference.simulate(sc, dt=0.1)
    monkeypatch.setattr(reference, "linearising_torque", printed_torque)
    _, q = reference.simulate_robot_ode(sc, rtol=1e-9, atol=1e-9)
    assert np.abs(tr.joints - q).max() > 1.0


@pytest.mark.parametrize("factory, dts", [(example1, (0.1, 0.02, 1e-3)), (example2, (0.1, 0.05, 0.01))])
def test_reference_is_exact_at_any_dt_dividing_the_dwell(factory, dts):
    sc = factory()
    runs = [reference.simulate(sc, duration=3.0, dt=dt) for dt in dts]
    coarse = runs[0]
    for dt, tr in zip(dts[1:], runs[1:]):
        stride = int(round(dts[0] / dt))
        np.testing.assert_allclose(tr.times[::stride], coarse.times, atol=1e-9)
        scale = np.abs(tr.states).max()
        n = len(tr.times)
        # one rounding per step, a few eps of |v| each, against exact agreement
        np.testing.assert_allclose(tr.states[::stride], coarse.states, rtol=0, atol=64 * n * EPS * scale)
        if tr.estimates is not None:
            np.testing.assert_allclose(tr.estimates[::stride], coarse.estimates, rtol=0, atol=64 * n * EPS * scale)


def test_reference_rejects_dt_off_the_switch_grid():
    with pytest.raises(ValueError, match="not a multiple of dt"):
        reference.simulate(example1(), duration=0.9, dt=0.03)
    with pytest.raises(ValueError, match="whole number of steps"):
        reference.simulate(example1(), duration=1.05, dt=0.1)


def test_recorded_inputs_and_graph_index():
    sc = example1(duration=1.0, dt=0.05)
    tr = reference.simulate(sc)
    assert tr.states.shape == (21, 5, 4) and tr.inputs.shape == (21, 5) and tr.joints.shape == (21, 5, 4)
    np.testing.assert_array_equal(tr.graph_index[:-1], (np.arange(20) // 2) % 3)
    laps = sc.schedule.laplacians()
    for k in range(21):
        u = state_feedback(tr.states[k], laps[tr.graph_index[k]], sc.gains.K1, sc.gains.K2)
        np.testing.assert_allclose(tr.inputs[k], u, rtol=0, atol=64 * EPS * np.abs(tr.states).max() * 8)
    np.testing.assert_allclose(tr.joints[0], sc.q0, atol=1e-14)


def test_discrete_reference_is_the_recurrence():
    sc = example3(duration=20)
    tr = reference.simulate(sc)
    assert tr.discrete and tr.times.tolist() == list(range(21))
    np.testing.assert_array_equal(tr.graph_index, np.arange(21) % 4)
    np.testing.assert_array_equal(tr.states[0], sc.x0)
    # x[k+1] = A x[k] + B u[k] with the shift A: x_i,j[k+1] = x_i,j+1[k], last = u
    np.testing.assert_array_equal(tr.states[1:, :, :-1], tr.states[:-1, :, 1:])
    np.testing.assert_array_equal(tr.states[1:, :, -1], tr.inputs[:-1])


def test_discrete_duration_must_be_whole_steps():
    assert len(reference.simulate(example3(), duration=12).times) == 13
    with pytest.raises(ValueError, match="whole number of steps"):
        reference.simulate(example3(), duration=10.5)


def test_example3_initial_state_is_seeded():
    a, b, c = example3(seed=5), example3(seed=5), example3(seed=6)
    np.testing.assert_array_equal(a.x0, b.x0)
    assert not np.array_equal(a.x0, c.x0)
    assert a.seed == 5 and np.all(np.abs(a.x0) <= 10)
