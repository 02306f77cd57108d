"""MuJoCo against the exact reference: the observed order of each integrator, and the command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_checks import assert_one_line_error

from mjconsensus.cli import main
from mjconsensus.scenarios.examples import example1, example2
from mjconsensus.studies.compare import compare_engines, format_comparison

# One xdist worker for the whole module: its module fixture (the engine comparison) is computed once.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("engine_comparison")]


@pytest.fixture(scope="module")
def comparison():
    # 3 s: past the first switches and the large early transients; dt halved twice
    return compare_engines(example1(), integrators=("RK4", "Euler"), dts=(0.004, 0.002, 0.001), duration=3.0)


def test_rk4_is_fourth_order_and_euler_first(comparison):
    """Halving dt divides RK4's error by about 2^4 and Euler's by about 2 (asymptotic rates; the
    bands allow the next term of the error expansion, a relative O(dt) at these steps)."""
    orders = comparison.orders()
    assert 3.6 < orders["RK4"] < 4.4, orders
    assert 0.8 < orders["Euler"] < 1.2, orders
    rk4 = {c.dt: c.max_diff for c in comparison.cases if c.integrator == "RK4"}
    euler = {c.dt: c.max_diff for c in comparison.cases if c.integrator == "Euler"}
    assert all(rk4[dt] < euler[dt] * 1e-3 for dt in rk4)
    assert all(c.status == "completed" for c in comparison.cases)


def test_difference_per_arm_and_sample(comparison):
    from mjconsensus.simulation import reference

    case = comparison.cases[0]
    assert case.diff.shape == (len(case.times), 5) and case.diff[0].max() == 0.0  # the same start
    np.testing.assert_allclose(case.times, np.arange(len(case.times)) * case.dt)
    ref = reference.simulate(example1(duration=3.0, dt=case.dt))
    assert len(ref.times) == len(case.times)
    text = format_comparison(comparison)
    assert "RK4" in text and "Observed order" in text


def test_compare_command_writes_the_figure_and_json(tmp_path, capsys):
    fig, js = tmp_path / "cmp.png", tmp_path / "cmp.json"
    code = main(
        ["compare", "--duration", "1", "--dt", "0.004", "0.002", "--integrators", "RK4,implicit"]
        + ["--plot", str(fig), "--json", str(js), "--quiet"]
    )
    out = capsys.readouterr().out
    assert code == 0 and f"plot written to {fig}" in out
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and fig.stat().st_size > 30_000
    data = json.loads(js.read_text())
    assert [c["integrator"] for c in data["cases"]] == ["RK4", "RK4", "implicit", "implicit"]
    assert set(data["orders"]) == {"RK4", "implicit"}


def test_compare_refuses_what_mujoco_cannot_run(capsys, tmp_path):
    code = main(["compare", "example2", "--duration", "1"])
    assert_one_line_error(capsys, code, "robot arms only")
    code = main(["compare", "--integrators", "RK45"])
    assert_one_line_error(capsys, code, "--integrators", "RK4, Euler, implicit, implicitfast")
    code = main(["compare", "--plot", str(tmp_path / "x.jpg")])
    assert_one_line_error(capsys, code, ".png, .pdf or .svg")
    with pytest.raises(ValueError, match="robot arms only"):
        compare_engines(example2())


def test_the_reference_is_computed_once_per_dt(monkeypatch):
    """It depends on dt only; for arms with observers it is a DOP853 solve at 1e-12, the costly part."""
    from mjconsensus.simulation import reference

    calls = []
    real = reference.simulate

    def counted(sc, *args, **kwargs):
        calls.append(sc.dt)
        return real(sc, *args, **kwargs)

    monkeypatch.setattr(reference, "simulate", counted)
    res = compare_engines(example1(), integrators=("RK4", "Euler"), dts=(0.004, 0.002), duration=0.2)
    assert sorted(calls) == [0.002, 0.004] and len(res.cases) == 4


def test_compare_refuses_a_scenario_the_reference_cannot_simulate_first(capsys):
    """realistic_arm.toml's controller rate does not fit the default dt either; the reason to
    give first is that no exact reference exists for its effects, whatever the dt."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "robots" / "realistic_arm.toml"
    code = main(["compare", str(path)])
    err = assert_one_line_error(capsys, code, f"error: {path}: the reference engine cannot simulate sensing.noise_std")
    assert "rate_hz" not in err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (
            ["--dt", "0.0015", "--duration", "1"],
            "example1: --duration 1.0: expected a whole number of steps of dt = 0.0015",
        ),
        (["--dt", "0.004", "1e-300"], "example1: --duration 20.0: expected at most 1e+09 steps of dt = 1e-300 s"),
    ],
)
def test_compare_checks_every_dt_before_the_first_run_and_names_the_option(argv, needle, capsys, monkeypatch):
    from mjconsensus.simulation import mujoco_engine

    def refuse(*args, **kwargs):
        raise AssertionError("a MuJoCo run started")

    monkeypatch.setattr(mujoco_engine, "simulate_mujoco", refuse)
    assert_one_line_error(capsys, main(["compare", *argv]), needle)
