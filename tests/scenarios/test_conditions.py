"""check_conditions is the one judge: a scenario built in Python and the same scenario written to
a file and loaded get the same verdict, condition by condition."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from broken_scenarios import X0, bad_observer_chain

import mjconsensus as mc
from mjconsensus.scenarios.examples import example1, example2, example3
from mjconsensus.theory.graphs import Digraph
from mjconsensus.theory.schedules import PeriodicSchedule

ROBOTS = Path(__file__).resolve().parents[2] / "examples" / "robots"


def test_the_issue_case_gets_the_observer_failure():
    failures = mc.check_conditions(bad_observer_chain())
    assert [f.field for f in failures] == ["observer.K3"]
    assert not failures[0].required
    assert "A + K3 C to be Hurwitz" in failures[0].reason and "Theorem 2" in failures[0].reason
    assert "found eigenvalues (0, 0, 0, 1)" in failures[0].reason


def _broken_scenarios():
    """One scenario per condition (and kind) that fails it, each built in Python."""
    ex1, ex2, ex3 = example1(duration=1.0), example2(duration=1.0), example3(duration=8)
    base = example1()
    output_feedback = mc.load(ROBOTS / "output_feedback.toml", duration=1.0)  # link angle, observer
    ring_without_root = PeriodicSchedule(
        tuple(Digraph.from_edges(5, e, name=f"G{k + 1}") for k, e in enumerate([[(2, 1)], [(1, 2)]])), 0.1
    )
    return {
        "observer-K3": bad_observer_chain(),
        "undetectable": mc.ChainScenario(
            "undetectable", base.gains, base.schedule, X0, 1.0, dt=0.01, C=[0, 0, 0, 1], K3=[-1, -1, -1, -1]
        ),
        "robot-gains": replace(ex1, gains=mc.ChainGains([-1.0, 3.0, 3.0])),
        "robot-no-root": replace(ex1, schedule=ring_without_root),
        "lti-observer": replace(ex2, K3=np.zeros(4)),
        "lti-undetectable": replace(ex2, C=np.array([1.0, 0, 0, 0])),  # A's double eigenvalue 0 is not seen
        "robot-observer-K3": replace(output_feedback, K3=np.array([1.0, 0, 0, 0])),  # A + K3 C: s^4 - s^3
        "discrete-observer": replace(ex3, K6=np.array([2.0, 0, 0, 0])),  # eigenvalues 2, 0, 0, 0
        "discrete-gains": replace(ex3, gains=mc.DiscreteGains([3.0, 3.0, 3.0])),
    }


BROKEN = _broken_scenarios()


def test_a_discrete_chain_is_detectable_whatever_it_measures():
    """No undetectable discrete case exists: the chain's A is nilpotent, every mode at 0, inside the unit
    circle, so (A, C) is detectable even for C = 0 (only K6 can break the observer condition)."""
    ex3 = example3(duration=8)
    for C in (np.zeros(4), np.array([0.0, 0, 0, 1])):
        assert [f.field for f in mc.check_conditions(replace(ex3, C=C))] == []


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_python_and_file_are_judged_alike(name, tmp_path):
    sc = BROKEN[name]
    failures = mc.check_conditions(sc)
    assert failures, f"{name}: expected a failed condition"
    path = tmp_path / f"{name}.toml"
    path.write_text(mc.dumps(sc))
    first = failures[0]
    with pytest.raises(mc.ScenarioError) as err:
        mc.load(path)
    assert err.value.field == first.field and first.reason in err.value.reason
    assert "\n" not in str(err.value)
    loaded = mc.load(path, allow_unproven=True)
    assert loaded.unproven == tuple(f.reason for f in failures)
    assert mc.check_conditions(loaded) == failures


def test_the_written_file_says_what_is_unproven():
    text = mc.dumps(bad_observer_chain())
    assert "# UNPROVEN (loads only with --allow-unproven): expected A + K3 C to be Hurwitz" in text


def test_a_required_condition_refuses_even_with_allow_unproven():
    """An uncontrollable (A, B): protocol tmp7 cannot be built (no canonical transform)."""
    ex2 = example2(duration=1.0)
    A = np.diag([-1.0, -2.0, -3.0, -4.0])
    sc = replace(ex2, A=A, B=np.array([1.0, 1.0, 1.0, 0.0]))
    failures = mc.check_conditions(sc)
    assert failures[0].field == "agent.B" and failures[0].required
    with pytest.raises(mc.ConditionsNotMet, match="agent.B"):
        mc.run(sc, allow_unproven=True)


def test_every_shipped_example_meets_its_conditions():
    for factory in (example1, example2, example3):
        assert mc.check_conditions(factory()) == []
