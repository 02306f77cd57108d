"""The paper's theorems on the exact reference: agreement, the predicted limit, necessity.

Each limit check compares the package's reference run with the value the theorem predicts.
The tolerance is what separates the two when the theorem holds: the transient left at the
end of the run, ``||(P^n - P_inf) v0||`` for the period map ``P`` built here from the
Kronecker formulas, plus a float64 rounding bound for ``n`` matrix-exponential steps (see
``linear_bounds.periodic_prediction``). Runs use dt = dwell, where the reference is exact.
"""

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
    periodic_prediction,
    weights_from_edges,
)
from scipy.linalg import expm
from scipy.signal import place_poles

from mjconsensus.scenarios.examples import EXAMPLE1_GRAPHS, example1, example2, example3
from mjconsensus.scenarios.types import ChainScenario
from mjconsensus.simulation import reference
from mjconsensus.theory.gains import ChainGains, chain_matrices
from mjconsensus.theory.graphs import Digraph
from mjconsensus.theory.robot import static_rotor_angle
from mjconsensus.theory.schedules import PeriodicSchedule, RandomSchedule, check_ujqsc


def first_order_limit(weight_list, order, dwell, xbar0):
    """Theorem 1's xbar*: the first-order system dxbar/dt = -L xbar (eq. tmp5) over one
    period has the map Pf; Pf^n -> 1 w^T with w its left eigenvector for eigenvalue 1."""
    Pf = np.eye(len(xbar0))
    for g in order:
        Pf = expm(-lap(weight_list[g]) * dwell) @ Pf
    ev, W = np.linalg.eig(Pf.T)
    k = int(np.argmin(np.abs(ev - 1)))
    assert abs(ev[k] - 1) < 1e-12 and np.sort(np.abs(ev))[-2] < 1 - 1e-3  # simple eigenvalue 1
    w = np.real(W[:, k])
    w /= w.sum()
    return float(w @ xbar0)


def stacked(tr):
    """(T, 2 N m) samples of (x, s) from an observer trajectory."""
    T = len(tr.times)
    return np.concatenate([tr.states.reshape(T, -1), tr.estimates.reshape(T, -1)], axis=1)


# --- Theorem 1: state feedback, Example 1's linearised chain ----------------------------


@pytest.fixture(scope="module")
def example1_run():
    """Example 1 over 60 s, Theorem 1's x* and the tolerance of the comparison."""
    sc = example1(duration=60.0, dt=0.1)
    tr = reference.simulate(sc)
    N, m = tr.final_state.shape
    A, B = chain_matrices(m)
    K1, K2, a1 = sc.gains.K1, sc.gains.K2, sc.gains.a[0]
    weights = [weights_from_edges(N, e) for e in EXAMPLE1_GRAPHS]
    x0 = tr.states[0]
    x_star = np.zeros(m)
    x_star[0] = first_order_limit(weights, [0, 1, 2], 0.1, x0 @ K2) / a1
    loops = [chain_closed_loop(lap(w), A, B, K1, K2) for w in weights]
    pred = periodic_prediction(
        loops, [0, 1, 2], 1, len(tr.times) - 1, x0.ravel(), dt=0.1, v_scale=np.abs(tr.states).max()
    )
    return sc, tr, x_star, pred


def test_theorem1_example1_limit_is_xbar_over_a1(example1_run):
    sc, tr, x_star, pred = example1_run
    # The run is long enough, and the bound tight enough, for the check to mean something.
    assert pred.tol < 1e-5 * abs(x_star[0])
    np.testing.assert_allclose(tr.final_state, np.tile(x_star, (sc.n_agents, 1)), rtol=0, atol=pred.tol)
    assert tr.spread <= 2 * pred.tol


def test_theorem1_example1_joints_reach_static_equilibrium(example1_run):
    sc, tr, x_star, pred = example1_run
    p = sc.params
    q = tr.joints[-1]
    # Near rest |d joints / d x|_inf <= 1 + (I + 2 M g L) / k, so joints are within this of
    # the joints of x*: link at x1*, at rest, rotor where the spring holds the link still.
    tol = pred.tol * (1 + (p.link_inertia + 2 * p.mgl) / p.stiffness)
    np.testing.assert_allclose(q[:, 0], x_star[0], atol=tol)
    np.testing.assert_allclose(q[:, [1, 3]], 0.0, atol=tol)
    np.testing.assert_allclose(q[:, 2], static_rotor_angle(x_star[0], p), atol=tol)


def test_k2_x_follows_the_first_order_system(example1_run):
    """Eq. tmp5 along the whole run: xbar = K2 x obeys dxbar/dt = -L_sigma xbar exactly."""
    sc, tr, _, pred = example1_run
    K2 = sc.gains.K2
    xbar = tr.states @ K2
    weights = [weights_from_edges(5, e) for e in EXAMPLE1_GRAPHS]
    steps = [expm(-lap(w) * 0.1) for w in weights]
    v = xbar[0].copy()
    worst = 0.0
    for k in range(1, len(tr.times)):
        v = steps[(k - 1) % 3] @ v
        worst = max(worst, np.abs(xbar[k] - v).max())
    # the x run's rounding, seen through K2, plus this contraction's own (|e^{-L t}|_inf <= 1)
    n = len(tr.times) - 1
    tol = pred.rounding * np.abs(K2).sum() + n * 4 * 5 * EPS * np.abs(xbar).max()
    assert tol < 1e-6 * np.abs(xbar).max()
    assert worst <= tol
    # the state itself is far from first order: its components move independently
    assert np.abs(tr.states[:30, :, 1:]).max() > 0.1


# --- Theorem 2: observer protocol on a chain --------------------------------------------


def observer_chain_scenario(seed=7):
    m, N = 4, 5
    A, B = chain_matrices(m)
    C = np.eye(m)[0]
    K3 = -place_poles(A.T, C[:, None], [-2.0, -3.0, -4.0, -5.0]).gain_matrix.ravel()
    rng = np.random.default_rng(seed)
    graphs = tuple(Digraph.from_edges(N, e) for e in EXAMPLE1_GRAPHS)
    return ChainScenario(
        name="observer-chain",
        gains=ChainGains.from_roots([-1.0, -2.0, -3.0]),
        schedule=PeriodicSchedule(graphs, 0.1),
        x0=rng.uniform(-3, 3, size=(N, m)),
        s0=np.zeros((N, m)),
        C=C,
        K3=K3,
        duration=60.0,
        dt=0.1,
    )


def test_theorem2_observer_chain_limit_form():
    sc = observer_chain_scenario()
    m = sc.x0.shape[1]
    A, B = chain_matrices(m)
    assert np.all(np.linalg.eigvals(A + np.outer(sc.K3, sc.C)).real < 0)
    tr = reference.simulate(sc)
    K1, K2, a1 = sc.gains.K1, sc.gains.K2, sc.gains.a[0]
    loops = [observer_closed_loop(g.laplacian(), A, B, sc.C, K1, K2, sc.K3) for g in sc.schedule.graphs]
    vals = stacked(tr)
    pred = periodic_prediction(loops, [0, 1, 2], 1, len(tr.times) - 1, vals[0], dt=0.1, v_scale=np.abs(vals).max())
    np.testing.assert_allclose(vals[-1], pred.v_end, atol=pred.rounding)

    x, s = tr.final_state, tr.estimates[-1]
    np.testing.assert_allclose(s, x, atol=2 * pred.tol)  # observer errors vanish
    xbar = x @ K2
    np.testing.assert_allclose(xbar, xbar.mean(), atol=2 * pred.tol * np.abs(K2).sum())
    # x_i -> (xbar*/a1, 0, ..., 0): the map x -> form(x) has inf-norm |K2|_1 / a1.
    form = np.zeros_like(x)
    form[:, 0] = xbar.mean() / a1
    assert pred.tol < 1e-5 * abs(form[0, 0])
    np.testing.assert_allclose(x, form, atol=pred.tol * (1 + np.abs(K2).sum() / a1))


# --- General LTI agents: Example 2 -----------------------------------------------------


def test_general_lti_example2_aircraft_agree_level():
    sc = example2(duration=120.0, dt=0.1)
    tr = reference.simulate(sc)
    cf = sc.canonical
    K1, K2, a1 = sc.gains.K1, sc.gains.K2, sc.gains.a[0]
    loops = [lti_closed_loop(g.laplacian(), sc.A, sc.B, sc.C, K1, K2, sc.K3, cf.T, cf.a_g) for g in sc.schedule.graphs]
    vals = stacked(tr)
    pred = periodic_prediction(loops, [0, 1, 2, 3], 1, len(tr.times) - 1, vals[0], dt=0.1, v_scale=np.abs(vals).max())
    assert pred.tol < 1e-7 * np.abs(sc.x0).max()  # metres, against altitudes of several km
    x, s = tr.final_state, tr.estimates[-1]
    alpha, dalpha, h, dh = x.T
    np.testing.assert_allclose(alpha, 0.0, atol=pred.tol)
    np.testing.assert_allclose(dalpha, 0.0, atol=pred.tol)
    np.testing.assert_allclose(dh, 0.0, atol=pred.tol)
    np.testing.assert_allclose(h, h.mean(), atol=2 * pred.tol)
    np.testing.assert_allclose(s, x, atol=2 * pred.tol)
    # z = T x reaches (zbar*/a1, 0, 0, 0): x* = T^{-1} e1 zbar*/a1.
    F = np.outer(cf.T_inv[:, 0], K2 @ cf.T) / a1
    np.testing.assert_allclose(x, x @ F.T, atol=pred.tol * (1 + np.abs(F).sum(axis=1).max()))
    assert 5000 < h.mean() < 10000


def test_example2_with_printed_t_inv_in_protocol_diverges():
    """docs/paper.md: mapping the estimate with the printed T_g^{-1} instead of T_g diverges."""
    sc = example2()
    cf = sc.canonical
    K1, K2 = sc.gains.K1, sc.gains.K2
    P_good, P_bad = np.eye(32), np.eye(32)
    for g in sc.schedule.graphs:
        L = g.laplacian()
        P_good = expm(lti_closed_loop(L, sc.A, sc.B, sc.C, K1, K2, sc.K3, cf.T, cf.a_g) * 0.1) @ P_good
        P_bad = expm(lti_closed_loop(L, sc.A, sc.B, sc.C, K1, K2, sc.K3, cf.T_inv, cf.a_g) * 0.1) @ P_bad
    assert np.max(np.abs(np.linalg.eigvals(P_good))) < 1 + 1e-9
    assert np.max(np.abs(np.linalg.eigvals(P_bad))) > 10.0


# --- Discrete time: Example 3 ----------------------------------------------------------


def test_discrete_theorem_example3_all_components_equal():
    sc = example3()
    tr = reference.simulate(sc)
    A, B = chain_matrices(4)
    K4, K5 = sc.gains.K4, sc.gains.K5
    loops = [discrete_closed_loop(g.laplacian(), A, B, sc.C, K4, K5, sc.K6) for g in sc.schedule.graphs]
    vals = stacked(tr)
    pred = periodic_prediction(loops, [0, 1, 2, 3], 1, len(tr.times) - 1, vals[0], dt=None, v_scale=np.abs(vals).max())
    np.testing.assert_allclose(vals[-1], pred.v_end, atol=pred.rounding)
    x, z = tr.final_state, tr.estimates[-1]
    np.testing.assert_allclose(z, x, atol=2 * pred.tol)
    zbar = x @ K5
    np.testing.assert_allclose(zbar, zbar.mean(), atol=2 * pred.tol * np.abs(K5).sum())
    # Lemma 3: x_{i,1} -> z* / (1 + b_1 + ... + b_{m-1}) = z* / K5.sum(), not the z* the proof concludes
    # (docs/paper.md): here the two differ by the factor 3.375, far beyond the tolerance.
    c = zbar.mean() / K5.sum()
    np.testing.assert_allclose(x, c, atol=pred.tol * (1 + np.abs(K5).sum() / K5.sum()))
    assert pred.tol < 1e-5 * abs(c)
    assert K5.sum() == 1 + sc.gains.b.sum() == 3.375 and not np.allclose(x, zbar.mean(), atol=1e3 * pred.tol)


# --- Remark 2: balanced graphs give the average ----------------------------------------

# Directed 3-cycle 1->2->3->1 (weight 2) and a 2-cycle 3<->4 (weight 0.5): each is
# balanced and has no root; their union is strongly connected.
BALANCED = (((2, 1, 2.0), (3, 2, 2.0), (1, 3, 2.0)), ((4, 3, 0.5), (3, 4, 0.5)))


def balanced_scenario(schedule_kind="periodic", seed=3):
    graphs = tuple(Digraph.from_edges(4, e) for e in BALANCED)
    for g in graphs:
        L = g.laplacian()
        assert np.allclose(L.sum(axis=0), 0) and not check_ujqsc(PeriodicSchedule((g,), 0.1)).ujqsc
    if schedule_kind == "periodic":
        schedule = PeriodicSchedule(graphs, 0.1)
    else:
        schedule = RandomSchedule(graphs, seed=seed, min_dwell=0.1, max_dwell=0.5, quantum=0.1)
    rng = np.random.default_rng(seed)
    return ChainScenario(
        name="balanced",
        gains=ChainGains.from_roots([-1.0, -2.0, -3.0]),
        schedule=schedule,
        x0=rng.uniform(-5, 5, size=(4, 4)),
        duration=60.0,
        dt=0.1,
    )


def test_remark2_balanced_schedule_limit_is_the_average():
    sc = balanced_scenario()
    tr = reference.simulate(sc)
    A, B = chain_matrices(4)
    K1, K2, a1 = sc.gains.K1, sc.gains.K2, sc.gains.a[0]
    x0 = tr.states[0]
    average = np.zeros(4)
    average[0] = (x0 @ K2).sum() / (a1 * 4)
    loops = [chain_closed_loop(g.laplacian(), A, B, K1, K2) for g in sc.schedule.graphs]
    pred = periodic_prediction(loops, [0, 1], 1, len(tr.times) - 1, x0.ravel(), dt=0.1, v_scale=np.abs(tr.states).max())
    assert pred.tol < 1e-5 * abs(average[0])
    np.testing.assert_allclose(tr.final_state, np.tile(average, (4, 1)), rtol=0, atol=pred.tol)


def test_remark2_sum_of_k2_x_is_conserved_under_random_balanced_switching():
    sc = balanced_scenario("random", seed=11)
    tr = reference.simulate(sc, duration=20.0)
    total = (tr.states @ sc.gains.K2).sum(axis=1)
    assert len(set(tr.graph_index.tolist())) == 2
    scale = np.abs(tr.states).max() * np.abs(sc.gains.K2).sum()
    np.testing.assert_allclose(total, total[0], rtol=0, atol=len(total) * 16 * 32 * EPS * scale)


def test_unbalanced_example1_limit_is_not_the_average(example1_run):
    """Remark 2 needs balance: for Example 1's graphs the average is not the limit."""
    sc, tr, x_star, pred = example1_run
    average = (tr.states[0] @ sc.gains.K2).mean() / sc.gains.a[0]
    assert abs(x_star[0] - average) > 1e3 * pred.tol
    assert abs(tr.final_state[0, 0] - average) > 1e3 * pred.tol


# --- Necessity ------------------------------------------------------------------------


@pytest.mark.parametrize("a", [(1.0, 0.0, 1.0), (-1.0, 3.0, 3.0)])
def test_non_hurwitz_gains_do_not_converge(a):
    gains = ChainGains(a)
    assert not gains.hurwitz
    growth = max(gains.roots().real)
    rng = np.random.default_rng(5)
    graphs = tuple(Digraph.from_edges(5, e) for e in EXAMPLE1_GRAPHS)
    sc = ChainScenario("unstable", gains, PeriodicSchedule(graphs, 0.1), rng.uniform(-1, 1, (5, 4)), 39.0, 0.1)
    tr = reference.simulate(sc)
    size = np.abs(tr.states).max(axis=(1, 2))
    # The unstable root grows like exp(Re(lambda) t): exp(0.23 * 39) ~ 9e3 at least.
    assert size[-1] > 1e3 * size[0]
    assert tr.spread > 1e2 * (tr.states[0].max(axis=0) - tr.states[0].min(axis=0)).max()
    if np.all(np.isreal(gains.roots())):  # (-1, 3, 3): one real root, a clean rate
        rate = np.log(size[-1] / size[-101]) / 10.0
        assert rate == pytest.approx(growth, rel=1e-3)
    # Eq. tmp5 does not involve a: xbar = K2 x still agrees (with the first-order system's
    # limit) while x blows up; rounding now scales with |x|, not |xbar|.
    xbar = tr.states @ gains.K2
    first = periodic_prediction([-g.laplacian() for g in graphs], [0, 1, 2], 1, len(xbar) - 1, xbar[0], dt=0.1)
    tol = first.tol + len(xbar) * 4 * 20 * EPS * size.max() * np.abs(gains.K2).sum()
    assert tol < 1e-3 * np.abs(first.v_inf).max()
    np.testing.assert_allclose(xbar[-1], first.v_inf, atol=tol)


def test_union_without_root_gives_no_agreement():
    """Two groups {1, 2} and {3, 4} that never talk: each agrees with its own leader."""
    graphs = (Digraph.from_edges(4, [(2, 1)]), Digraph.from_edges(4, [(4, 3)]))
    schedule = PeriodicSchedule(graphs, 0.1)
    rep = check_ujqsc(schedule)
    assert not rep.ujqsc and rep.min_intervals is None and rep.union_roots == []
    rng = np.random.default_rng(9)
    sc = ChainScenario("split", ChainGains([1.0, 3.0, 3.0]), schedule, rng.uniform(-5, 5, (4, 4)), 60.0, 0.1)
    tr = reference.simulate(sc)
    K2, a1 = sc.gains.K2, sc.gains.a[0]
    xbar0 = tr.states[0] @ K2  # agents 1 and 3 hear nobody: their xbar never changes
    A, B = chain_matrices(4)
    loops = [chain_closed_loop(g.laplacian(), A, B, sc.gains.K1, K2) for g in graphs]
    pred = periodic_prediction(
        loops, [0, 1], 1, len(tr.times) - 1, tr.states[0].ravel(), dt=0.1, v_scale=np.abs(tr.states).max()
    )
    expected = np.array([xbar0[0], xbar0[0], xbar0[2], xbar0[2]]) / a1
    np.testing.assert_allclose(tr.final_state[:, 0], expected, atol=pred.tol)
    assert tr.spread >= abs(xbar0[0] - xbar0[2]) / a1 - pred.tol > 0.1
