"""Generated graph families: the edges each promises, and a union with a root."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from mjconsensus.scenarios.examples import RING_GRAPHS
from mjconsensus.theory.families import family, random_edges, ring_edges, star_edges
from mjconsensus.theory.graphs import Digraph, is_quasi_strongly_connected, roots, union


def test_the_ring_of_four_split_in_four_is_the_graphs_of_examples_2_and_3():
    ours = family("ring", 4, split=4)
    theirs = [Digraph.from_edges(4, e) for e in RING_GRAPHS]
    for a, b in zip(ours, theirs):
        np.testing.assert_array_equal(a.weights, b.weights)


@pytest.mark.parametrize("n", [1, 2, 3, 7])
def test_ring_and_star_edges(n):
    assert ring_edges(n) == ([] if n == 1 else [(i % n + 1, i) for i in range(1, n + 1)])
    assert star_edges(n) == [(i, 1) for i in range(2, n + 1)]
    # A directed cycle is strongly connected (every agent a root); a star has agent 1 as its only root.
    ring, star = union(family("ring", n)), union(family("star", n))
    assert roots(ring) == list(range(n))
    assert roots(star) == [0]


@pytest.mark.parametrize("n, per, seed", [(2, 1, 0), (5, 1, 3), (5, 4, 3), (40, 2, 11), (200, 3, 5)])
def test_random_edges_give_every_agent_its_senders_and_a_rooted_union(n, per, seed):
    edges = random_edges(n, per, np.random.default_rng(seed))
    assert len(edges) == len(set(edges)) == n * per
    assert all(i != j and 1 <= i <= n and 1 <= j <= n for i, j in edges)
    for i in range(1, n + 1):
        assert sum(1 for r, _ in edges if r == i) == per
    g = nx.DiGraph([(j, i) for i, j in edges])  # networkx edges point from sender to receiver
    reaches_all = [v for v in g if len(nx.descendants(g, v)) == n - 1]
    assert reaches_all, "no agent reaches every other"
    graphs = family("random", n, split=3 if n * per >= 3 else 1, edges_per_agent=per, seed=seed)
    assert is_quasi_strongly_connected(union(graphs))
    assert all(np.count_nonzero(G.weights) >= 1 for G in graphs)  # dealt round: none left empty
    assert sum(np.count_nonzero(G.weights) for G in graphs) == n * per


def test_random_family_is_seeded():
    a = family("random", 30, split=2, edges_per_agent=2, seed=4)
    b = family("random", 30, split=2, edges_per_agent=2, seed=4)
    c = family("random", 30, split=2, edges_per_agent=2, seed=5)
    assert all(np.array_equal(x.weights, y.weights) for x, y in zip(a, b))
    assert not all(np.array_equal(x.weights, y.weights) for x, y in zip(a, c))


def _random_edges_as_documented(n: int, per: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """The module docstring's procedure, written plainly (as the family was first written)."""
    order = rng.permutation(n)
    edges = []
    for pos, i in enumerate(order):
        senders = {int(order[rng.integers(0, pos)])} if pos else set()
        others = np.setdiff1d(np.arange(n), [i, *senders])
        senders |= {int(j) for j in rng.choice(others, size=per - len(senders), replace=False)}
        edges += [(int(i) + 1, j + 1) for j in senders]
    return sorted(edges)


@pytest.mark.parametrize("n, per", [(2, 1), (3, 2), (5, 1), (5, 4), (17, 3), (300, 2)])
def test_a_seed_gives_the_same_random_edges_as_the_plain_procedure(n, per):
    """The edges of a seed stay what they were (a sweep's graphs, its case ids and results)."""
    for seed in range(4):
        expected = _random_edges_as_documented(n, per, np.random.default_rng(seed))
        assert random_edges(n, per, np.random.default_rng(seed)) == expected, seed


def test_a_split_ring_is_rooted_only_jointly():
    graphs = family("ring", 6, split=3)
    assert not any(is_quasi_strongly_connected(G) for G in graphs)
    assert is_quasi_strongly_connected(union(graphs))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(kind="tree", n=3), "unknown graph family 'tree'"),
        (dict(kind="ring", n=3, split=0), "split must be at least 1"),
        (dict(kind="random", n=3), "needs a seed"),
        (dict(kind="random", n=3, seed=1, edges_per_agent=3), r"edges_per_agent must be in 1\.\.2 for 3 agents"),
    ],
)
def test_bad_family_arguments_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        family(**kwargs)
