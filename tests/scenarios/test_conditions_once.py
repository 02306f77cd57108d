"""check_conditions judges a scenario once: loading, running and the command's report share one
verdict, and a scenario changed by ``dataclasses.replace`` is judged afresh."""

from __future__ import annotations

from dataclasses import replace

from judgements import counting_judgements

import mjconsensus.scenarios.conditions as conditions
from mjconsensus.cli import main
from mjconsensus.scenarios.examples import example1
from mjconsensus.theory.gains import ChainGains


def test_a_command_judges_its_scenario_once(monkeypatch, tmp_path, capsys):
    judged = counting_judgements(monkeypatch)
    assert main(["run", "example1", "--duration", "0.05", "--summary", str(tmp_path / "s.json")]) == 0
    assert judged == ["example1"]  # loader, runner and the command's report: one verdict


def test_a_changed_scenario_is_judged_again_and_unproven_does_not_count(monkeypatch):
    judged = counting_judgements(monkeypatch)
    sc = example1(duration=1.0)
    first = conditions.check_conditions(sc)
    assert conditions.check_conditions(replace(sc, unproven=("anything",))) == first
    assert len(judged) == 1
    bad = replace(sc, gains=ChainGains([-1.0, 2.0, 3.0]))  # not Hurwitz
    failures = conditions.check_conditions(bad)
    assert len(judged) == 2 and [f.field for f in failures] == ["gains"] and first == []
    q0 = sc.q0.copy()
    q0[0, 0] += 1.0
    assert conditions.check_conditions(replace(sc, q0=q0)) == [] and len(judged) == 3  # another start, judged
    failures.clear()  # the caller's list is its own
    assert [f.field for f in conditions.check_conditions(bad)] == ["gains"] and len(judged) == 3
