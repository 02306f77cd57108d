"""[[graphs]] generate = "ring" | "star" | "random" in scenario files: loaded for the file's N,
scaled by an agent.count override, written out resolved, and every bad field refused in one line."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_texts import ARMS

from mjconsensus.scenarios.loader import ScenarioError, loads
from mjconsensus.scenarios.writer import dumps
from mjconsensus.theory.families import family
from mjconsensus.theory.graphs import is_quasi_strongly_connected, union


def test_a_generated_family_is_the_theory_family_for_the_files_n():
    sc = loads(ARMS, file="arms.toml")
    expected = family("random", 6, split=3, edges_per_agent=2, seed=5)
    assert [g.name for g in sc.schedule.graphs] == ["G1", "G2", "G3"]
    for got, want in zip(sc.schedule.graphs, expected):
        np.testing.assert_array_equal(got.weights, want.weights)
    assert sc.unproven == ()  # the periodic schedule over the family is UJQSC


@pytest.mark.parametrize("n", [2, 3, 17, 60])
def test_the_agent_count_is_an_override_the_graphs_and_state_follow(n):
    sc = loads(
        ARMS, file="arms.toml", overrides={"agent.count": n, "graphs[0].edges_per_agent": 1, "graphs[0].split": 1}
    )
    assert sc.n_agents == n and sc.q0.shape == (n, 4)
    assert all(g.n == n for g in sc.schedule.graphs)
    assert is_quasi_strongly_connected(union(sc.schedule.graphs))


def test_families_mix_with_listed_graphs_and_number_on():
    text = ARMS.replace(
        '[[graphs]]\ngenerate = "random"\nedges_per_agent = 2\nsplit = 3\nseed = 5\n',
        '[[graphs]]\nedges = [[2, 1]]\n\n[[graphs]]\ngenerate = "ring"\nsplit = 2\nname = "ring"\n\n'
        '[[graphs]]\ngenerate = "star"\nweight = 0.5\n',
    ).replace("dwell = 0.1", "dwell = 0.1\norder = [1, 2, 3, 4]")
    sc = loads(text, file="mixed.toml")
    assert [g.name for g in sc.schedule.graphs] == ["G1", "ring 1", "ring 2", "G4"]
    assert sc.schedule.graphs[3].edges() == [(i, 1, 0.5) for i in range(2, 7)]
    assert sc.schedule.order == (0, 1, 2, 3)


def test_dumps_writes_the_generated_edges_out():
    sc = loads(ARMS, file="arms.toml")
    again = loads(dumps(sc), file="again.toml")
    for a, b in zip(sc.schedule.graphs, again.schedule.graphs):
        np.testing.assert_array_equal(a.weights, b.weights)


REFUSED = {
    "unknown family": (
        {"graphs[0].generate": "tree"},
        r"graphs\[0\]\.generate \(overridden\): expected one of 'ring', 'star', 'random', found string 'tree'",
    ),
    "edges with generate": (
        {"graphs[0].edges": [[2, 1]]},
        r"graphs\[0\]\.edges \(overridden\): unknown field here: a generated family has no edges",
    ),
    "random fields on a ring": (
        {"graphs[0].generate": "ring"},
        r"graphs\[0\]\.edges_per_agent: unknown field here: 'edges_per_agent' applies to generate = 'random' only, this is 'ring'",
    ),
    "more senders than agents": (
        {"agent.count": 2},
        r"graphs\[0\]\.edges_per_agent: expected a whole number 1\.\.1 of distinct agents each agent receives from \(N = 2 agents\), found 2",
    ),
    "one agent": (
        {"agent.count": 1, "graphs[0].edges_per_agent": 1},
        r"graphs\[0\]\.generate: expected at least 2 agents for random graphs",
    ),
    "split beyond the edges": (
        {"graphs[0].split": 13},
        r"graphs\[0\]\.split \(overridden\): expected a whole number 1\.\.12 of graphs to deal the edges into \(no graph left empty: this family has 12 edges for N = 6 agents\), found 13",
    ),
    "negative seed": (
        {"graphs[0].seed": -1},
        r"graphs\[0\]\.seed \(overridden\): expected a non-negative integer seed, found -1",
    ),
    "zero weight": (
        {"graphs[0].weight": 0},
        r"graphs\[0\]\.weight \(overridden\): expected a positive weight for every edge, found 0",
    ),
    "split on listed edges": (
        {"graphs[0]": {"edges": [[2, 1]], "split": 2}},
        r"graphs\[0\]\.split \(overridden\): unknown field here: 'split' belongs to a generated family",
    ),
    "state does not fit n": (
        {"agent.count": 4, "initial.q_link": [0.0] * 6},
        r"initial\.q_link \(overridden\): expected a list of 4 numbers",
    ),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_bad_families_are_refused_in_one_line(case):
    overrides, pattern = REFUSED[case]
    with pytest.raises(ScenarioError, match=r"^arms\.toml: " + pattern) as info:
        loads(ARMS, file="arms.toml", overrides=overrides)
    assert "\n" not in str(info.value)
