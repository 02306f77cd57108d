"""The vectorised protocol functions against the paper's formulas written out."""

from __future__ import annotations

import numpy as np
import pytest
from linear_bounds import (
    EPS,
    chain_closed_loop,
    discrete_closed_loop,
    lap,
    lti_closed_loop,
    observer_closed_loop,
)
from scipy import sparse

from mjconsensus.simulation.reference import closed_loop_matrix
from mjconsensus.theory.gains import ChainGains, DiscreteGains, canonical_transform, chain_matrices
from mjconsensus.theory.protocols import (
    discrete_observer_feedback,
    general_lti_feedback,
    normalized_laplacian,
    observer_feedback,
    state_feedback,
)

N, M = 5, 4


def random_weights(rng, n=N, density=0.4):
    w = np.where(rng.random((n, n)) < density, rng.uniform(0.2, 2.0, (n, n)), 0.0)
    np.fill_diagonal(w, 0.0)
    return w


def tol_for(*arrays):
    """Rounding of sums of products of these magnitudes: a few eps per term."""
    return 64 * EPS * np.prod([max(1.0, np.abs(a).max()) for a in arrays]) * N * M


@pytest.fixture(params=range(5))
def rng(request):
    return np.random.default_rng(request.param)


def test_state_feedback_is_the_sum_over_neighbours(rng):
    w = random_weights(rng)
    x = rng.normal(size=(N, M))
    K1, K2 = rng.normal(size=M), rng.normal(size=M)
    u = state_feedback(x, lap(w), K1, K2)
    for i in range(N):
        expected = K1 @ x[i] - sum(w[i, j] * K2 @ (x[i] - x[j]) for j in range(N))
        assert u[i] == pytest.approx(expected, abs=tol_for(x, K1, K2, w))
    u_sparse = state_feedback(x, sparse.csr_matrix(lap(w)), K1, K2)
    np.testing.assert_allclose(u_sparse, u, atol=tol_for(x, K2, w))


def test_state_feedback_closed_loop_is_the_kronecker_formula(rng):
    w = random_weights(rng)
    L = lap(w)
    A, B = chain_matrices(M)
    K1, K2 = rng.normal(size=M), rng.normal(size=M)

    def rhs(v, L):
        x = v.reshape(N, M)
        return (x @ A.T + np.outer(state_feedback(x, L, K1, K2), B)).ravel()

    np.testing.assert_allclose(
        closed_loop_matrix(rhs, N * M, L), chain_closed_loop(L, A, B, K1, K2), atol=tol_for(K1, K2, w)
    )


def test_k2_reduces_the_closed_loop_to_first_order(rng):
    """Eq. tmp5: (I (x) K2) M = -L (I (x) K2) for the paper's K1, K2, any Laplacian."""
    w = random_weights(rng)
    L = lap(w)
    A, B = chain_matrices(M)
    g = ChainGains(rng.uniform(0.5, 3.0, M - 1))
    Mcl = chain_closed_loop(L, A, B, g.K1, g.K2)
    IK2 = np.kron(np.eye(N), g.K2[None])
    np.testing.assert_allclose(IK2 @ Mcl, -L @ IK2, atol=tol_for(g.K1, g.K2, w))
    # and the protocol function itself: K2 x' = -L K2 x
    x = rng.normal(size=(N, M))
    dx = x @ A.T + np.outer(state_feedback(x, L, g.K1, g.K2), B)
    np.testing.assert_allclose(dx @ g.K2, -L @ (x @ g.K2), atol=tol_for(x, g.K1, g.K2, w))


def test_observer_feedback_matches_formula(rng):
    w = random_weights(rng)
    L = lap(w)
    A, B = chain_matrices(M)
    B = B.ravel()
    g = ChainGains([1.0, 3.0, 3.0])
    C = rng.normal(size=M)
    K3 = rng.normal(size=M)
    x, s = rng.normal(size=(N, M)), rng.normal(size=(N, M))
    y = x @ C
    u, ds = observer_feedback(s, y, L, g.K1, g.K2, K3, A, B, C)
    tol = tol_for(s, x, C, K3, g.K2, w)
    for i in range(N):
        ui = g.K1 @ s[i] - sum(w[i, j] * g.K2 @ (s[i] - s[j]) for j in range(N))
        assert u[i] == pytest.approx(ui, abs=tol)
        np.testing.assert_allclose(ds[i], (A + np.outer(K3, C)) @ s[i] + B * ui - K3 * y[i], atol=tol)

    def rhs(v, L):
        xx, ss = v[: N * M].reshape(N, M), v[N * M :].reshape(N, M)
        uu, dss = observer_feedback(ss, xx @ C, L, g.K1, g.K2, K3, A, B, C)
        return np.concatenate([(xx @ A.T + np.outer(uu, B)).ravel(), dss.ravel()])

    np.testing.assert_allclose(
        closed_loop_matrix(rhs, 2 * N * M, L),
        observer_closed_loop(L, A, B, C, g.K1, g.K2, K3),
        atol=tol_for(C, K3, g.K2, w),
    )


def test_general_lti_feedback_matches_formula(rng):
    w = random_weights(rng)
    L = lap(w)
    A = rng.normal(size=(M, M))
    B, C, K3 = rng.normal(size=M), rng.normal(size=M), rng.normal(size=M)
    cf = canonical_transform(A, B)
    g = ChainGains([1.0, 3.0, 3.0])
    x, s = rng.normal(size=(N, M)), rng.normal(size=(N, M))
    y = x @ C
    u, ds = general_lti_feedback(s, y, L, g.K1, g.K2, K3, A, B, C, cf.T, cf.a_g)
    T = cf.T
    tol = tol_for(s, x, T, A, C, K3, g.K2, w, cf.a_g)
    for i in range(N):
        # u_i = -a_g^T T s_i + K1 T s_i - sum_j alpha^{ij} K2 T (s_i - s_j)
        ui = -cf.a_g @ T @ s[i] + g.K1 @ T @ s[i] - sum(w[i, j] * g.K2 @ T @ (s[i] - s[j]) for j in range(N))
        assert u[i] == pytest.approx(ui, abs=tol)
        np.testing.assert_allclose(ds[i], (A + np.outer(K3, C)) @ s[i] + B * ui - K3 * y[i], atol=tol)

    def rhs(v, L):
        xx, ss = v[: N * M].reshape(N, M), v[N * M :].reshape(N, M)
        uu, dss = general_lti_feedback(ss, xx @ C, L, g.K1, g.K2, K3, A, B, C, T, cf.a_g)
        return np.concatenate([(xx @ A.T + np.outer(uu, B)).ravel(), dss.ravel()])

    np.testing.assert_allclose(
        closed_loop_matrix(rhs, 2 * N * M, L),
        lti_closed_loop(L, A, B, C, g.K1, g.K2, K3, T, cf.a_g),
        atol=tol_for(T, A, C, K3, g.K2, w, cf.a_g),
    )


def test_general_lti_with_perfect_estimate_is_the_chain_in_z(rng):
    """With s = x, z = T x obeys the chain loop: T (A x + B u) = A_chain z + e_m u_chain."""
    w = random_weights(rng)
    L = lap(w)
    A = rng.normal(size=(M, M))
    B = rng.normal(size=M)
    cf = canonical_transform(A, B)
    g = ChainGains([1.0, 3.0, 3.0])
    x = rng.normal(size=(N, M))
    u, _ = general_lti_feedback(x, x @ np.ones(M), L, g.K1, g.K2, np.zeros(M), A, B, np.ones(M), cf.T, cf.a_g)
    dz = (x @ A.T + np.outer(u, B)) @ cf.T.T
    Ac, Bc = chain_matrices(M)
    z = x @ cf.T.T
    dz_chain = z @ Ac.T + np.outer(state_feedback(z, L, g.K1, g.K2), Bc)
    np.testing.assert_allclose(dz, dz_chain, atol=tol_for(x, A, cf.T, cf.T_inv, w, g.K2) * np.linalg.cond(cf.T))


def test_normalized_laplacian():
    w = np.array([[0.0, 2.0, 0.0], [1.0, 0.0, 3.0], [0.0, 0.0, 0.0]])
    S = normalized_laplacian(lap(w))
    np.testing.assert_allclose(S, [[2 / 3, -2 / 3, 0], [-1 / 5, 4 / 5, -3 / 5], [0, 0, 0]], rtol=4 * EPS)


@pytest.mark.parametrize("fmt", ["csr", "csc", "coo"])
def test_normalized_laplacian_of_a_sparse_laplacian_is_the_dense_one(rng, fmt):
    """The module's promise: Laplacians may be scipy.sparse; S[k] stays sparse and equals the dense S[k]
    (each entry is one division, the same floating-point operation on both paths)."""
    w = random_weights(rng, n=30, density=0.1)
    L = lap(w)
    S = normalized_laplacian(sparse.csr_matrix(L).asformat(fmt))
    assert sparse.issparse(S)
    np.testing.assert_allclose(S.toarray(), normalized_laplacian(L), rtol=EPS, atol=0)
    A, B = chain_matrices(M)
    g = DiscreteGains([1 / 8, 3 / 4, 3 / 2])
    C, K6 = np.eye(M)[0], np.array([-2.0, -1.5, -0.5, -1 / 16])
    z = rng.normal(size=(30, M))
    dense = discrete_observer_feedback(z, z[:, 0], L, g.K4, g.K5, K6, A, B.ravel(), C)
    sparse_ = discrete_observer_feedback(z, z[:, 0], sparse.csr_matrix(L), g.K4, g.K5, K6, A, B.ravel(), C)
    for a, b in zip(dense, sparse_):
        np.testing.assert_allclose(b, a, rtol=0, atol=tol_for(z, g.K5, w))


def test_discrete_observer_feedback_matches_formula(rng):
    w = random_weights(rng)
    L = lap(w)
    A, B = chain_matrices(M)
    B = B.ravel()
    g = DiscreteGains([1 / 8, 3 / 4, 3 / 2])
    C = np.eye(M)[0]
    K6 = np.array([-2.0, -1.5, -0.5, -1 / 16])
    x, z = rng.normal(size=(N, M)), rng.normal(size=(N, M))
    y = x @ C
    u, z_next = discrete_observer_feedback(z, y, L, g.K4, g.K5, K6, A, B, C)
    tol = tol_for(z, x, g.K5, w, K6)
    for i in range(N):
        deg = w[i].sum()
        ui = g.K4 @ z[i] - sum(w[i, j] * g.K5 @ (z[i] - z[j]) for j in range(N)) / (1 + deg)
        assert u[i] == pytest.approx(ui, abs=tol)
        np.testing.assert_allclose(z_next[i], (A + np.outer(K6, C)) @ z[i] + B * ui - K6 * y[i], atol=tol)

    def step(v, L):
        xx, zz = v[: N * M].reshape(N, M), v[N * M :].reshape(N, M)
        uu, zn = discrete_observer_feedback(zz, xx @ C, L, g.K4, g.K5, K6, A, B, C)
        return np.concatenate([(xx @ A.T + np.outer(uu, B)).ravel(), zn.ravel()])

    np.testing.assert_allclose(
        closed_loop_matrix(step, 2 * N * M, L),
        discrete_closed_loop(L, A, B, C, g.K4, g.K5, K6),
        atol=tol_for(g.K5, w, K6),
    )


def test_discrete_k5_reduces_to_first_order(rng):
    """With z = x: K5 x[k+1] = (I - S) K5 x[k], S the normalised Laplacian."""
    w = random_weights(rng)
    L = lap(w)
    A, B = chain_matrices(M)
    g = DiscreteGains(rng.uniform(-0.5, 0.5, M - 1))
    x = rng.normal(size=(N, M))
    u, _ = discrete_observer_feedback(x, x[:, 0], L, g.K4, g.K5, np.zeros(M), A, B.ravel(), np.eye(M)[0])
    x_next = x @ A.T + np.outer(u, B.ravel())
    S = np.linalg.solve(np.eye(N) + np.diag(w.sum(axis=1)), L)
    np.testing.assert_allclose(x_next @ g.K5, (np.eye(N) - S) @ (x @ g.K5), atol=tol_for(x, g.K5, w))


def test_state_feedback_on_a_batch_of_samples_equals_one_at_a_time():
    from scipy import sparse

    rng = np.random.default_rng(5)
    x = rng.normal(size=(7, N, M))
    L = lap(rng.integers(0, 2, size=(N, N)) * (1 - np.eye(N)))
    K1, K2 = rng.normal(size=M), rng.normal(size=M)
    one_by_one = np.stack([state_feedback(xt, L, K1, K2) for xt in x])
    # Same arithmetic in another summation order: equal to a few ulps of the O(10) terms.
    tol = 64 * np.finfo(float).eps * (np.abs(x).max() * (np.abs(K1).sum() + N * np.abs(K2).sum()))
    np.testing.assert_allclose(state_feedback(x, L, K1, K2), one_by_one, rtol=0, atol=tol)
    np.testing.assert_allclose(state_feedback(x, sparse.csr_matrix(L), K1, K2), one_by_one, rtol=0, atol=tol)


def test_observer_protocols_on_a_batch_equal_one_at_a_time():
    from mjconsensus.scenarios.examples import AIRCRAFT_A, AIRCRAFT_B, AIRCRAFT_C, AIRCRAFT_K3
    from mjconsensus.theory.gains import canonical_transform
    from mjconsensus.theory.protocols import (
        apply_by_graph,
        discrete_observer_feedback,
        general_lti_feedback,
        observer_feedback,
    )

    rng = np.random.default_rng(9)
    T = 6
    s, x = rng.normal(size=(T, N, M)), rng.normal(size=(T, N, M))
    L = lap(rng.integers(0, 2, size=(N, N)) * (1 - np.eye(N)))
    K1, K2, K3, C = rng.normal(size=M), rng.normal(size=M), rng.normal(size=M), rng.normal(size=M)
    A, B = np.eye(M, k=1), np.eye(M)[-1]
    cf = canonical_transform(AIRCRAFT_A, AIRCRAFT_B)
    calls = [
        lambda s_, x_, L_: observer_feedback(s_, x_ @ C, L_, K1, K2, K3, A, B, C),
        lambda s_, x_, L_: general_lti_feedback(
            s_, x_ @ AIRCRAFT_C, L_, K1, K2, AIRCRAFT_K3, AIRCRAFT_A, AIRCRAFT_B, AIRCRAFT_C, cf.T, cf.a_g
        ),
        lambda s_, x_, L_: discrete_observer_feedback(s_, x_ @ C, L_, K1, K2, K3, A, B, C),
    ]
    for fn in calls:
        batch_u, batch_next = fn(s, x, L)
        for t in range(T):
            u, nxt = fn(s[t], x[t], L)
            scale = 1 + np.abs(u).max() + np.abs(nxt).max()
            np.testing.assert_allclose(batch_u[t], u, rtol=0, atol=64 * np.finfo(float).eps * scale * N)
            np.testing.assert_allclose(batch_next[t], nxt, rtol=0, atol=64 * np.finfo(float).eps * scale * N)
    # apply_by_graph: each sample gets its own graph's Laplacian.
    L2 = lap(np.ones((N, N)) - np.eye(N))
    gidx = np.array([0, 1, 1, 0, 1, 0])
    u = apply_by_graph(lambda s_, L_: state_feedback(s_, L_, K1, K2), gidx, [L, L2], s)
    for t in range(T):
        np.testing.assert_allclose(u[t], state_feedback(s[t], [L, L2][gidx[t]], K1, K2), rtol=0, atol=1e-12)
