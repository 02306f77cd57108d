"""The command on the numerical core (reference engine only; MuJoCo is tested elsewhere)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_checks import assert_one_line_error  # also imported from here by other test modules
from linear_bounds import min_window_bruteforce

from mjconsensus.cli import main
from mjconsensus.scenarios.examples import example1, example2, example3
from mjconsensus.simulation import reference
from mjconsensus.simulation.trajectory import spread


def test_topology_json_example1(capsys):
    assert main(["topology", "example1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    s = example1().schedule
    expected = min_window_bruteforce(list(s.order), [g.weights for g in s.graphs], cyclic=True)
    assert d["scenario"] == "example1"
    assert d["ujqsc"] is True and d["exact"] is True
    assert d["min_intervals"] == expected
    assert d["window_s"] == pytest.approx(expected * 0.1)
    assert d["union_roots_paper"] == [1, 2, 3, 4, 5]


def test_topology_text(capsys):
    assert main(["topology", "example2"]) == 0
    out = capsys.readouterr().out
    s = example2().schedule
    expected = min_window_bruteforce(list(s.order), [g.weights for g in s.graphs], cyclic=True)
    assert "4 graphs on 4 agents" in out
    assert "quasi-strongly connected: yes" in out
    assert f"min_intervals: {expected} " in out


def test_run_example2_summary(tmp_path, capsys):
    path = tmp_path / "sub" / "summary.json"
    code = main(["run", "example2", "--duration", "30", "--dt", "0.05", "--summary", str(path)])
    out = capsys.readouterr().out
    assert code == 0
    assert f"summary written to {path}" in out
    s = json.loads(path.read_text())
    assert s["scenario"] == "example2" and s["engine"] == "reference" and s["status"] == "completed"
    assert s["duration"] == 30.0 and s["dt"] == 0.05 and s["steps"] == 600
    assert s["time_reached"] == pytest.approx(30.0)
    assert isinstance(s["wall_time_s"], float) and s["wall_time_s"] > 0
    final = np.array(s["final_state"])
    est = np.array(s["final_estimate"])
    assert final.shape == (4, 4) and est.shape == (4, 4)
    tr = reference.simulate(example2(), duration=30.0, dt=0.05)
    np.testing.assert_array_equal(final, tr.final_state)  # JSON floats round-trip exactly
    np.testing.assert_array_equal(est, tr.estimates[-1])
    assert s["spread"] == spread(final)
    assert s["final_estimate_error"] == np.abs(est - final).max()


def test_run_example3(tmp_path, capsys):
    path = tmp_path / "s.json"
    assert main(["run", "example3", "--summary", str(path)]) == 0
    out = capsys.readouterr().out
    assert "example3 on reference: completed, 160 steps" in out
    s = json.loads(path.read_text())
    sc = example3()
    assert s["seed"] == sc.seed and s["steps"] == 160 and s["dt"] == 1
    final = np.array(s["final_state"])
    assert final.shape == (4, 4)
    np.testing.assert_array_equal(final, reference.simulate(sc).final_state)
    assert s["spread"] < 1e-9 * np.abs(final).max()


def test_run_example1_on_reference_engine(tmp_path, capsys):
    path = tmp_path / "s.json"
    assert (
        main(["run", "example1", "--engine", "reference", "--duration", "2", "--dt", "0.1", "--summary", str(path)])
        == 0
    )
    out = capsys.readouterr().out
    header, *rows = out.split("final joint angles and velocities:\n")[1].splitlines()[:6]
    assert header.split() == ["q_link", "[rad]", "q_rotor", "[rad]", "dq_link", "[rad/s]", "dq_rotor", "[rad/s]"]
    assert [r.split()[:2] for r in rows] == [["arm", str(i)] for i in range(1, 6)]
    s = json.loads(path.read_text())
    assert s["engine"] == "reference" and s["steps"] == 20
    tr = reference.simulate(example1(duration=2.0, dt=0.1))
    np.testing.assert_array_equal(s["final_q_link"], tr.joints[-1, :, 0])
    np.testing.assert_array_equal(s["final_q_rotor"], tr.joints[-1, :, 2])
    assert s["spread_q_link"] == spread(tr.joints[-1, :, 0])


@pytest.mark.parametrize("argv", [["run", "nosuch"], ["topology", "nosuch"], ["topology", "nosuch", "--json"]])
def test_unknown_scenario(argv, capsys):
    assert_one_line_error(capsys, main(argv), "unknown scenario 'nosuch'", "example1")


@pytest.mark.parametrize(
    "argv, needle",
    [
        ([], "a command is needed"),
        (["run", "example2", "--dt", "-1"], "positive"),
        (["run", "example2", "--duration", "abc"], "expected a number"),
        (["run", "example2", "--engine", "bogus"], "invalid choice"),
        (["run", "example3", "--dt", "0.5"], "dt = 1 step"),
        (
            ["run", "example1", "--engine", "reference", "--duration", "0.9", "--dt", "0.03"],
            "--dt 0.03: dt = 0.03 s does not divide",
        ),
        (["run", "example2", "--duration", "1.05", "--dt", "0.1"], "whole number of steps"),
        (["run", "example1", "--dt", "1e-300"], "example1: --dt 1e-300: expected at most 1e+09 steps over the"),
        (["run", "example2", "--engine", "mujoco"], "robot arms only"),
        (["run", "example3", "--duration", "10.5"], "whole number of steps"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    assert_one_line_error(capsys, main(argv), needle)


def test_topology_reports_the_union_of_the_graphs_used_only(tmp_path, capsys):
    """order = [1] uses G1 (2 <- 1) alone: no root, although the three declared graphs form a ring."""
    text = (
        'duration = 1.0\ndt = 0.01\n[agent]\nkind = "chain"\ncount = 3\norder = 3\n[gains]\na = [1.0, 2.0]\n'
        "[[graphs]]\nedges = [[2, 1]]\n[[graphs]]\nedges = [[3, 2]]\n[[graphs]]\nedges = [[1, 3]]\n"
        '[schedule]\nkind = "periodic"\ndwell = 0.1\norder = [1]\n[initial]\nx = [[1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]]\n'
    )
    path = tmp_path / "one.toml"
    path.write_text(text)
    assert main(["topology", str(path)]) == 0
    out = capsys.readouterr().out
    assert "connected: no" in out
    assert "roots of the union of the graphs the schedule uses (G1): none" in out
    assert main(["topology", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["union_roots_paper"] == [] and d["graphs_used_paper"] == [1]


CHAIN5 = (
    'duration = {duration}\ndt = 0.001\n[agent]\nkind = "chain"\ncount = 5\norder = 2\n[gains]\na = [1.0]\n'
    "[[graphs]]\nedges = [[2, 1], [4, 1], [5, 3]]\n[[graphs]]\nedges = [[1, 5], [2, 3], [2, 4]]\n"
    "[[graphs]]\nedges = [[3, 2], [3, 4], [4, 5], [1, 3], [5, 2]]\n[schedule]\n{schedule}\n"
    "[initial]\nx = [[1.0, 0], [2.0, 0], [3.0, 0], [4.0, 0], [5.0, 0]]\n"
)


def test_topology_window_of_an_explicit_schedule_ending_on_a_rooted_graph(tmp_path, capsys):
    """G3 has a root alone and holds from 2.1 s to the end: it must not set the window (was 58.4 s)."""
    switches = "[[0.0, 1], [0.123, 2], [0.5, 3], [0.77, 1], [1.0, 2], [1.3, 3], [1.5, 1], [2.0, 2], [2.1, 3]]"
    path = tmp_path / "expl.toml"
    path.write_text(CHAIN5.format(duration=60.0, schedule=f'kind = "explicit"\nswitches = {switches}'))
    assert main(["topology", str(path)]) == 0
    out = capsys.readouterr().out
    assert "yes (exact: one graph holds after the last switch, at 2.1 s)" in out
    assert "a window of 0.6 s always suffices" in out
    assert "every window length T > 0.5 s (the longest stretch whose graphs' union has no root: [1.5, 2) s)" in out
    assert "from t = 2.1 s on the last graph, G3, holds and has a root by itself" in out
    assert "58.4" not in out


def test_topology_prints_and_writes_windows_without_float_noise(tmp_path, capsys):
    """Sums of random dwells carry rounding (0.6000000000000023); the report rounds to 12 digits."""
    path = tmp_path / "rand.toml"
    path.write_text(
        CHAIN5.format(
            duration=20.0, schedule='kind = "random"\nseed = 11\nmin_dwell = 0.05\nmax_dwell = 0.205\nquantum = 0.01'
        )
    )
    assert main(["topology", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("window_s", "window_infimum_s"):
        assert d[key] == float(f"{d[key]:.12g}") and len(repr(d[key])) <= 6, d[key]
    assert main(["topology", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"a window of {d['window_s']!r} s suffices within the 20 s checked" in out
    assert f"T > {d['window_infimum_s']!r} s" in out
    assert "by construction every window of 2 p max_dwell = 1.23 s holds a whole round of the 3 graphs" in out


def test_the_text_summary_labels_components(capsys):
    assert main(["run", "example3"]) == 0
    out = capsys.readouterr().out
    header, *rows = out.split("final state (x1..x4 of each agent; the agents measure x1):\n")[1].splitlines()[:5]
    assert header.split() == ["x1", "x2", "x3", "x4"]
    final = reference.simulate(example3()).final_state
    for i, row in enumerate(rows):
        label, number, *values = row.split()
        assert (label, number) == ("agent", str(i + 1))
        np.testing.assert_allclose([float(v) for v in values], final[i], rtol=1e-5)  # printed to 6 digits


@pytest.mark.parametrize(
    "argv, usage",
    [
        (["run", "example1", "--bogus"], "usage: mjconsensus run SCENARIO [options]; see 'mjconsensus run --help'"),
        (["run"], "usage: mjconsensus run SCENARIO [options]; see 'mjconsensus run --help'"),
        (["topology", "--json"], "usage: mjconsensus topology SCENARIO [options]; see 'mjconsensus topology --help'"),
        (["bench", "--arms", "0"], "usage: mjconsensus bench [options]; see 'mjconsensus bench --help'"),
        (["frobnicate"], "usage: mjconsensus COMMAND ... [options]; see 'mjconsensus --help'"),
        ([], "usage: mjconsensus COMMAND ... [options]; see 'mjconsensus --help'"),
    ],
)
def test_a_usage_error_prints_the_usage_of_its_subcommand(argv, usage, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.splitlines()[1:] == [usage]
    helped = usage.split("see '")[1].rstrip("'").split()[1:]  # the --help the line points to works
    with pytest.raises(SystemExit) as done:
        main(helped)
    assert done.value.code == 0 and "usage: mjconsensus" in capsys.readouterr().out


def test_an_error_in_a_valid_command_line_is_one_line(capsys):
    """The command line parsed; what it asked for is wrong: no usage line."""
    assert main(["run", "example1", "--dt", "0.0015"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "mjconsensus: error: example1: --dt 0.0015: dt = 0.0015 s does not divide the scenario's dwell time "
        "of 0.1 s (schedule.dwell)\n"
    )


def test_version(capsys):
    import mjconsensus

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == f"mjconsensus {mjconsensus.__version__}\n"


def test_an_unknown_name_suggests_the_nearest(capsys):
    assert_one_line_error(capsys, main(["run", "exampel2"]), "did you mean 'example2'?")
    assert_one_line_error(capsys, main(["show", "zzz"]), "unknown scenario 'zzz'")


def test_the_final_state_table_keeps_its_columns_apart(tmp_path, capsys):
    """Example 2 ends with states like -1.87258e-12 beside 1.99031e-13: every row must still split
    into its agent and m numbers, equal to the summary's to the 6 digits printed; the headline
    gives one spread per component (they have units of their own)."""
    path = tmp_path / "s.json"
    assert main(["run", "example2", "--summary", str(path)]) == 0
    out = capsys.readouterr().out
    final = json.loads(path.read_text())["final_state"]
    rows = [line.split() for line in out.splitlines() if line.startswith("agent ")]
    assert [r[:2] for r in rows] == [["agent", str(i + 1)] for i in range(4)]
    for row, state in zip(rows, final):
        assert [float(x) for x in row[2:]] == [float(f"{x:.6g}") for x in state]
    spreads = np.ptp(np.array(final), axis=0)
    headline = ", ".join(f"x{j + 1} {v:.3e}" for j, v in enumerate(spreads))
    assert f"spread of the final states (max_i - min_i): {headline}\n" in out
    assert "x1..x4 of each agent; the agents measure x3" in out  # C = (0, 0, 1, 0): the altitude


def test_an_arm_summary_leads_with_the_link_angle_spread(capsys):
    assert main(["run", "example1", "--engine", "reference", "--duration", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert (
        lines[1].startswith("spread of the link angles (max_i - min_i): ") and " rad, of the rotor angles " in lines[1]
    )
    assert not any("spread of the final states" in line for line in lines)
