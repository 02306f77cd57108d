"""Directed weighted communication graphs: Laplacians, unions and connectivity.

Convention (docs/paper.md): ``weights[i, j] = alpha^{ij} > 0`` means agent ``i`` receives
from agent ``j`` (edge ``j -> i``). Agents are 0..N-1 in code and 1..N in the paper;
:func:`Digraph.from_edges` takes the paper's 1-based numbering.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Digraph",
    "laplacian",
    "union",
    "roots",
    "source_groups",
    "is_quasi_strongly_connected",
    "is_strongly_connected",
    "reachable_from",
]


@dataclass(frozen=True, eq=False)
class Digraph:
    """A digraph on ``n`` agents given by its weight matrix.

    Attributes:
      weights: ``(n, n)`` array, ``weights[i, j] = alpha^{ij} >= 0`` is the weight with which
        agent ``i`` receives from agent ``j``. Zero diagonal (no self-loops).
      name: optional label (e.g. ``"G1"``).
    """

    weights: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        w = np.array(self.weights, dtype=float)
        if w.ndim != 2 or w.shape[0] != w.shape[1] or w.shape[0] == 0:
            raise ValueError(f"weights must be a non-empty square matrix, got shape {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ValueError("weights must be finite")
        if np.any(w < 0):
            i, j = np.argwhere(w < 0)[0]
            raise ValueError(f"negative weight {w[i, j]} on edge {j + 1}->{i + 1} (paper numbering)")
        if np.any(np.diag(w) != 0):
            i = int(np.flatnonzero(np.diag(w))[0])
            raise ValueError(f"self-loop on agent {i + 1} (paper numbering): the paper assumes none")
        w.setflags(write=False)
        object.__setattr__(self, "weights", w)

    @classmethod
    def from_edges(
        cls,
        n: int,
        edges: Iterable[Sequence[float]],
        *,
        name: str = "",
        one_based: bool = True,
    ) -> Digraph:
        """Build from ``(receiver, sender)`` or ``(receiver, sender, weight)`` tuples.

        ``(2, 1)`` is the paper's ``2 <- 1``: agent 2 receives from agent 1 (1-based by
        default; ``one_based=False`` for code numbering).
        """
        if int(n) != n or n < 1:
            raise ValueError(f"number of agents must be a positive integer, got {n!r}")
        n = int(n)
        w = np.zeros((n, n))
        off = 1 if one_based else 0
        for e in edges:
            if len(e) not in (2, 3):
                raise ValueError(f"edge must be (receiver, sender[, weight]), got {tuple(e)!r}")
            i, j = e[0], e[1]
            weight = float(e[2]) if len(e) == 3 else 1.0
            for a in (i, j):
                if int(a) != a or not (off <= a < n + off):
                    lo, hi = off, n - 1 + off
                    raise ValueError(f"edge {tuple(e)!r}: agent {a!r} does not exist (agents are {lo}..{hi})")
            if i == j:
                raise ValueError(f"edge {tuple(e)!r}: self-loop on agent {i}")
            if not np.isfinite(weight) or weight <= 0:
                raise ValueError(f"edge {tuple(e)!r}: weight must be positive and finite, got {weight}")
            w[int(i) - off, int(j) - off] += weight
        return cls(w, name=name)

    @property
    def n(self) -> int:
        return self.weights.shape[0]

    def edges(self, *, one_based: bool = True) -> list[tuple[int, int, float]]:
        """``(receiver, sender, weight)`` for every edge, 1-based by default."""
        off = 1 if one_based else 0
        return [(int(i) + off, int(j) + off, float(self.weights[i, j])) for i, j in np.argwhere(self.weights > 0)]

    def laplacian(self) -> np.ndarray:
        """``L[i, i] = sum_j alpha^{ij}``, ``L[i, j] = -alpha^{ij}`` (see :func:`laplacian`)."""
        return laplacian(self.weights)


def laplacian(weights: np.ndarray) -> np.ndarray:
    """``L[i, i] = sum_j alpha^{ij}``, ``L[i, j] = -alpha^{ij}`` (row sums zero)."""
    w = np.asarray(weights, dtype=float)
    return np.diag(w.sum(axis=1)) - w


def union(graphs: Iterable[Digraph]) -> Digraph:
    """Union graph: an edge is present if it is present in any graph (weights add)."""
    graphs = list(graphs)
    if not graphs:
        raise ValueError("union of no graphs")
    n = graphs[0].n
    if any(g.n != n for g in graphs):
        raise ValueError("all graphs must have the same number of agents")
    total = np.zeros((n, n))
    for g in graphs:  # one matrix at a time: stacking them all would double the memory of many large graphs
        total += g.weights
    return Digraph(total, name="+".join(g.name for g in graphs if g.name))


def reachable_from(weights: np.ndarray, source: int) -> np.ndarray:
    """Boolean mask of nodes reachable from ``source`` along directed paths (source included).

    An edge ``j -> i`` exists where ``weights[i, j] > 0``.
    """
    adj = np.asarray(weights) > 0
    seen = np.zeros(adj.shape[0], dtype=bool)
    seen[source] = True
    frontier = [source]
    out = [np.flatnonzero(adj[:, j]) for j in range(adj.shape[0])]  # out-neighbours of j
    while frontier:
        j = frontier.pop()
        for i in out[j]:
            if not seen[i]:
                seen[i] = True
                frontier.append(int(i))
    return seen


def _strong_components(n: int, tail: np.ndarray, head: np.ndarray) -> np.ndarray:
    """Strongly connected component of each of ``n`` nodes (labels 0..), edges ``tail -> head``.

    Tarjan's algorithm without recursion, ``O(N + E)``; numpy and plain Python only, so that a
    run does not import scipy's sparse graphs (a third of the command's start-up) for this.
    """
    order = np.argsort(tail, kind="stable")
    succ = np.asarray(head)[order].tolist()
    start = np.searchsorted(np.asarray(tail)[order], np.arange(n + 1)).tolist()
    index = [-1] * n
    low = [0] * n
    label = [-1] * n
    on_stack = [False] * n
    stack: list[int] = []
    counter = components = 0
    for root in range(n):
        if index[root] >= 0:
            continue
        work = [(root, start[root])]  # (node, next edge to look at)
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack[root] = True
        while work:
            v, k = work[-1]
            if k < start[v + 1]:
                work[-1] = (v, k + 1)
                w = succ[k]
                if index[w] < 0:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack[w] = True
                    work.append((w, start[w]))
                elif on_stack[w] and index[w] < low[v]:
                    low[v] = index[w]
                continue
            work.pop()
            if work:
                u = work[-1][0]
                if low[v] < low[u]:
                    low[u] = low[v]
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    label[w] = components
                    if w == v:
                        break
                components += 1
    return np.array(label, dtype=np.int64)


def source_groups(graph: Digraph | np.ndarray) -> list[list[int]]:
    """Strongly connected groups of agents (0-based) that no agent outside them reaches.

    These are the components of the condensation with no incoming edge; the graph has a
    root iff there is exactly one, and then its members are the roots. ``O(N + E)``.
    """
    w = graph.weights if isinstance(graph, Digraph) else np.asarray(graph)
    n = w.shape[0]
    receiver, sender = np.nonzero(w > 0)
    label = _strong_components(n, sender, receiver)  # edges j -> i
    has_incoming = np.zeros(label.max() + 1, dtype=bool)
    cross = label[sender] != label[receiver]
    has_incoming[label[receiver[cross]]] = True
    return [np.flatnonzero(label == c).tolist() for c in np.flatnonzero(~has_incoming)]


def roots(graph: Digraph | np.ndarray) -> list[int]:
    """Root (centre) nodes, 0-based: nodes with a directed path to every other node."""
    groups = source_groups(graph)
    return groups[0] if len(groups) == 1 else []


def is_quasi_strongly_connected(graph: Digraph | np.ndarray) -> bool:
    """True if the graph has at least one root (a spanning tree rooted at some node)."""
    return len(roots(graph)) > 0


def is_strongly_connected(graph: Digraph | np.ndarray) -> bool:
    """True if every node is a root."""
    w = graph.weights if isinstance(graph, Digraph) else np.asarray(graph)
    return len(roots(w)) == w.shape[0]
