"""MuJoCo against the exact reference: the observed order of each integrator, and the command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_checks import assert_one_line_error

from mjconsensus.cli import main
from mjconsensus.scenarios.examples import example1, example2
from mjconsensus.studies.compare import compare_engines, format_comparison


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
