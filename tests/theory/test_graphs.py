"""Digraphs: edge convention, Laplacian, roots and connectivity against networkx."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from linear_bounds import nx_roots, to_networkx

from mjconsensus.theory.graphs import (
    Digraph,
    is_quasi_strongly_connected,
    is_strongly_connected,
    laplacian,
    reachable_from,
    roots,
    union,
)


@st.composite
def weight_matrices(draw, max_n=8):
    n = draw(st.integers(1, max_n))
    density = draw(st.sampled_from([0.1, 0.25, 0.5]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    w = np.where(rng.random((n, n)) < density, rng.uniform(0.1, 3.0, (n, n)), 0.0)
    np.fill_diagonal(w, 0.0)
    return w


def test_from_edges_is_receiver_sender_one_based():
    g = Digraph.from_edges(3, [(2, 1)])  # 2 <- 1: agent 2 receives from agent 1
    expected = np.zeros((3, 3))
    expected[1, 0] = 1.0
    np.testing.assert_array_equal(g.weights, expected)
    assert g.edges() == [(2, 1, 1.0)]
    assert g.edges(one_based=False) == [(1, 0, 1.0)]
    g0 = Digraph.from_edges(3, [(1, 0, 2.5)], one_based=False)
    np.testing.assert_array_equal(g0.weights, 2.5 * expected)


def test_laplacian_convention_small_example():
    # alpha^{21} = 1, alpha^{23} = 2, alpha^{32} = 0.5 (paper numbering)
    g = Digraph.from_edges(3, [(2, 1, 1.0), (2, 3, 2.0), (3, 2, 0.5)])
    expected = np.array([[0.0, 0, 0], [-1, 3, -2], [0, -0.5, 0.5]])
    np.testing.assert_array_equal(g.laplacian(), expected)


@settings(max_examples=60, deadline=None, database=None)
@given(weight_matrices())
def test_laplacian_rows_and_entries(w):
    L = laplacian(w)
    n = w.shape[0]
    for i in range(n):
        assert L[i, i] == pytest.approx(sum(w[i, j] for j in range(n)), rel=1e-15, abs=0)
        for j in range(n):
            if i != j:
                assert L[i, j] == -w[i, j]
    np.testing.assert_allclose(L.sum(axis=1), 0.0, atol=8 * n * np.finfo(float).eps * max(1.0, w.max()))
    # in-degree (weighted) in networkx's j -> i graph is the diagonal
    g = to_networkx(w)
    np.testing.assert_allclose(np.diag(L), [g.in_degree(i, weight="weight") for i in range(n)], rtol=1e-15)


@settings(max_examples=150, deadline=None, database=None)
@given(weight_matrices())
def test_roots_and_connectivity_match_networkx(w):
    g = to_networkx(w)
    expected_roots = sorted(nx_roots(w))
    assert sorted(roots(w)) == expected_roots
    assert sorted(roots(Digraph(w))) == expected_roots
    assert is_quasi_strongly_connected(Digraph(w)) == bool(expected_roots)
    assert is_strongly_connected(Digraph(w)) == nx.is_strongly_connected(g)
    for s in range(w.shape[0]):
        reach = set(np.flatnonzero(reachable_from(w, s)).tolist())
        assert reach == nx.descendants(g, s) | {s}


def test_roots_on_named_shapes():
    chain = Digraph.from_edges(4, [(2, 1), (3, 2), (4, 3)])  # 1 -> 2 -> 3 -> 4
    assert roots(chain) == [0]
    two_leaders = Digraph.from_edges(3, [(3, 1), (3, 2)])
    assert roots(two_leaders) == [] and not is_quasi_strongly_connected(two_leaders)
    cycle = Digraph.from_edges(3, [(2, 1), (3, 2), (1, 3)])
    assert roots(cycle) == [0, 1, 2] and is_strongly_connected(cycle)
    assert roots(Digraph(np.zeros((1, 1)))) == [0]
    assert roots(Digraph(np.zeros((2, 2)))) == []


def test_union_adds_weights():
    g1 = Digraph.from_edges(3, [(2, 1)], name="G1")
    g2 = Digraph.from_edges(3, [(2, 1, 2.0), (3, 2)], name="G2")
    u = union([g1, g2])
    np.testing.assert_array_equal(u.weights, g1.weights + g2.weights)
    assert u.name == "G1+G2"
    assert roots(u) == [0]
    with pytest.raises(ValueError, match="same number of agents"):
        union([g1, Digraph.from_edges(4, [])])
    with pytest.raises(ValueError, match="no graphs"):
        union([])


def test_weights_are_read_only():
    g = Digraph.from_edges(2, [(2, 1)])
    with pytest.raises(ValueError):
        g.weights[0, 1] = 1.0


@pytest.mark.parametrize(
    "edges, match",
    [
        ([(1, 1)], "self-loop"),
        ([(2, 1, -1.0)], "weight must be positive"),
        ([(2, 1, 0.0)], "weight must be positive"),
        ([(2, 1, float("nan"))], "weight must be positive"),
        ([(4, 1)], "does not exist"),
        ([(0, 1)], "does not exist"),
        ([(2, 1.5)], "does not exist"),
        ([(2,)], "receiver, sender"),
    ],
)
def test_from_edges_rejects_bad_edges(edges, match):
    with pytest.raises(ValueError, match=match):
        Digraph.from_edges(3, edges)


def test_from_edges_zero_based_range():
    with pytest.raises(ValueError, match=r"agents are 0\.\.2"):
        Digraph.from_edges(3, [(3, 0)], one_based=False)


@pytest.mark.parametrize(
    "w, match",
    [
        (np.array([[0.0, -1.0], [0.0, 0.0]]), "negative weight"),
        (np.array([[1.0, 0.0], [0.0, 0.0]]), "self-loop on agent 1"),
        (np.zeros((2, 3)), "square"),
        (np.zeros((0, 0)), "non-empty"),
        (np.array([[0.0, np.inf], [0.0, 0.0]]), "finite"),
    ],
)
def test_digraph_rejects_bad_weights(w, match):
    with pytest.raises(ValueError, match=match):
        Digraph(w)


def test_negative_weight_message_names_edge_in_paper_numbering():
    w = np.zeros((3, 3))
    w[2, 0] = -0.5  # 3 <- 1
    with pytest.raises(ValueError, match=r"edge 1->3"):
        Digraph(w)


def test_from_edges_rejects_bad_agent_count():
    with pytest.raises(ValueError, match="positive integer"):
        Digraph.from_edges(0, [])
