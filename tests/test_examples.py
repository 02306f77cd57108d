"""Every example scenario file and every script in scripts/ runs (short durations)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mjconsensus as mc
from mjconsensus.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
SCRIPTS = ROOT / "scripts"


def test_there_is_an_example_of_every_kind():
    scenarios = [mc.load(p) for p in EXAMPLES]
    kinds = {(sc.kind, type(sc.schedule).__name__) for sc in scenarios}
    assert {"chain", "lti", "discrete", "robot"} <= {k for k, _ in kinds}
    assert {("robot", "RandomSchedule"), ("robot", "ExplicitSchedule")} <= kinds
    assert any(isinstance(sc, mc.ChainScenario) and sc.observer for sc in scenarios)
    assert any(isinstance(sc, mc.ChainScenario) and not sc.observer for sc in scenarios)
    assert max(sc.n_agents for sc in scenarios) >= 50


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_is_commented_and_meets_its_conditions(path):
    lines = path.read_text().splitlines()
    header = [line for line in lines[: next(i for i, line in enumerate(lines) if not line.startswith("#"))]]
    assert len(header) >= 3, f"{path.name}: the file should open with a comment saying what it shows"
    assert any("mjconsensus run examples/" in line for line in header), f"{path.name}: say how to run it"
    assert mc.load(path).unproven == ()


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_runs_on_the_command_line(path, tmp_path, monkeypatch, capsys):
    """A short run on the file's own engine (MuJoCo for the arms), with the file's outputs."""
    monkeypatch.chdir(tmp_path)
    sc = mc.load(path)
    short = "10" if sc.kind == "discrete" else "0.2"
    if isinstance(sc.schedule, mc.ExplicitSchedule):  # past the last switch: a shorter run uses fewer graphs
        short = f"{sc.schedule.switch_times[-1] + 0.2:g}"
    assert main(["run", str(path), "--duration", short, "--summary", "s.json", "--no-progress"]) == 0
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["status"] == "completed" and s["unproven"] == []
    assert s["engine"] == ("mujoco" if sc.kind == "robot" else "reference")
    for key, value in sc.outputs.items():  # the file's own outputs were written too (the summary: -> s.json)
        assert key == "summary" or (tmp_path / value).is_file(), key
    capsys.readouterr()


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
@pytest.mark.slow
def test_every_example_agrees_by_its_own_duration(path):
    """What each file promises: Theorem 1, 2 or 3 applies, so the agents agree (exact reference).

    Agreement: the final spread is below 1e-6 of the initial one (1e-3 rad of link angle for the
    arms, the summary's time_to_agreement threshold)."""
    sc = mc.load(path)
    res = mc.run(sc, engine="reference")
    s = mc.summary(res)
    assert s["status"] == "completed"
    if sc.kind == "robot":
        assert s["time_to_agreement_s"] is not None and s["time_to_agreement_s"] < sc.duration
    else:
        x0 = res.trajectory.states[0]
        assert s["spread"] < 1e-6 * np.ptp(x0, axis=0).max()


def _script(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": ""}  # the installed package, as a user has it
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300)


SCRIPT_ARGS = {
    "api_reference.py": ["--out", "ref"],
    "run_demo.py": ["example2", "--duration", "2", "--out", "out", "--rrd"],
    "compare_reference.py": ["--duration", "0.5", "--dt", "0.002", "0.001", "--json", "cmp.json"],
    "make_docs_figures.py": ["--out", "figs", "--duration", "0.5"],
    "bench.py": [
        *("--duration", "0.1", "--repeat", "1", "--only", "example1"),  # every section: tests/studies/test_bench.py
        "--quiet",
    ],
    "robot_effects.py": ["--duration", "0.05", "--out", "figs", "--json", "effects.json"],
    "performance_figure.py": [
        *("bench.json", "--out", "figs/performance.png", "--run-bench", "--duration", "0.1", "--repeat", "1"),
        *("--only", "example1,whole_command", "--quiet"),  # the rows with parts but the sweep's
    ],
    "sweep_figures.py": [
        "--only",
        "gains_dwell",
        "--duration",
        "0.2",
        "--workers",
        "1",
        "--out-dir",
        "out",
        "--docs",
        "figs",
    ],
}


def test_every_script_is_exercised():
    assert sorted(p.name for p in SCRIPTS.glob("*.py")) == sorted(SCRIPT_ARGS)


@pytest.mark.parametrize("name", sorted(SCRIPT_ARGS))
@pytest.mark.slow
def test_every_script_runs(name, tmp_path):
    done = _script(str(SCRIPTS / name), *SCRIPT_ARGS[name], cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    if name == "run_demo.py":
        assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["example2.json", "example2.png", "example2.rrd"]
    if name == "compare_reference.py":
        rows = json.loads((tmp_path / "cmp.json").read_text())
        # RK4 is fourth order: halving dt divides the difference by 2^4 = 16 (between 8 and 32 here)
        assert 8 < rows[0]["max_err_q_rotor_rad"] / rows[1]["max_err_q_rotor_rad"] < 32
    if name == "api_reference.py":
        assert sorted(p.name for p in (tmp_path / "ref").iterdir()) == sorted(
            p.name for p in (ROOT / "docs" / "reference").glob("*.md")
        )
    if name == "make_docs_figures.py":
        for fig in ("example1.png", "mujoco-vs-reference.png", "video-frame.png"):
            assert (tmp_path / "figs" / fig).stat().st_size > 10_000, fig
    if name == "sweep_figures.py":  # 30 cases of 0.2 s on one local worker
        assert (tmp_path / "figs" / "sweeps-gains-dwell.png").stat().st_size > 10_000
        assert "| schedule.dwell | cases | agreed |" in done.stdout
        assert "gains_dwell.parquet: 30 of 30 cases (" in done.stderr  # the command's line, not a dict
    if name == "performance_figure.py":  # a stacked bar per row of a short bench
        assert (tmp_path / "figs" / "performance.png").stat().st_size > 10_000
        assert "example1" in json.loads((tmp_path / "bench.json").read_text())
    if name == "robot_effects.py":
        rows = json.loads((tmp_path / "effects.json").read_text())
        shipped = len(list((ROOT / "examples" / "robots").glob("*.toml")))
        assert len(rows) == 1 + 11 + shipped + 5  # ideal, each effect alone, the shipped files, five observer speeds
        assert all(r["status"] == "completed" for r in rows)
        for figure in ("robots-effects.png", "robots-observer.png", "robots-slow-observer.png"):
            assert (tmp_path / "figs" / figure).stat().st_size > 10_000


def test_the_scripts_use_the_public_api_only():
    """Headless scripts import ``mjconsensus`` (the package top), or call the command."""
    import ast

    for path in SCRIPTS.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("mjconsensus"):
                assert node.module in ("mjconsensus", "mjconsensus.cli"), f"{path.name} imports {node.module}"
            if isinstance(node, ast.Import):
                for a in node.names:
                    assert a.name == "mjconsensus" or not a.name.startswith("mjconsensus."), f"{path.name}: {a.name}"


@pytest.mark.slow
def test_every_scripts_help_has_its_whole_first_paragraph(tmp_path):
    """--help's description is the docstring's first paragraph, not its first line cut mid-sentence."""
    import ast
    import re

    described = [
        n for n in sorted(SCRIPT_ARGS) if "description=" in (SCRIPTS / n).read_text()
    ]  # bench.py: the command's
    assert "run_demo.py" in described
    for name in described:
        doc = ast.get_docstring(ast.parse((SCRIPTS / name).read_text()))
        assert doc is not None, name
        done = _script(str(SCRIPTS / name), "--help", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        help_text = " ".join(done.stdout.split())
        assert " ".join(doc.split("\n\n")[0].split()) in help_text, name
        assert re.search(r"[.:)]$", " ".join(doc.split("\n\n")[0].split())), name  # the paragraph ends a sentence


@pytest.mark.slow
def test_compare_reference_says_when_the_observer_run_did_not_agree(tmp_path):
    """In 2 s the output-feedback arms are still far apart: no 'consensus link angle' is printed."""
    done = _script(str(SCRIPTS / "compare_reference.py"), "--observer", "--duration", "2", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    first = done.stdout.splitlines()[0]
    assert "the reference did not agree within 2 s" in first and "consensus link angle" not in first, first
    assert all("not reached" in row for row in done.stdout.splitlines()[2:]), done.stdout
