"""Gain design, stability tests on known polynomials, controllability, canonical transform."""

from __future__ import annotations

import numpy as np
import pytest

from mjconsensus.scenarios.examples import (
    AIRCRAFT_A,
    AIRCRAFT_B,
    AIRCRAFT_C,
    AIRCRAFT_K3,
    AIRCRAFT_T_INV_PRINTED,
    example3,
)
from mjconsensus.theory.gains import (
    ChainGains,
    DiscreteGains,
    canonical_transform,
    chain_matrices,
    coefficients_from_roots,
    is_controllable,
    is_detectable,
    is_detectable_discrete,
    is_hurwitz,
    is_observable,
    is_schur,
    polynomial_roots,
)

EPS = np.finfo(float).eps


# --- continuous-time gains -------------------------------------------------------------


def test_chain_gains_from_a_example1():
    g = ChainGains([1.0, 3.0, 3.0])
    np.testing.assert_array_equal(g.K1, [0.0, -1, -3, -3])
    np.testing.assert_array_equal(g.K2, [1.0, 3, 3, 1])
    assert g.m == 4 and g.hurwitz
    # (s + 1)^3: a triple root, which np.roots finds only to ~eps^(1/3)
    np.testing.assert_allclose(g.roots(), -1.0, atol=10 * EPS ** (1 / 3))


def test_chain_gains_make_the_single_agent_loop_the_characteristic_polynomial():
    """A + B K1 has char. poly s (s^{m-1} + a_{m-1} s^{m-2} + ... + a_1): the 0 root is the
    agreement value, the rest are Lemma 1's polynomial."""
    a = np.array([6.0, 11.0, 6.0])
    g = ChainGains(a)
    A, B = chain_matrices(4)
    charpoly = np.poly(A + B @ g.K1[None])
    np.testing.assert_allclose(charpoly, [1.0, 6.0, 11.0, 6.0, 0.0], atol=1e-12)
    # K2 (A + B K1) = 0: the row that eq. tmp5 relies on
    np.testing.assert_allclose(g.K2 @ (A + B @ g.K1[None]), 0.0, atol=0)
    np.testing.assert_allclose(g.K2 @ B, [1.0])


@pytest.mark.parametrize(
    "roots, a",
    [
        ([-1.0, -1.0, -1.0], [1.0, 3.0, 3.0]),
        ([-1.0, -2.0, -3.0], [6.0, 11.0, 6.0]),
        ([-1 + 2j, -1 - 2j], [5.0, 2.0]),
        ([-0.5], [0.5]),
    ],
)
def test_from_roots(roots, a):
    g = ChainGains.from_roots(roots)
    np.testing.assert_allclose(g.a, a, rtol=4 * EPS, atol=4 * EPS)
    np.testing.assert_allclose(
        np.sort_complex(polynomial_roots(a)),
        np.sort_complex(np.asarray(roots, complex)),
        atol=10 * EPS ** (1 / len(roots)),
    )


def test_from_roots_rejects_unpaired_complex_root():
    with pytest.raises(ValueError, match="conjugate pairs"):
        coefficients_from_roots([-1 + 1j, -2.0])
    with pytest.raises(ValueError, match="at least one root"):
        coefficients_from_roots([])


@pytest.mark.parametrize(
    "a, hurwitz",
    [
        ((1.0, 3.0, 3.0), True),  # (s+1)^3
        ((6.0, 11.0, 6.0), True),  # (s+1)(s+2)(s+3)
        ((1.0, 0.0, 1.0), False),  # s^3 + s^2 + 1: a pair at Re ~ +0.23
        ((-1.0, 3.0, 3.0), False),  # s^3 + 3s^2 + 3s - 1: a root at ~ +0.26
        ((0.0,), False),  # s: root at 0 (not open left half plane)
        ((2.0,), True),  # s + 2
        ((1.0, -1.0), False),  # s^2 - s + 1
    ],
)
def test_is_hurwitz_on_known_polynomials(a, hurwitz):
    assert is_hurwitz(a) is hurwitz
    assert ChainGains(a).hurwitz is hurwitz


@pytest.mark.parametrize(
    "M, hurwitz",
    [
        ([[0.0, 1.0], [-2.0, -3.0]], True),
        ([[0.0, 1.0], [2.0, -1.0]], False),
        ([[-1.0, 100.0], [0.0, -1.0]], True),
        ([[0.0, 1.0], [-1.0, 0.0]], False),
    ],
)
def test_is_hurwitz_matrix(M, hurwitz):
    assert is_hurwitz(np.array(M), matrix=True) is hurwitz


# --- discrete-time gains ----------------------------------------------------------------


def test_discrete_gains_example3():
    g = DiscreteGains([1 / 8, 3 / 4, 3 / 2])
    np.testing.assert_allclose(g.K4, [1 / 8, 5 / 8, 3 / 4, -1 / 2], rtol=0, atol=EPS)
    np.testing.assert_allclose(g.K5, [1 / 8, 3 / 4, 3 / 2, 1], rtol=0, atol=0)
    assert g.schur
    sc = example3()
    np.testing.assert_allclose(sc.gains.K4, [1 / 8, 5 / 8, 3 / 4, -1 / 2], atol=EPS)
    np.testing.assert_array_equal(sc.gains.K5, [1 / 8, 3 / 4, 3 / 2, 1])
    # s^3 + 3/2 s^2 + 3/4 s + 1/8 = (s + 1/2)^3
    np.testing.assert_allclose(g.roots(), -0.5, atol=10 * EPS ** (1 / 3))
    assert DiscreteGains.from_K5(g.K5).b.tolist() == g.b.tolist()
    with pytest.raises(ValueError, match="K5 must be"):
        DiscreteGains.from_K5([0.5, 2.0])


def test_discrete_k4_k5_identity():
    """K5 A + K4 = K5 for the shift A: what makes K5 x obey the first-order recurrence."""
    rng = np.random.default_rng(0)
    for m in (2, 3, 5):
        g = DiscreteGains(rng.uniform(-1, 1, m - 1))
        A, _ = chain_matrices(m)
        np.testing.assert_allclose(g.K5 @ A + g.K4, g.K5, atol=4 * EPS)
        assert g.K4.sum() == pytest.approx(1.0, abs=4 * EPS)


@pytest.mark.parametrize(
    "b, schur",
    [
        ((1 / 8, 3 / 4, 3 / 2), True),
        ((-0.5, -0.5), False),  # (s - 1)(s + 1/2): a root on the unit circle
        ((2.0,), False),  # s + 2
        ((0.25, 0.0), True),  # s^2 + 1/4: roots +-i/2
        ((0.0, 0.0), True),  # s^2
    ],
)
def test_is_schur_on_known_polynomials(b, schur):
    assert is_schur(b) is schur
    assert DiscreteGains(b).schur is schur


def test_paper_observer_gains_are_stable():
    assert is_hurwitz(AIRCRAFT_A + np.outer(AIRCRAFT_K3, AIRCRAFT_C), matrix=True)
    sc = example3()
    A, _ = chain_matrices(4)
    assert is_schur(A + np.outer(sc.K6, sc.C), matrix=True)


# --- controllability / observability ---------------------------------------------------


def test_controllability_and_observability_small_matrices():
    A, B = chain_matrices(3)
    assert is_controllable(A, B)
    assert is_observable(A, np.eye(3)[0])
    assert not is_observable(A, np.eye(3)[2])  # y = x3 of a shift: x1, x2 never show
    D = np.diag([1.0, 2.0])
    assert is_controllable(D, [1.0, 1.0])
    assert not is_controllable(D, [1.0, 0.0])
    assert not is_controllable(np.eye(2), [1.0, 1.0])  # repeated eigenvalue, one input
    assert is_observable(AIRCRAFT_A, AIRCRAFT_C) and is_controllable(AIRCRAFT_A, AIRCRAFT_B)


def test_detectability_continuous_and_discrete():
    A = np.diag([-1.0, 1.0])
    assert is_detectable(A, [0.0, 1.0])  # the unstable mode is seen
    assert not is_detectable(A, [1.0, 0.0])
    assert not is_observable(A, [0.0, 1.0])  # detectable but not observable
    Ad = np.diag([0.5, 2.0])
    assert is_detectable_discrete(Ad, [0.0, 1.0])
    assert not is_detectable_discrete(Ad, [1.0, 0.0])
    assert not is_detectable(Ad, [0.0, 1.0])  # 0.5 is unstable in continuous time
    assert not is_detectable(np.zeros((1, 1)), [0.0])  # the marginal mode 0 counts as unstable


# --- canonical transform ----------------------------------------------------------------


def check_canonical(A, B):
    cf = canonical_transform(A, B)
    m = A.shape[0]
    T, Ti = cf.T, cf.T_inv
    cond = np.linalg.cond(T)
    tol = 100 * m * EPS * cond * max(1.0, np.abs(A).max())
    np.testing.assert_allclose(T @ Ti, np.eye(m), atol=100 * m * EPS * cond)
    np.testing.assert_allclose(T @ np.ravel(B), np.eye(m)[-1], atol=tol)
    Abar = T @ A @ Ti
    companion = np.eye(m, k=1)
    companion[-1] = cf.a_g
    np.testing.assert_allclose(Abar, companion, atol=tol * max(1.0, np.abs(cf.a_g).max()))
    # the last row is minus the characteristic polynomial's coefficients (c_0, ..., c_{m-1})
    c = np.poly(A)[::-1][:-1]
    np.testing.assert_allclose(cf.a_g, -c, rtol=1e-9, atol=tol * max(1.0, np.abs(c).max()))
    return cf


def test_canonical_transform_reproduces_the_printed_aircraft_matrix():
    cf = check_canonical(AIRCRAFT_A, AIRCRAFT_B)
    np.testing.assert_allclose(cf.T_inv, AIRCRAFT_T_INV_PRINTED, rtol=0, atol=1e-13 * 14)
    # ...which is the inverse of the transform, not the transform itself
    assert np.abs(cf.T - AIRCRAFT_T_INV_PRINTED).max() > 1.0
    np.testing.assert_allclose(cf.a_g, [0.0, 0.0, -4.0, -4.0], atol=1e-13)


@pytest.mark.parametrize("seed", range(20))
def test_canonical_transform_random_controllable_pairs(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 7))
    A = rng.normal(size=(m, m))
    B = rng.normal(size=m)
    assert is_controllable(A, B)  # generic
    check_canonical(A, B)


def test_canonical_transform_of_a_chain_is_the_identity():
    A, B = chain_matrices(5)
    cf = canonical_transform(A, B)
    np.testing.assert_allclose(cf.T, np.eye(5), atol=0)
    np.testing.assert_allclose(cf.a_g, 0.0, atol=0)


def test_canonical_transform_rejects_uncontrollable_and_bad_shapes():
    with pytest.raises(ValueError, match="not controllable"):
        canonical_transform(np.diag([1.0, 2.0]), [1.0, 0.0])
    with pytest.raises(ValueError, match="not controllable"):
        canonical_transform(np.eye(3), [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="single input"):
        canonical_transform(np.eye(2), np.ones((2, 2)))
    with pytest.raises(ValueError, match="square"):
        canonical_transform(np.ones((2, 3)), [1.0, 1.0])


def test_chain_matrices_and_coefficient_validation():
    A, B = chain_matrices(3)
    np.testing.assert_array_equal(A, [[0, 1, 0], [0, 0, 1], [0, 0, 0]])
    np.testing.assert_array_equal(B, [[0], [0], [1]])
    with pytest.raises(ValueError, match="integer >= 2"):
        chain_matrices(1)
    with pytest.raises(ValueError, match="at least one coefficient"):
        ChainGains([])
    with pytest.raises(ValueError, match="finite"):
        ChainGains([1.0, np.nan])
