"""The typed summary: a frozen record that prints as the command prints and writes the JSON it writes."""

from __future__ import annotations

import dataclasses
import json

import pytest

import mjconsensus as mc
from mjconsensus.cli import main


@pytest.fixture(scope="module")
def arms():
    return mc.summary(mc.run("example1", duration=0.05))


def test_the_summary_is_frozen_typed_and_reads_like_its_json(arms):
    assert isinstance(arms, mc.RunSummary)
    with pytest.raises(dataclasses.FrozenInstanceError):
        arms.status = "diverged"  # type: ignore[misc]
    assert arms.status == arms["status"] == "completed" and arms.steps == 50
    data = json.loads(arms.to_json())
    assert data == json.loads(json.dumps(arms.to_dict())) and set(data) == set(arms)
    assert "time_to_agreement_s" in arms and arms["time_to_agreement_s"] is None  # arms: null when never reached
    assert "final_estimate" not in arms and arms.get("final_estimate") is None  # no observer: not in the JSON
    with pytest.raises(KeyError):
        arms["final_estimate"]
    assert "beyond_paper" not in data and "discrete" not in data  # what only the printout uses


def test_the_json_names_the_columns_of_the_final_state(arms):
    data = json.loads(arms.to_json())
    assert data["final_state_columns"] == ["x1", "x2", "x3", "x4"]
    assert data["final_state_units"] == ["rad", "rad/s", "rad/s^2", "rad/s^3"]
    assert [row[0] for row in data["final_state"]] == data["final_q_link"]  # x1 is the link angle
    discrete = mc.summary(mc.run("example3", duration=4))
    assert discrete["final_state_columns"] == ["x1", "x2", "x3", "x4"] and "final_state_units" not in discrete


@pytest.mark.parametrize("name", ["example2", "example3"])
def test_the_command_prints_format_text(name, capsys):
    assert main(["run", name, "--duration", "4"]) == 0
    printed = capsys.readouterr().out
    s = mc.summary(mc.run(name, duration=4))
    text = s.format_text()
    _, rest = text.split("\n", 1)  # the first line has the wall time, which differs between runs
    assert rest in printed and printed.startswith(f"{name} on reference: completed")
    assert ("the agents measure x3" in text) == (name == "example2")  # C picks the altitude out in Example 2
