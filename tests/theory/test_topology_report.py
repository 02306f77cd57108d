"""``print(mc.topology(...))`` is what ``mjconsensus topology`` prints, numbered 1..N; the
attributes stay 0-based and ``as_dict()`` is the command's JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import mjconsensus as mc
from mjconsensus.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SCENARIOS = [
    "example1",
    "example2",
    "example3",
    *(str(EXAMPLES / f) for f in ("arms_explicit_schedule.toml", "arms_random_schedule.toml", "discrete.toml")),
]


@pytest.mark.parametrize("spec", SCENARIOS, ids=lambda s: Path(s).stem)
def test_the_printed_report_is_the_command_s_text(spec, capsys):
    assert main(["topology", spec]) == 0
    printed = capsys.readouterr().out
    print(mc.topology(spec))
    assert capsys.readouterr().out == printed
    assert main(["topology", "--json", spec]) == 0
    assert json.loads(capsys.readouterr().out) == mc.topology(spec).as_dict()


def test_the_text_is_1_based_and_the_attributes_0_based():
    # agent 3 is the only root: 3 -> 1 -> 2 (edges [receiver, sender] in the paper's numbering)
    w = np.zeros((3, 3))
    w[0, 2] = w[1, 0] = 1.0
    sc = mc.ChainScenario(
        name="star",
        gains=mc.ChainGains([2.0, 3.0]),
        schedule=mc.PeriodicSchedule([mc.Digraph(w)], 0.1),
        x0=np.zeros((3, 3)),
        duration=1.0,
        dt=0.01,
    )
    report = mc.topology(sc)
    assert isinstance(report, mc.UJQSCReport) and report.union_roots == [2] and report.used_graphs == [0]
    assert str(report).splitlines()[0] == "star: 1 graphs on 3 agents (numbered 1..N)"
    assert str(report).splitlines()[-1] == "roots of the union of the graphs the schedule uses (G1): 3"
    assert report.as_dict()["union_roots_paper"] == [3]
