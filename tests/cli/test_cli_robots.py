"""`mjconsensus run` and `show` on the robot examples of docs/robots.md."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from test_cli_core import assert_one_line_error

import mjconsensus as mc
from mjconsensus.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "robots"


@pytest.mark.parametrize("name", ["output_feedback", "realistic_arm", "weak_motor"])
def test_shipped_robot_examples_load_and_show(name, capsys):
    path = EXAMPLES / f"{name}.toml"
    assert main(["show", str(path)]) == 0
    out = capsys.readouterr().out
    assert "# BEYOND THE PAPER (runs, not proven)" in out
    assert mc.dumps(mc.loads(out)) == out


def test_reference_engine_refuses_an_effect_in_one_line(capsys):
    path = EXAMPLES / "realistic_arm.toml"
    code = main(["run", str(path), "--engine", "reference", "--duration", "0.1"])
    assert_one_line_error(
        capsys,
        code,
        f"error: {path}: --engine reference: sensing.",
        ": the reference engine simulates the ideal arms only",
    )


def test_summary_of_a_realistic_run(tmp_path, capsys):
    summary = tmp_path / "s.json"
    code = main(["run", str(EXAMPLES / "realistic_arm.toml"), "--duration", "0.5", "--summary", str(summary)])
    assert code == 0
    out = capsys.readouterr().out
    assert "largest torque applied: 500 N m" in out and "messages lost: " in out
    assert "beyond what the paper proves: sensing.noise_std = 0.0001" in out
    s = json.loads(summary.read_text())
    assert s["peak_torque"] == 500.0  # the 500 N m motor saturates in the first second
    assert s["seeds"] == {"sensing": 1, "network": 1, "plant": 1}
    assert 0 < s["messages_lost_fraction"] < 0.05
    assert s["messages_sent"] == 3 * (
        500 - 2
    )  # three edges on, a message due at each sample taken from the delay (2) on
    assert s["peak_torque_requested"] > 500  # the protocol asks more than the motor gives
    assert any("consensus is not proven" in r for r in s["unproven"])


def test_output_feedback_runs_on_the_reference_engine(tmp_path, capsys):
    summary = tmp_path / "s.json"
    path = EXAMPLES / "output_feedback.toml"
    assert main(["run", str(path), "--engine", "reference", "--duration", "0.5", "--summary", str(summary)]) == 0
    s = json.loads(summary.read_text())
    assert s["engine"] == "reference" and len(s["final_estimate"]) == 5 and s["final_estimate_error"] > 0


def test_a_diverged_observer_is_named_by_arm_not_by_mujocos_actuator_number(tmp_path, capsys):
    """Observer roots far beyond what dt = 1 ms can integrate: MuJoCo's BADCTRL names an observer
    actuator by its 0-based number; the message names the arm and the observer state (1..4)."""
    text = (EXAMPLES / "output_feedback.toml").read_text()
    huge = tmp_path / "huge_observer.toml"
    huge.write_text(text.replace("roots = [-4.0, -5.0, -6.0, -7.0]", "roots = [-4e5, -5e5, -6e5, -7e5]"))
    code = main(["run", str(huge), "--duration", "0.1", "--allow-unproven", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "MuJoCo warned BADCTRL" in err, err
    assert re.search(r"CTRL at observer state [1-4] of arm [1-5] \(MuJoCo's ACTUATOR \d+\)", err), err
    assert not re.search(r"at ACTUATOR \d", err)  # no number of MuJoCo's left unexplained
