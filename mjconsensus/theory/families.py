"""Graph families generated for any number of agents N: a ring, a star, random graphs.

A scenario whose agent count changes (a sweep over N) cannot list its edges; a family gives
them from N. The edges of a family are dealt into ``split`` graphs, which a schedule switches
among: none of them need be rooted alone, their union is (for every family here), so a
periodic or random schedule over them is uniformly jointly quasi-strongly connected.

Edges are ``(receiver, sender)`` pairs in the paper's numbering 1..N (``(i, j)``: agent i
receives from agent j).

- ring: ``i+1 <- i`` for i = 1..N-1 and ``1 <- N`` (a directed cycle); edge k goes to graph
  ``k mod split``, so the ring of four split in four is Examples 2 and 3's graphs.
- star: ``i <- 1`` for i = 2..N (agent 1 leads); edge k to graph ``k mod split``.
- random (seeded): every agent receives from ``edges_per_agent`` distinct others. In a random
  order of the agents, each but the first receives one of them from an agent earlier in the
  order (a spanning tree rooted at the first, so the union has a root); the others are drawn
  uniformly. The edges are shuffled and dealt round the ``split`` graphs, so none is left
  empty while there are at least ``split`` edges.
"""

from __future__ import annotations

import numpy as np

from mjconsensus.theory.graphs import Digraph

__all__ = ["FAMILIES", "ring_edges", "star_edges", "random_edges", "family"]

FAMILIES = ("ring", "star", "random")


def ring_edges(n: int) -> list[tuple[int, int]]:
    """The directed cycle ``2 <- 1, 3 <- 2, ..., 1 <- N`` (no edge for N = 1)."""
    return [(i % n + 1, i) for i in range(1, n + 1)] if n > 1 else []


def star_edges(n: int) -> list[tuple[int, int]]:
    """Agent 1 sends to every other: ``i <- 1`` for i = 2..N."""
    return [(i, 1) for i in range(2, n + 1)]


def random_edges(n: int, edges_per_agent: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Every agent receives from ``edges_per_agent`` distinct others, the union rooted (module docstring).

    Sorted by receiver, then sender.
    """
    if not 1 <= edges_per_agent <= n - 1:
        raise ValueError(f"edges_per_agent must be in 1..{n - 1} for {n} agents, got {edges_per_agent}")
    order = rng.permutation(n)
    agents = np.arange(n)
    edges = []
    for pos, i in enumerate(order):
        senders = {int(order[rng.integers(0, pos)])} if pos else set()
        others = np.delete(agents, sorted({int(i), *senders}))  # every agent but i and its tree sender, in order
        senders |= {int(j) for j in rng.choice(others, size=edges_per_agent - len(senders), replace=False)}
        edges += [(int(i) + 1, j + 1) for j in senders]
    return sorted(edges)


def family(
    kind: str,
    n: int,
    *,
    split: int = 1,
    edges_per_agent: int = 1,
    seed: int | None = None,
    weight: float = 1.0,
    names: list[str] | None = None,
) -> tuple[Digraph, ...]:
    """The ``split`` graphs of family ``kind`` (in :data:`FAMILIES`) on ``n`` agents, all weights ``weight``.

    ``seed`` (random only) seeds ``numpy.random.default_rng``; ``names`` labels the graphs.
    """
    if kind not in FAMILIES:
        raise ValueError(f"unknown graph family {kind!r}; expected one of {', '.join(FAMILIES)}")
    if split < 1:
        raise ValueError(f"split must be at least 1, got {split}")
    if kind == "random":
        if seed is None:
            raise ValueError("a random family needs a seed")
        rng = np.random.default_rng(seed)
        edges = random_edges(n, edges_per_agent, rng)
        where = rng.permutation(len(edges)) % split
    else:
        edges = ring_edges(n) if kind == "ring" else star_edges(n)
        where = np.arange(len(edges)) % split
    w = np.zeros((split, n, n))
    for (i, j), g in zip(edges, where):
        w[g, i - 1, j - 1] = weight
    names = names or [f"{kind} {g + 1}" for g in range(split)]
    return tuple(Digraph(w[g], name=names[g]) for g in range(split))
