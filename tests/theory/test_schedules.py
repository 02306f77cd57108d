"""Switching signals, the UJQSC check against brute force, and the step grid."""

from __future__ import annotations

import numpy as np
import pytest
from linear_bounds import min_window_bruteforce, nx_roots, weights_from_edges

from mjconsensus.scenarios.examples import EXAMPLE1_GRAPHS, RING_GRAPHS, example1, example2, example3
from mjconsensus.theory.graphs import Digraph
from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, check_ujqsc, step_segments

G1, G2, G3 = (Digraph.from_edges(5, e, name=f"G{k + 1}") for k, e in enumerate(EXAMPLE1_GRAPHS))


def random_graphs(rng, n_agents, n_graphs, density):
    out = []
    for _ in range(n_graphs):
        w = np.where(rng.random((n_agents, n_agents)) < density, 1.0, 0.0)
        np.fill_diagonal(w, 0.0)
        out.append(Digraph(w))
    return tuple(out)


# --- periodic: sigma(t) = mod(10 t, 3) + 1 ---------------------------------------------


def test_periodic_sigma_holds_each_graph_for_a_tenth_of_a_second():
    s = PeriodicSchedule((G1, G2, G3), 0.1)
    for k in range(30):
        expected = k % 3  # G1 on [0, 0.1), G2 on [0.1, 0.2), ...
        for t in (k / 10, k / 10 + 0.05, k * 0.1, (k + 1) / 10 - 1e-6):
            assert s.index_at(t) == expected, t
    ivs = s.intervals(1.0)
    assert len(ivs) == 10
    for k, iv in enumerate(ivs):
        assert iv.start == pytest.approx(k / 10, abs=1e-12)
        assert iv.stop == pytest.approx((k + 1) / 10, abs=1e-12)
        assert iv.index == k % 3
    with pytest.raises(ValueError, match="time must be >= 0"):
        s.index_at(-0.1)


def test_periodic_custom_order_and_validation():
    s = PeriodicSchedule((G1, G2, G3), 0.5, order=(2, 0, 0))
    assert [s.index_at(t) for t in (0.0, 0.5, 1.0, 1.5, 2.0)] == [2, 0, 0, 2, 0]
    with pytest.raises(ValueError, match="dwell must be positive"):
        PeriodicSchedule((G1,), 0.0)
    with pytest.raises(ValueError, match="order must index"):
        PeriodicSchedule((G1, G2), 0.1, order=(0, 2))
    with pytest.raises(ValueError, match="graph 2 has 4 agents"):
        PeriodicSchedule((G1, Digraph.from_edges(4, [])), 0.1)


# --- the UJQSC check against brute force ----------------------------------------------


@pytest.mark.parametrize("factory", [example1, example2, example3])
def test_min_intervals_of_the_examples_match_brute_force(factory):
    sc = factory()
    s = sc.schedule
    n = s.n_agents
    weights = [g.weights for g in s.graphs]
    expected = min_window_bruteforce(list(s.order), weights, cyclic=True)
    rep = check_ujqsc(s)
    assert rep.ujqsc and rep.exact
    assert rep.min_intervals == expected
    assert rep.window_s == pytest.approx(expected * s.dwell)
    assert rep.union_roots == sorted(nx_roots(sum(weights)))
    # one interval fewer is not enough: some window of that many intervals has no root
    assert expected == 1 or not all(
        nx_roots(sum(weights[s.order[(i + j) % len(s.order)]] for j in range(expected - 1)))
        for i in range(len(s.order))
    )
    assert len(nx_roots(sum(weights))) > 0 and n == len(weights[0])


def test_example1_single_graphs_have_no_root():
    for edges in EXAMPLE1_GRAPHS:
        assert nx_roots(weights_from_edges(5, edges)) == []
    for edges in RING_GRAPHS:
        assert nx_roots(weights_from_edges(4, edges)) == []


@pytest.mark.parametrize("seed", range(12))
def test_min_intervals_on_random_periodic_schedules(seed):
    rng = np.random.default_rng(seed)
    n_agents, n_graphs = int(rng.integers(2, 7)), int(rng.integers(1, 5))
    graphs = random_graphs(rng, n_agents, n_graphs, 0.2)
    order = tuple(int(k) for k in rng.integers(0, n_graphs, size=int(rng.integers(1, 7))))
    s = PeriodicSchedule(graphs, 0.1, order=order)
    weights = [g.weights for g in graphs]
    rep = check_ujqsc(s)
    expected = min_window_bruteforce(list(order), weights, cyclic=True)
    assert rep.min_intervals == expected
    assert rep.ujqsc == (expected is not None)
    assert rep.union_roots == sorted(nx_roots(sum(weights[k] for k in set(order))))  # the graphs in the order only


def test_no_root_in_union_is_not_ujqsc():
    s = PeriodicSchedule((Digraph.from_edges(4, [(2, 1)]), Digraph.from_edges(4, [(4, 3)])), 0.1)
    rep = check_ujqsc(s)
    assert (rep.ujqsc, rep.min_intervals, rep.window_s, rep.union_roots) == (False, None, None, [])
    assert rep.as_dict()["union_roots_paper"] == []


def test_report_dict_uses_paper_numbering():
    rep = check_ujqsc(example1().schedule)
    d = rep.as_dict()
    assert d["union_roots_paper"] == [r + 1 for r in rep.union_roots]
    assert set(d) == {
        "ujqsc",
        "min_intervals",
        "window_s",
        "window_infimum_s",
        "union_roots_paper",
        "graphs_used_paper",
        "exact",
        "longest_rootless_stretch",
        "horizon",
    }


def test_non_periodic_check_needs_a_horizon():
    s = ExplicitSchedule((G1, G2), (0.0, 1.0), (0, 1))
    with pytest.raises(ValueError, match="horizon"):
        check_ujqsc(s)


# --- random switching ------------------------------------------------------------------


def ring_random(seed, **kw):
    graphs = tuple(Digraph.from_edges(4, e) for e in RING_GRAPHS)
    opts = dict(min_dwell=0.1, max_dwell=0.4, quantum=0.1) | kw
    return RandomSchedule(graphs, seed=seed, **opts)


@pytest.mark.parametrize("quantum", [0.1, 0.0])
def test_random_schedule_dwell_bounds_and_rounds(quantum):
    s = ring_random(4, quantum=quantum)
    ivs = s.intervals(30.0)
    assert ivs[0].start == 0.0 and ivs[-1].stop >= 30.0
    for a, b in zip(ivs, ivs[1:]):
        assert a.stop == b.start
    dwells = np.array([iv.stop - iv.start for iv in ivs])
    assert dwells.min() >= 0.1 - 1e-9 and dwells.max() <= 0.4 + 1e-9
    if quantum:
        np.testing.assert_allclose(dwells / 0.1, np.round(dwells / 0.1), atol=1e-9)
        np.testing.assert_allclose([iv.start / 0.1 for iv in ivs], np.round([iv.start / 0.1 for iv in ivs]), atol=1e-9)
    else:
        assert len(np.unique(np.round(dwells, 6))) > 10  # really continuous
    # every round visits every graph once
    n_rounds = len(ivs) // 4
    for r in range(n_rounds):
        assert sorted(iv.index for iv in ivs[4 * r : 4 * r + 4]) == [0, 1, 2, 3]


def test_random_schedule_is_deterministic_per_seed_and_prefix_consistent():
    a, b, c = ring_random(7), ring_random(7), ring_random(8)
    assert a.intervals(20.0) == b.intervals(20.0)
    assert a.intervals(20.0) != c.intervals(20.0)
    short, long = a.intervals(5.0), a.intervals(20.0)
    assert long[: len(short)] == short
    for iv in long[:40]:
        assert a.index_at(iv.start) == iv.index
        assert a.index_at(0.5 * (iv.start + iv.stop)) == iv.index


def test_random_schedule_is_ujqsc_with_the_documented_window():
    s = ring_random(3)
    horizon = 40.0
    ivs = s.intervals(horizon)
    weights = [g.weights for g in s.graphs]
    T = 2 * len(s.graphs) * s.max_dwell
    # Any window's union is smallest when it starts at a switch instant.
    for k, iv in enumerate(ivs):
        if iv.start + T > horizon:
            break
        active = {jv.index for jv in ivs[k:] if jv.start < iv.start + T - 1e-9}
        assert nx_roots(sum(weights[i] for i in active)), iv.start
    rep = check_ujqsc(s, horizon=horizon)
    assert rep.ujqsc and not rep.exact and rep.horizon == horizon
    assert rep.min_intervals == min_window_bruteforce([iv.index for iv in ivs], weights, cyclic=False)
    assert rep.window_s <= T + 1e-9


def test_random_schedule_validation():
    graphs = tuple(Digraph.from_edges(4, e) for e in RING_GRAPHS)
    with pytest.raises(ValueError, match="no root"):
        RandomSchedule(graphs[:2], seed=0, min_dwell=0.1, max_dwell=0.2)
    with pytest.raises(ValueError, match="min_dwell must be positive"):
        RandomSchedule(graphs, seed=0, min_dwell=0.0, max_dwell=0.2)
    with pytest.raises(ValueError, match="max_dwell must be >= min_dwell"):
        RandomSchedule(graphs, seed=0, min_dwell=0.3, max_dwell=0.2)
    s = RandomSchedule(graphs, seed=0, min_dwell=0.11, max_dwell=0.19, quantum=0.1)
    with pytest.raises(ValueError, match="no multiple of quantum"):
        s.intervals(1.0)


# --- explicit switching ----------------------------------------------------------------


def test_explicit_schedule_intervals_and_index():
    s = ExplicitSchedule((G1, G2, G3), (0.0, 0.5, 0.7), (2, 0, 1), min_dwell=0.2)
    assert [s.index_at(t) for t in (0.0, 0.49, 0.5, 0.69, 0.7, 100.0)] == [2, 2, 0, 0, 1, 1]
    ivs = s.intervals(2.0)
    assert [(iv.start, iv.stop, iv.index) for iv in ivs] == [(0.0, 0.5, 2), (0.5, 0.7, 0), (0.7, 2.0, 1)]


@pytest.mark.parametrize(
    "times, indices, min_dwell, match",
    [
        ((0.0, 0.5, 0.6), (0, 1, 2), 0.2, "below the minimum"),
        ((0.0, 0.5, 0.5), (0, 1, 2), 0.0, "strictly increasing"),
        ((0.1, 0.5), (0, 1), 0.0, "first switch time must be 0"),
        ((0.0, 0.5), (0, 3), 0.0, "indices must be in"),
        ((0.0, 0.5), (0,), 0.0, "equal length"),
        ((0.0, np.inf), (0, 1), 0.0, "finite"),
    ],
)
def test_explicit_schedule_validation(times, indices, min_dwell, match):
    with pytest.raises(ValueError, match=match):
        ExplicitSchedule((G1, G2, G3), times, indices, min_dwell=min_dwell)


def test_explicit_schedule_whose_last_graph_has_no_root_is_not_ujqsc():
    """The last graph holds forever: after the last switch every window sees only it."""
    a, b = Digraph.from_edges(3, [(2, 1)]), Digraph.from_edges(3, [(3, 2)])
    s = ExplicitSchedule((a, b), (0.0, 1.0, 2.0, 3.0), (0, 1, 0, 1))
    rep = check_ujqsc(s, horizon=100.0)
    assert not rep.ujqsc and rep.min_intervals is None
    # ...while ending on a graph that has a root is UJQSC
    c = Digraph.from_edges(3, [(2, 1), (3, 2)])
    s = ExplicitSchedule((a, b, c), (0.0, 1.0, 2.0), (0, 1, 2))
    rep = check_ujqsc(s, horizon=100.0)
    assert rep.ujqsc and rep.min_intervals == min_window_bruteforce(
        [0, 1, 2], [g.weights for g in (a, b, c)], cyclic=False
    )


# --- step grid -------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [0.1, 0.02, 0.01, 1e-3])
def test_step_segments_match_the_switching_signal(dt):
    s = PeriodicSchedule((G1, G2, G3), 0.1)
    n = int(round(1.0 / dt)) + 7  # not a whole number of dwells
    segs = step_segments(s, n, dt)
    assert segs[0][0] == 0 and segs[-1][1] == n
    per_step = np.empty(n, dtype=int)
    for a, b, g in segs:
        assert b > a
        per_step[a:b] = g
    for (_, b, g), (a2, _, g2) in zip(segs, segs[1:]):
        assert b == a2 and g != g2  # contiguous and merged
    spd = int(round(0.1 / dt))
    np.testing.assert_array_equal(per_step, (np.arange(n) // spd) % 3)


def test_step_segments_random_schedule_on_its_quantum_grid():
    s = ring_random(5)
    dt = 0.05
    n = 400
    segs = step_segments(s, n, dt)
    for a, b, g in segs:
        for k in range(a, b):
            assert s.index_at((k + 0.5) * dt) == g


@pytest.mark.parametrize("dt", [0.03, 0.07, 0.15])
def test_step_segments_rejects_switches_off_the_grid(dt):
    s = PeriodicSchedule((G1, G2, G3), 0.1)
    with pytest.raises(ValueError, match="not a multiple of dt"):
        step_segments(s, 100, dt)


def test_step_segments_rejects_bad_arguments():
    s = PeriodicSchedule((G1,), 0.1)
    with pytest.raises(ValueError):
        step_segments(s, -1, 0.1)
    with pytest.raises(ValueError):
        step_segments(s, 10, 0.0)


@pytest.mark.parametrize("factory", [example1, example2])
def test_window_infimum_against_time_windows(factory):
    """Any T above the infimum works for windows [t, t+T) at every t; T = infimum fails at a switch."""
    s = factory().schedule
    rep = check_ujqsc(s)
    weights = [g.weights for g in s.graphs]

    def window_has_root(t, T):
        ivs = [iv for iv in s.intervals(t + T + 1.0) if iv.start < t + T - 1e-12 and iv.stop > t + 1e-12]
        return bool(nx_roots(sum(weights[iv.index] for iv in ivs)))

    period = len(s.order) * s.dwell
    starts = np.linspace(0.0, period, 37)
    T_ok = rep.window_infimum_s + 1e-3
    assert all(window_has_root(t, T_ok) for t in starts)
    assert not all(window_has_root(k * s.dwell, rep.window_infimum_s) for k in range(len(s.order)))


# --- the union reported is that of the graphs the schedule uses --------------------------

RING = tuple(Digraph.from_edges(3, [e], name=f"G{k + 1}") for k, e in enumerate([(2, 1), (3, 2), (1, 3)]))


@pytest.mark.parametrize(
    "schedule, used, roots",
    [
        (PeriodicSchedule(RING, 0.1, order=(0,)), [0], []),  # 2 <- 1 alone: no root
        (PeriodicSchedule(RING, 0.1, order=(0, 1)), [0, 1], [0]),  # 3 <- 2 <- 1: root 1
        (PeriodicSchedule(RING, 0.1), [0, 1, 2], [0, 1, 2]),  # the ring
        (ExplicitSchedule(RING, (0.0, 0.3), (1, 0)), [0, 1], [0]),  # G3 is never active
        (ExplicitSchedule(RING, (0.0, 0.3, 2.0), (1, 0, 2)), [0, 1], [0]),  # G3 only after the horizon
    ],
)
def test_union_roots_are_those_of_the_graphs_used(schedule, used, roots):
    rep = check_ujqsc(schedule, horizon=None if isinstance(schedule, PeriodicSchedule) else 1.0)
    assert rep.used_graphs == used
    assert rep.union_roots == roots
    d = rep.as_dict()
    assert d["union_roots_paper"] == [r + 1 for r in roots] and d["graphs_used_paper"] == [k + 1 for k in used]
    assert not (rep.ujqsc and not roots)


def test_random_dwells_at_the_loaders_limit_are_drawn_without_listing_the_multiples():
    """10^9 multiples of the quantum (the loader's limit) would be an 8 GB array of choices."""
    s = RandomSchedule(RING, seed=0, min_dwell=0.01, max_dwell=1e7, quantum=0.01)
    ivs = s.intervals(1.0)
    assert ivs and all(0.01 <= iv.stop - iv.start <= 1e7 for iv in ivs)
    assert all(abs(iv.stop / 0.01 - round(iv.stop / 0.01)) < 1e-6 for iv in ivs)


# --- the window of a non-periodic schedule, against windows [t, t + T) in time ------------


def _window_has_root(schedule, weights, t, T, horizon):
    ivs = [iv for iv in schedule.intervals(horizon) if iv.start < t + T - 1e-12 and iv.stop > t + 1e-12]
    return bool(nx_roots(sum(weights[iv.index] for iv in ivs)))


# Example 1's graphs with G3 given a root of its own (2 reaches all), last from t = 2.1 s on.
G3_ROOTED = Digraph.from_edges(5, [(3, 2), (3, 4), (4, 5), (1, 3), (5, 2)], name="G3")
EXPLICIT_ENDS_ROOTED = ExplicitSchedule(
    (G1, G2, G3_ROOTED), (0.0, 0.123, 0.5, 0.77, 1.0, 1.3, 1.5, 2.0, 2.1), (0, 1, 2, 0, 1, 2, 0, 1, 2)
)


def test_explicit_schedule_window_is_the_longest_rootless_stretch_not_the_held_last_graph():
    """The last graph holds from 2.1 s to the 60 s horizon; it has a root, so it does not set the
    window (the old report said 'a window of 58.4 s', the last dwell plus the next longest)."""
    s = EXPLICIT_ENDS_ROOTED
    rep = check_ujqsc(s, horizon=60.0)
    assert rep.ujqsc and rep.exact and rep.min_intervals == 2
    assert rep.window_infimum_s == 0.5 and rep.rootless_stretch == (1.5, 2.0)  # G1 alone on [1.5, 2)
    assert rep.window_s == 0.6  # + the shortest dwell, G2 on [2, 2.1)
    weights = [g.weights for g in s.graphs]
    starts = sorted({iv.start for iv in s.intervals(60.0)} | set(np.linspace(0, 3, 61)))
    assert all(_window_has_root(s, weights, t, rep.window_infimum_s + 1e-6, 60.0) for t in starts)
    assert not _window_has_root(s, weights, 1.5, rep.window_infimum_s, 60.0)


@pytest.mark.parametrize("seed", range(6))
def test_random_schedule_window_against_time_windows(seed):
    s = ring_random(seed, quantum=0.05)
    horizon = 12.0
    rep = check_ujqsc(s, horizon=horizon)
    weights = [g.weights for g in s.graphs]
    ivs = s.intervals(horizon)
    assert rep.ujqsc and not rep.exact
    assert rep.min_intervals == min_window_bruteforce([iv.index for iv in ivs], weights, cyclic=False)
    T = rep.window_infimum_s
    inside = [iv.start for iv in ivs if iv.start + T + 1e-3 <= ivs[-1].stop]
    assert all(_window_has_root(s, weights, t, T + 1e-6, horizon) for t in inside)
    a, b = rep.rootless_stretch
    assert b - a == pytest.approx(T) and not _window_has_root(s, weights, a, T, horizon)
    assert rep.window_s == float(f"{rep.window_s:.12g}") and T < rep.window_s <= 2 * len(s.graphs) * s.max_dwell


@pytest.mark.parametrize("seed", range(20))
def test_explicit_schedule_window_on_random_graphs_against_brute_force(seed):
    rng = np.random.default_rng(seed)
    n_agents, n_graphs, n_switches = int(rng.integers(2, 6)), int(rng.integers(1, 5)), int(rng.integers(1, 12))
    graphs = random_graphs(rng, n_agents, n_graphs, 0.25)
    times = tuple(float(t) for t in np.concatenate([[0.0], np.cumsum(rng.integers(1, 6, size=n_switches - 1) * 0.1)]))
    s = ExplicitSchedule(graphs, times, tuple(int(k) for k in rng.integers(0, n_graphs, size=n_switches)))
    horizon = times[-1] + 1.0
    rep = check_ujqsc(s, horizon=horizon)
    ivs = s.intervals(horizon)
    weights = [g.weights for g in graphs]
    seq = [iv.index for iv in ivs]
    rooted = lambda a, b: bool(nx_roots(sum(weights[seq[i]] for i in range(a, b + 1))))
    expected_k = min_window_bruteforce(seq, weights, cyclic=False) if nx_roots(weights[seq[-1]]) else None
    assert rep.min_intervals == expected_k and rep.ujqsc == (expected_k is not None) and rep.exact
    if rep.ujqsc:
        longest = max(
            [ivs[b].stop - ivs[a].start for a in range(len(seq)) for b in range(a, len(seq)) if not rooted(a, b)],
            default=0.0,
        )
        assert rep.window_infimum_s == pytest.approx(longest, abs=1e-9)
        assert rep.window_s > rep.window_infimum_s
