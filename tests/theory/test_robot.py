"""Flexible-joint robot: the feedback linearisation checked against the equations of motion.

Time derivatives of the state map are taken by the chain rule, with the partial
derivatives of :func:`state_from_joints` by complex step (``Im f(q + i h) / h``, exact to
rounding for any small ``h``), along the motion that :func:`joint_accelerations` gives.
"""

from __future__ import annotations

import numpy as np
import pytest
from robot_formulas import printed_torque

from mjconsensus.theory.robot import (
    RobotParams,
    joint_accelerations,
    joints_from_state,
    linearising_torque,
    state_from_joints,
    static_rotor_angle,
)

EPS = np.finfo(float).eps
P = RobotParams()


def state_jacobian(q, p):
    """``d x / d (q1, dq1, q2, dq2)`` per agent, ``(N, 4, 4)``, by complex step."""
    h = 1e-30
    J = np.empty((q.shape[0], 4, 4))
    for c in range(4):
        qc = q.astype(complex)
        qc[:, c] += 1j * h
        J[:, :, c] = state_from_joints(qc[:, 0], qc[:, 1], qc[:, 2], qc[:, 3], p).imag / h
    return J


def random_joints(rng, n):
    return np.column_stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n)]
    )


def state_derivative(q, tau, p):
    """``(x, dx/dt, bound)``: chain rule along the equations of motion, and a rounding
    bound ``16 eps sum_j |J_ij| |dq_j/dt|`` for the product."""
    ddq1, ddq2 = joint_accelerations(q[:, 0], q[:, 1], q[:, 2], q[:, 3], tau, p)
    qdot = np.column_stack([q[:, 1], ddq1, q[:, 3], ddq2])
    J = state_jacobian(q, p)
    dx = np.einsum("nij,nj->ni", J, qdot)
    bound = 16 * EPS * np.einsum("nij,nj->ni", np.abs(J), np.abs(qdot))
    return state_from_joints(q[:, 0], q[:, 1], q[:, 2], q[:, 3], p), dx, bound


PARAMS = [P, RobotParams(mass=0.7, gravity=0.0, rotor_inertia=0.5, link_inertia=2.0, com_length=1.2, stiffness=40.0)]


@pytest.mark.parametrize("p", PARAMS)
def test_linearising_torque_makes_dx4_equal_u(p):
    rng = np.random.default_rng(1)
    q = random_joints(rng, 200)
    u = rng.uniform(-20, 20, 200)
    tau = linearising_torque(q[:, 0], q[:, 1], q[:, 2], q[:, 3], u, p)
    x, dx, bound = state_derivative(q, tau, p)
    # Besides the product's rounding, tau itself carries rounding of relative size ~eps in
    # each of its terms, entering dx4 with gain k / (I J).
    tau_terms = (p.link_inertia * p.rotor_inertia / p.stiffness) * (
        np.abs(u)
        + 3 * (p.mgl / p.link_inertia) * (q[:, 1] ** 2 + p.mgl / p.link_inertia + p.stiffness / p.link_inertia)
        + 3
        * p.stiffness
        / p.link_inertia
        * np.abs(q[:, 0] - q[:, 2])
        * (p.stiffness / p.link_inertia + p.stiffness / p.rotor_inertia + p.mgl / p.link_inertia)
    )
    tol4 = bound[:, 3] + 16 * EPS * tau_terms * p.stiffness / (p.link_inertia * p.rotor_inertia)
    assert np.all(np.abs(dx[:, 3] - u) <= tol4)
    # and the chain: dx1 = x2, dx2 = x3, dx3 = x4, whatever tau is
    for c in range(3):
        assert np.all(np.abs(dx[:, c] - x[:, c + 1]) <= bound[:, c] + 16 * EPS * np.abs(x[:, c + 1]))


def test_chain_relations_hold_for_any_torque():
    rng = np.random.default_rng(2)
    q = random_joints(rng, 100)
    tau = rng.uniform(-50, 50, 100)
    x, dx, bound = state_derivative(q, tau, P)
    for c in range(3):
        assert np.all(np.abs(dx[:, c] - x[:, c + 1]) <= bound[:, c] + 16 * EPS * np.abs(x[:, c + 1]))
    # ...while dx4 does depend on tau, with gain k / (I J)
    x_, dx0, _ = state_derivative(q, np.zeros(100), P)
    np.testing.assert_allclose(
        dx[:, 3] - dx0[:, 3], P.stiffness / (P.link_inertia * P.rotor_inertia) * tau, rtol=1e-12, atol=1e-9
    )


def test_printed_torque_fails_the_check():
    """docs/paper.md: the printed eq. robotcontrol has the sign of its last term wrong. With it,
    dx4/dt - u = 2 (k/I) (q1 - q2) (k/I + k/J + (MgL/I) cos q1), not 0."""
    p = P
    rng = np.random.default_rng(3)
    q = random_joints(rng, 200)
    u = rng.uniform(-20, 20, 200)
    tau = printed_torque(q[:, 0], q[:, 1], q[:, 2], q[:, 3], u, p)
    _, dx, bound = state_derivative(q, tau, p)
    I, J, k, g = p.link_inertia, p.rotor_inertia, p.stiffness, p.mgl / p.link_inertia
    predicted = 2 * (k / I) * (q[:, 0] - q[:, 2]) * (k / I + k / J + g * np.cos(q[:, 0]))
    np.testing.assert_allclose(dx[:, 3] - u, predicted, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(dx[:, 3] - u)) > 1.0
    assert np.median(np.abs(dx[:, 3] - u) / (bound[:, 3] + EPS)) > 1e6


def test_joints_from_state_inverts_state_from_joints():
    rng = np.random.default_rng(4)
    for p in PARAMS:
        q = random_joints(rng, 300)
        x = state_from_joints(q[:, 0], q[:, 1], q[:, 2], q[:, 3], p)
        back = joints_from_state(x, p)
        # q2 = q1 + (I x3 + MgL sin q1) / k cancels terms of size (I |x3| + MgL) / k
        scale = 1 + (p.link_inertia * np.abs(x).max() + p.mgl) / p.stiffness
        np.testing.assert_allclose(back, q, rtol=0, atol=16 * EPS * scale * np.abs(q).max())
        x2 = state_from_joints(*back.T, p)
        np.testing.assert_allclose(x2, x, rtol=0, atol=64 * EPS * scale * np.abs(x).max())
    # batched (T, N, 4)
    xs = rng.normal(size=(3, 5, 4))
    j = joints_from_state(xs, P)
    assert j.shape == (3, 5, 4)
    np.testing.assert_allclose(state_from_joints(*np.moveaxis(j, -1, 0), P), xs, atol=1e-12)


def test_state_map_components():
    q1, dq1, q2, dq2 = 0.3, -0.2, 0.1, 0.5
    x = state_from_joints(np.array([q1]), np.array([dq1]), np.array([q2]), np.array([dq2]), P)[0]
    I, k, mgl = P.link_inertia, P.stiffness, P.mgl
    np.testing.assert_allclose(
        x,
        [q1, dq1, -(mgl * np.sin(q1) + k * (q1 - q2)) / I, -(mgl * dq1 * np.cos(q1) + k * (dq1 - dq2)) / I],
        rtol=1e-15,
    )


def test_static_equilibrium_and_holding_torque():
    q1 = np.linspace(-3, 3, 13)
    q2 = static_rotor_angle(q1, P)
    zero = np.zeros_like(q1)
    x = state_from_joints(q1, zero, q2, zero, P)
    np.testing.assert_allclose(x[:, 1:], 0.0, atol=16 * EPS * P.mgl)
    tau = linearising_torque(q1, zero, q2, zero, zero, P)
    # the rotor holds the link against gravity through the spring: tau = M g L sin q1
    np.testing.assert_allclose(tau, P.mgl * np.sin(q1), rtol=1e-12, atol=1e-12)
    ddq1, ddq2 = joint_accelerations(q1, zero, q2, zero, tau, P)
    np.testing.assert_allclose(ddq1, 0.0, atol=1e-12)
    np.testing.assert_allclose(ddq2, 0.0, atol=1e-12)


def test_joint_accelerations_are_the_equations_of_motion():
    rng = np.random.default_rng(6)
    q = random_joints(rng, 50)
    tau = rng.normal(size=50)
    ddq1, ddq2 = joint_accelerations(q[:, 0], q[:, 1], q[:, 2], q[:, 3], tau, P)
    I, J, k, mgl = P.link_inertia, P.rotor_inertia, P.stiffness, P.mgl
    # eq. robotic: I q1'' + MgL sin q1 + k (q1 - q2) = 0, J q2'' - k (q1 - q2) = tau
    np.testing.assert_allclose(I * ddq1 + mgl * np.sin(q[:, 0]) + k * (q[:, 0] - q[:, 2]), 0.0, atol=1e-12)
    np.testing.assert_allclose(J * ddq2 - k * (q[:, 0] - q[:, 2]), tau, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(mass=-1.0), ValueError, "mass must be positive"),
        (dict(stiffness=0.0), ValueError, "stiffness must be positive"),
        (dict(gravity=-9.8), ValueError, "gravity is a magnitude"),
        (dict(rotor_inertia=float("nan")), ValueError, "rotor_inertia must be finite"),
        (dict(mass=True), TypeError, "mass must be a number"),
        (dict(com_length="0.8"), TypeError, "com_length must be a number"),
        (dict(link_inertia=0.5), ValueError, "at least M L"),
    ],
)
def test_robot_params_validation(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        RobotParams(**kwargs)


def test_robot_params_defaults_are_spec():
    p = RobotParams()
    assert (p.mass, p.gravity, p.rotor_inertia, p.link_inertia, p.com_length, p.stiffness) == (
        1.5,
        9.8,
        3.2,
        1.0,
        0.8,
        2.5,
    )
    assert p.mgl == pytest.approx(1.5 * 9.8 * 0.8, rel=1e-15)
    assert RobotParams(gravity=0.0).mgl == 0.0
