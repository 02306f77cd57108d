"""Sweep files: expansion (grid x random draws, in order, seeded), stable case ids, and refusals
(of the file and of any case, before anything runs) in one line naming file, case and field."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from cli_checks import assert_one_line_error
from sweep_texts import BOTH_ENGINES, write_sweep

from mjconsensus.cli import main
from mjconsensus.studies.sweep import SweepError, load_sweep, loads_sweep
from mjconsensus.studies.sweep_run import case_task, run_case


def test_grid_times_draws_in_order_with_the_same_draws_at_every_point(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, BOTH_ENGINES))
    assert sweep.axes == ("engine", "agent.count", "agent.mass", "initial.seed")
    assert sweep.grid_axes == ("engine", "agent.count", "agent.mass") and sweep.random_axes == ("initial.seed",)
    assert len(sweep.cases) == 2 * 2 * 2 * 3
    assert [c.index for c in sweep.cases] == list(range(24))
    first = sweep.cases[0].values
    assert first["engine"] == "reference" and first["agent.count"] == 3 and first["agent.mass"] == 1.2
    assert sweep.cases[3].values["agent.mass"] == 1.5  # the last grid axis is the fastest, after the draws
    assert sweep.cases[12].values["engine"] == "mujoco"
    draws = [c.values["initial.seed"] for c in sweep.cases[:3]]
    for k in range(0, 24, 3):
        assert [c.values["initial.seed"] for c in sweep.cases[k : k + 3]] == draws
    assert all(0 <= d <= 1000 for d in draws) and len(set(draws)) == 3
    assert {c.engine for c in sweep.cases} == {"reference", "mujoco"}
    assert all(c.fields["duration"] == 1.0 for c in sweep.cases)  # [set] reaches every case
    assert sweep.cases[0].seeds == {"initial": draws[0], "schedule": None, "graphs": [5]}


@pytest.mark.slow
def test_draws_are_seeded_and_integers_include_both_ends(tmp_path):
    text = 'base = "arms.toml"\n[random]\ncount = 40\nseed = 3\n"initial.seed" = { integers = [0, 1] }\n'
    text += '"agent.mass" = { uniform = [0.5, 1.5] }\n"agent.gravity" = { loguniform = [1.0, 100.0] }\n'
    a = load_sweep(write_sweep(tmp_path, text))
    b = load_sweep(write_sweep(tmp_path, text))
    assert [c.values for c in a.cases] == [c.values for c in b.cases]
    assert {c.values["initial.seed"] for c in a.cases} == {0, 1}
    assert all(0.5 <= c.values["agent.mass"] < 1.5 for c in a.cases)
    assert all(1.0 <= c.values["agent.gravity"] <= 100.0 for c in a.cases)
    other = load_sweep(write_sweep(tmp_path, text.replace("seed = 3", "seed = 4")))
    assert [c.values for c in other.cases] != [c.values for c in a.cases]


@pytest.mark.slow
def test_case_ids_are_stable_distinct_and_change_with_the_version(tmp_path, monkeypatch):
    path = write_sweep(tmp_path, BOTH_ENGINES)
    ids = [c.case_id for c in load_sweep(path).cases]
    assert ids == [c.case_id for c in load_sweep(path).cases]
    assert len(set(ids)) == len(ids) and all(len(i) == 16 for i in ids)
    monkeypatch.setattr(sys.modules["mjconsensus"], "__version__", "9.9.9")
    assert not set(ids) & {c.case_id for c in load_sweep(path).cases}


def test_unquoted_dotted_keys_are_fields_and_a_table_value_replaces_a_table(tmp_path):
    text = 'base = "arms.toml"\n[set]\nschedule.dwell = 0.2\n[grid]\ngains = [{ roots = [-1, -1, -1] }, { a = [2.0, 3.0, 3.0] }]\n'
    sweep = load_sweep(write_sweep(tmp_path, text))
    assert sweep.cases[0].fields == {"schedule.dwell": 0.2, "gains": {"roots": [-1, -1, -1]}}
    assert sweep.axes == ("gains",)


def test_a_sweep_with_no_axes_is_one_case(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, 'base = "arms.toml"\n'))
    assert len(sweep.cases) == 1 and sweep.cases[0].values == {} and sweep.cases[0].describe() == "no axes"


def test_a_shipped_base_by_name():
    sweep = loads_sweep('base = "example1"\n[grid]\n"schedule.dwell" = [0.1, 0.2]\n', file="s.toml")
    assert sweep.base_name == "example1" and len(sweep.cases) == 2
    assert sweep.base_label == "example1"  # in messages: its name, as the loader calls it, not its path
    with pytest.raises(SweepError) as e:
        loads_sweep('base = "example1"\n[grid]\n"gains.a" = [[1.0]]\n', file="s.toml")
    assert str(e.value).startswith("s.toml: case 0 (gains.a = [1.0]): example1: gains.a (overridden): expected")
    assert "scenarios/files" not in str(e.value)


REFUSED = {
    "unknown top-level field": (
        'base = "arms.toml"\ngird = {}\n',
        r"s\.toml: gird: unknown field \(expected one of: base, description, allow_unproven, set, grid, random\); did you mean 'grid'\?",
    ),
    "no base": ("[grid]\nduration = [1.0]\n", r"s\.toml: base: missing: a required field"),
    "unknown base": ('base = "example9"\n', r"s\.toml: base: unknown scenario 'example9'"),
    "missing base file": (
        'base = "nowhere.toml"\n',
        r"s\.toml: base: scenario file not found: .*nowhere\.toml \(a relative path is taken from the sweep file's folder\)",
    ),
    "grid value not a list": (
        'base = "arms.toml"\n[grid]\nduration = 1.0\n',
        r's\.toml: grid\["duration"\]: expected a non-empty list of values for this field, found 1\.0',
    ),
    "repeated grid value": (
        'base = "arms.toml"\n[grid]\nduration = [1.0, 2.0, 1.0]\n',
        r's\.toml: grid\["duration"\]: expected distinct values, found 1\.0 twice',
    ),
    "field twice": (
        'base = "arms.toml"\n[set]\nduration = 1.0\n[grid]\nduration = [1.0, 2.0]\n',
        r's\.toml: grid\["duration"\]: expected each field in one of \[set\], \[grid\], \[random\], found it in \[set\] too',
    ),
    "bad distribution": (
        'base = "arms.toml"\n[random]\ncount = 2\nseed = 1\nduration = { normal = [1, 2] }\n',
        r's\.toml: random\["duration.normal"\]: expected one of \{ integers',
    ),
    "reversed range": (
        'base = "arms.toml"\n[random]\ncount = 2\nseed = 1\nduration = { uniform = [2.0, 1.0] }\n',
        r's\.toml: random\["duration"\]\.uniform: expected lo < hi, found \[2, 1\]',
    ),
    "no seed": (
        'base = "arms.toml"\n[random]\ncount = 2\nduration = { uniform = [1.0, 2.0] }\n',
        r"s\.toml: random\.seed: missing: a required field with random draws",
    ),
    "draws that coincide": (
        'base = "arms.toml"\n[random]\ncount = 3\nseed = 1\n"initial.seed" = { choice = [1, 2] }\n',
        r"s\.toml: case \d \(initial\.seed = \d\) repeats case \d: expected every case to differ",
    ),
    "a case that does not validate": (
        'base = "arms.toml"\n[grid]\n"agent.count" = [6, 2]\n',
        r"s\.toml: case 1 \(agent\.count = 2\): .*arms\.toml: graphs\[0\]\.edges_per_agent: expected a whole number 1\.\.1 of distinct agents",
    ),
    "an unknown field in a case": (
        'base = "arms.toml"\n[set]\n"schedule.dwel" = 0.1\n',
        r"s\.toml: case 0 \(no axes\): .*arms\.toml: schedule\.dwel \(overridden\): unknown field \(expected one of: kind, dwell, order, min_dwell\); did you mean 'dwell'\?",
    ),
    "an unproven case": (
        'base = "arms.toml"\n[grid]\ngains = [{ a = [1.0, 3.0, 3.0] }, { a = [1.0, -3.0, 3.0] }]\n',
        r"s\.toml: case 1 \(gains = \{\"a\":\[1\.0,-3\.0,3\.0\]\}\): .*arms\.toml: gains \(overridden\): Theorem 1 needs .*Hurwitz.*allow-unproven",
    ),
    "TOML syntax": ('base = "arms.toml"\n[grid\n', r"s\.toml: TOML syntax error"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_bad_sweeps_are_refused_in_one_line(case, tmp_path):
    text, pattern = REFUSED[case]
    write_sweep(tmp_path, "")
    with pytest.raises(SweepError, match="^" + pattern) as info:
        loads_sweep(text, file="s.toml", folder=tmp_path)
    assert "\n" not in str(info.value)


def test_allow_unproven_lets_the_unproven_case_in(tmp_path):
    text = 'base = "arms.toml"\nallow_unproven = true\n[grid]\ngains = [{ a = [1.0, 3.0, 3.0] }, { a = [1.0, -3.0, 3.0] }]\n'
    assert len(load_sweep(write_sweep(tmp_path, text)).cases) == 2


def test_the_command_refuses_an_invalid_case_before_starting_anything(tmp_path, capsys):
    path = write_sweep(tmp_path, 'base = "arms.toml"\n[grid]\n"agent.count" = [6, 2]\n')
    code = main(["sweep", str(path), "--out", str(tmp_path / "r.parquet"), "--no-progress"])
    assert_one_line_error(capsys, code, "case 1 (agent.count = 2)", "graphs[0].edges_per_agent")
    assert list(tmp_path.iterdir()) == [tmp_path / "arms.toml", path]  # no table, no parts folder


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["sweep", "--out", "r.parquet"], "expected a sweep file (or --bench)"),
        (["sweep", "none.toml"], "none.toml: sweep file not found"),  # before --out, which has a default
        (["sweep", "none.toml", "--out", "r.csv", "--workers", "0"], "expected a positive int"),
        (["sweep", "none.toml", "--out", "r.csv"], "none.toml: sweep file not found"),
        (
            ["sweep", "SWEEP", "--out", "r.parquet", "--workers", "2", "--scheduler", "tcp://x:1"],
            "--workers sets the size",
        ),
        (["sweep", "SWEEP", "--out", "r.parquet", "--workers", "0"], "expected a positive int"),
        (["sweep", "--bench", "--out", "r.parquet"], "--bench runs its own cases"),
        (["sweep", "SWEEP", "--out", "SWEEP"], "sweep.toml: expected a file name ending in .parquet"),
        (["sweep", "SWEEP", "--out", "results.csv"], "--out results.csv: expected a file name ending in .parquet"),
        (["sweep", "SWEEP", "--out", "r.parquet", "--workers", "1000"], "--workers 1000: expected 1 to "),
        (["sweep", "SWEEP", "--out", "."], "--out: expected a file name, got '.', which names a folder"),
        (
            ["sweep", "SWEEP", "--out", "x.parquet/"],
            "--out: expected a file name, got 'x.parquet/', which names a folder",
        ),
    ],
)
def test_command_line_refusals(argv, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write_sweep(tmp_path, 'base = "arms.toml"\n')
    argv = [str(path) if a == "SWEEP" else a for a in argv]
    assert_one_line_error(capsys, main(argv), needle)


@pytest.mark.parametrize("argv", [["sweep"], ["sweep", "--bench", "SWEEP"]])
def test_a_command_line_missing_its_parts_prints_the_usage_line(argv, tmp_path, capsys):
    path = write_sweep(tmp_path, 'base = "arms.toml"\n')
    err = assert_one_line_error(capsys, main([str(path) if a == "SWEEP" else a for a in argv]))
    assert err.splitlines()[1].startswith("usage: mjconsensus sweep SWEEP [options]")


SHIPPED = sorted((Path(__file__).resolve().parents[2] / "examples" / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
@pytest.mark.slow
def test_shipped_sweeps_validate_and_their_first_and_last_cases_run(path):
    sweep = load_sweep(path)
    assert len(sweep.cases) >= 20 and sweep.axes
    for case in (sweep.cases[0], sweep.cases[-1]):  # shortened: this checks that they run, not what they find
        row = run_case({**case_task(sweep, case), "fields": {**case.fields, "duration": 0.2}})
        assert row["status"] in ("completed", "diverged"), row[
            "message"
        ]  # gains_dwell's fastest gains hit the torque limit
        assert row["engine"] == "mujoco"
