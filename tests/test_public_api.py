"""The public API, ``import mjconsensus as mc``, as a headless script uses it."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from broken_scenarios import bad_observer_chain

import mjconsensus as mc
from mjconsensus.cli import main

HEAVY = ("mujoco", "dm_control", "rerun", "matplotlib")


def _modules_after(code: str) -> list[str]:
    probe = f"import sys\n{code}\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return done.stdout.split()


@pytest.mark.slow
def test_import_is_lazy():
    """``import mjconsensus`` imports neither MuJoCo, rerun nor matplotlib; a reference run and
    its summary need none of them either."""
    assert _modules_after("import mjconsensus") == []
    script = (
        "import mjconsensus as mc\nres = mc.run('example2', duration=0.5)\nmc.summary(res)\nmc.topology(res.scenario)"
    )
    assert _modules_after(script) == []
    # the probe can fail: the figures' module imports matplotlib
    assert "matplotlib" in _modules_after("import mjconsensus.outputs.figures")


def test_a_plain_mujoco_run_imports_only_what_it_uses():
    """``mjconsensus run`` on MuJoCo with no outputs and no viewer imports MuJoCo, but not dm_control
    (the PyMJCF world is the tests' reference, not built by a run), rerun, matplotlib or the live stream."""
    unused = (
        "dm_control",
        "rerun",
        "matplotlib",
        "mjconsensus.outputs.live",
        "mjconsensus.simulation.pymjcf_reference",
    )
    probe = (
        "import sys\nfrom mjconsensus.cli import main\n"
        "code = main(['run', 'example1', '--duration', '0.05', '--no-progress'])\n"
        f"print('\\nimported:', code, 'mujoco' in sys.modules, *(m for m in {unused!r} if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.splitlines()[-1].split() == ["imported:", "0", "True"]


def test_all_names_are_documented_and_typed():
    for name in mc.__all__:
        if name == "__version__":
            continue
        obj = getattr(mc, name)
        assert (obj.__doc__ or "").strip(), f"mc.{name} has no docstring"
        if callable(obj) and not isinstance(obj, type):
            assert "return" in obj.__annotations__, f"mc.{name} has no return type hint"
    assert set(mc.__all__) <= set(dir(mc))


def test_unknown_load_keys_name_the_valid_ones():
    with pytest.raises(TypeError, match=r"unknown override 'durration'; expected one of duration, dt, seed"):
        mc.load("example1", durration=3)
    with pytest.raises(TypeError, match="fields: expected dotted field names"):
        mc.load("example1", fields={"schedule..dwell": 0.2})


def test_fields_overrides_set_any_field():
    sc = mc.load("example1", fields={"schedule.dwell": 0.2, "graphs[0].edges": [[2, 1], [3, 1], [4, 1], [5, 1]]})
    assert sc.schedule.dwell == 0.2
    assert sc.schedule.graphs[0].edges() == [(2, 1, 1.0), (3, 1, 1.0), (4, 1, 1.0), (5, 1, 1.0)]
    assert sc.unproven == ()
    with pytest.raises(mc.ScenarioError, match=r"schedule\.dwell \(overridden\): expected a dwell time .*found -1"):
        mc.load("example1", fields={"schedule.dwell": -1})
    # an override is validated like the file's own value, including the theorem conditions
    with pytest.raises(mc.ScenarioError, match=r"gains \(overridden\): Theorem 1 needs"):
        mc.load("example1", fields={"gains.a": [-1.0, 3.0, 3.0]})


@pytest.mark.parametrize(
    "key, pattern",
    [
        ("duration.x", r"override 'duration\.x': duration is not a table, so it has no field 'x'"),
        ("gains.a.x", r"override 'gains\.a\.x': gains\.a is not a table, so it has no field 'x'"),
        ("graphs[7].edges", r"override 'graphs\[7\]\.edges': graphs has no table at index 7"),
        ("name[0]", r"override 'name\[0\]': name has no entry at index 0"),
    ],
)
def test_a_dotted_override_into_a_non_table_is_one_line(key, pattern):
    with pytest.raises(mc.ScenarioError, match=pattern) as err:
        mc.load("example1", fields={key: 1})
    assert "\n" not in str(err.value)
    assert str(err.value).startswith("example1: ")  # the shipped name, not a path inside site-packages


def test_run_refuses_a_python_scenario_that_fails_a_condition():
    sc = bad_observer_chain()
    with pytest.raises(mc.ConditionsNotMet, match=r"'bad-observer': observer\.K3: expected A \+ K3 C to be Hurwitz"):
        mc.run(sc)
    res = mc.run(sc, allow_unproven=True)
    s = mc.summary(res)
    assert s["unproven"] == [f.reason for f in mc.check_conditions(sc)]
    # what the failed condition means: the observer error obeys de/dt = (A + K3 C) e, which grows like e^t
    err0 = np.max(np.abs(sc.s0 - sc.x0))
    assert s["final_estimate_error"] > 10 * err0


def test_run_judges_a_scenario_changed_after_loading():
    """dataclasses.replace keeps ``unproven`` from loading; run judges the scenario as it is now."""
    sc = mc.load("example1", duration=1)
    bad = replace(sc, gains=mc.ChainGains([-1.0, 3.0, 3.0]))
    with pytest.raises(mc.ConditionsNotMet, match="gains: Theorem 1 needs"):
        mc.run(bad, engine="reference")
    # loaded with allow_unproven, the failures it lists were accepted then and are not asked again
    accepted = mc.load("example1", duration=1, fields={"gains.a": [-1.0, 3.0, 3.0]}, allow_unproven=True)
    assert len(accepted.unproven) == 1
    assert mc.run(accepted, engine="reference").scenario.unproven == accepted.unproven


def test_run_takes_a_name_or_a_path(tmp_path):
    by_object = mc.run(mc.load("example2", duration=2))
    by_name = mc.run("example2", duration=2)
    path = tmp_path / "ex2.toml"
    path.write_text(mc.dumps(mc.load("example2")))
    by_path = mc.run(path, duration=2)
    for res in (by_name, by_path):
        assert res.engine == "reference" and res.duration == 2
        np.testing.assert_array_equal(res.trajectory.states, by_object.trajectory.states)
    with pytest.raises(mc.ScenarioError, match=r"example1: duration \(overridden\)"):
        mc.run("example1", duration=0.0015)


def test_wrong_arguments_to_run_and_topology_say_what_is_accepted():
    """A misspelt keyword names run()'s keywords, not an internal function; a scenario of the wrong
    type is a TypeError naming what is accepted; topology takes a name or a path as run does."""
    import inspect

    from mjconsensus.simulation.mujoco_engine import simulate_mujoco
    from mjconsensus.simulation.runner import MUJOCO_OPTIONS, RUN_KEYWORDS

    with pytest.raises(TypeError, match=r"unexpected keyword argument 'duraton'; its keywords are engine, duration"):
        mc.run("example1", duraton=1)
    for call in (mc.run, mc.topology):
        with pytest.raises(
            TypeError, match=r"a scenario object .*a shipped name or the path of a scenario file; got int"
        ):
            call(42)
    with pytest.raises(ValueError, match="controller= applies to the mujoco engine only"):
        mc.run("example2", controller="native")
    passed = {"scenario", "duration", "dt", "progress"}  # what run() gives simulate_mujoco itself
    assert set(MUJOCO_OPTIONS) == set(inspect.signature(simulate_mujoco).parameters) - passed
    assert set(RUN_KEYWORDS) == set(inspect.signature(mc.run).parameters) - {"scenario", "engine_options"}
    by_name, by_object = mc.topology("example1"), mc.topology(mc.load("example1"))
    assert by_name == by_object and by_name.ujqsc
    shipped = Path(__file__).resolve().parents[1] / "examples" / "robots" / "output_feedback.toml"
    assert mc.topology(shipped).ujqsc and mc.topology(str(shipped)) == mc.topology(shipped)  # a path, as mc.run


def test_summary_is_the_json_the_command_writes(tmp_path, capsys):
    path = tmp_path / "s.json"
    assert main(["run", "example3", "--duration", "20", "--summary", str(path)]) == 0
    capsys.readouterr()
    written = json.loads(path.read_text())
    ours = mc.summary(mc.run("example3", duration=20))
    mc.write_summary(mc.run("example3", duration=20), tmp_path / "api.json")
    again = json.loads((tmp_path / "api.json").read_text())
    mine = json.loads(ours.to_json())
    assert mine == ours.to_dict() == dict(ours)  # the typed summary reads as the JSON's dict
    for d in (mine, again, written):
        d.pop("wall_time_s")
    assert mine == written == again


# Modules whose public functions still lack some type hints; being reworked by the open issues on
# the robots (10), sweeps (11), outputs (12) and live viewing (13). Remove a module from this set
# once its functions are typed: the test below then keeps it so.
NOT_YET_TYPED: set[str] = set()


def _public_functions():
    import importlib
    import inspect
    import pkgutil

    for info in pkgutil.walk_packages(mc.__path__, "mjconsensus."):
        if info.name.endswith("__main__") or info.name in NOT_YET_TYPED:
            continue
        module = importlib.import_module(info.name)
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name, None)
            if inspect.isclass(obj) and obj.__module__ == module.__name__:
                for attr, fn in vars(obj).items():
                    if inspect.isfunction(fn) and not attr.startswith("_"):
                        yield f"{info.name}.{name}.{attr}", fn, getattr(obj, attr)
            elif inspect.isfunction(obj) and obj.__module__ == module.__name__:
                yield f"{info.name}.{name}", obj, obj


def test_public_functions_have_type_hints_and_docstrings():
    import inspect

    missing = []
    for where, fn, bound in _public_functions():
        sig = inspect.signature(fn)
        untyped = [
            p for p, v in sig.parameters.items() if v.annotation is inspect.Parameter.empty and p not in ("self", "cls")
        ]
        if sig.return_annotation is inspect.Signature.empty or untyped or not inspect.getdoc(bound):
            missing.append(
                f"{where}: {'no return type; ' if sig.return_annotation is inspect.Signature.empty else ''}"
                f"{'untyped ' + ', '.join(untyped) + '; ' if untyped else ''}{'' if inspect.getdoc(bound) else 'no docstring'}"
            )
    assert not missing, "\n".join(missing)
