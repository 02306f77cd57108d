"""The run request: every rule of a run checked once, in one place, for `mc.run` and the command line alike."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_checks import assert_one_line_error
from judgements import counting_judgements

import mjconsensus as mc
from mjconsensus.cli import main
from mjconsensus.simulation.request import make_request

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture
def judgements(monkeypatch):
    """How many times the theorem conditions are judged (each judgement is a list of failures)."""
    return counting_judgements(monkeypatch)


def test_the_conditions_are_judged_once_per_command_line_run(judgements, capsys):
    assert main(["run", "example3", "--duration", "5"]) == 0
    assert judgements == ["example3"]  # by the loader; the request, the summary and the printout reuse it
    assert "example3 on reference: completed" in capsys.readouterr().out


def test_a_scenario_changed_after_loading_is_judged_again(judgements):
    from dataclasses import replace

    sc = mc.load("example3", duration=5)
    mc.run(sc)
    assert judgements == ["example3"]
    mc.run(replace(sc, name="changed"))
    assert judgements == ["example3", "changed"]


def test_one_rule_one_message_named_as_the_caller_spells_it(capsys):
    with pytest.raises(
        ValueError, match=r"^controller= applies to the mujoco engine only; this run is on the reference"
    ):
        mc.run("example2", controller="native")
    code = main(["run", "example2", "--controller", "native"])
    assert_one_line_error(
        capsys, code, "error: --controller applies to the mujoco engine only; this run is on the reference"
    )
    with pytest.raises(ValueError, match=r"integrator='RK5': unknown integrator; expected one of RK4, Euler"):
        make_request("example1", integrator="RK5")
    with pytest.raises(ValueError, match=r"the mujoco engine simulates robot arms only; scenario 'example2' is lti"):
        make_request("example2", engine="mujoco")
    code = main(["run", "example2", "--engine", "mujoco"])
    assert_one_line_error(capsys, code, "error: the mujoco engine simulates robot arms only; example2 is lti")


def test_a_run_that_cannot_fit_in_memory_is_refused_by_the_api_too():
    sc = mc.load(EXAMPLES / "arms_50.toml", duration=1e5)  # 1e8 steps of 50 arms: terabytes
    with pytest.raises(ValueError, match=r"this run needs about .* of memory"):
        mc.run(sc)


def test_the_request_knows_its_steps_and_what_is_beyond_the_paper():
    req = make_request(EXAMPLES / "robots" / "realistic_arm.toml", duration=0.5)
    assert req.engine == "mujoco" and req.steps == round(0.5 / req.dt)
    assert req.beyond_paper and req.beyond_paper <= set(req.scenario.unproven)


class _NoAct(mc.Controller):
    pass


class _BadLevel(mc.Controller):
    level = "voltage"

    def act(self, obs, inbox):
        return obs.x[:, 0]


def test_the_controller_is_checked_in_the_request_whatever_the_caller():
    """A built-in name or an mc.Controller instance; anything else one line before any MuJoCo work."""
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    expected = r"expected one of auto, native, python or an mc.Controller instance"
    with pytest.raises(ValueError, match=rf"^controller='fast': unknown controller; {expected}$"):
        mc.run("example1", controller="fast")
    with pytest.raises(ValueError, match=rf"^controller='fast': unknown controller; {expected}$"):
        simulate_mujoco(mc.example1(), controller="fast")  # a direct call: the same rule, the same words
    with pytest.raises(
        ValueError, match=rf"^controller: {expected} \(an instance: _BadLevel\(\)\); got the class _BadLevel$"
    ):
        make_request("example1", controller=_BadLevel)
    with pytest.raises(ValueError, match=rf"^controller: {expected}; got dict$"):
        make_request("example1", controller={"act": None})
    with pytest.raises(ValueError, match=r"^controller _NoAct has no act\(obs, inbox\) method$"):
        make_request("example1", controller=_NoAct())
    with pytest.raises(
        ValueError, match=r"^controller _BadLevel: level must be one of 'protocol', 'torque', got 'voltage'$"
    ):
        mc.run("example1", controller=_BadLevel())
    assert make_request("example1", controller=mc.controllers.Consensus()).options["controller"] is not None
