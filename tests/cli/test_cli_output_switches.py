"""A scenario file's [outputs] switched off from the command line: --no-outputs, --no-<output>."""

from __future__ import annotations

import json

import pytest
from cli_checks import assert_one_line_error

import mjconsensus as mc
from mjconsensus.cli import main

OUTPUTS = '\n[outputs]\nsummary = "out/s.json"\nplot = "out/fig.png"\nrrd = "out/rec.rrd"\n'


@pytest.fixture
def arms_file(tmp_path, monkeypatch):
    """Example 1 for 0.2 s whose [outputs] asks for every output, a video included."""
    monkeypatch.chdir(tmp_path)
    text = mc.dumps(mc.load("example1", duration=0.2)) + OUTPUTS + 'video = "out/arms.mp4"\n'
    (tmp_path / "arms.toml").write_text(text)
    return tmp_path


@pytest.mark.slow
def test_a_file_with_a_video_runs_on_the_reference_engine_without_it(arms_file, capsys):
    assert_one_line_error(capsys, main(["run", "arms.toml", "--engine", "reference"]), "--no-video")
    assert not (arms_file / "out").exists()  # refused before anything was written
    assert main(["run", "arms.toml", "--engine", "reference", "--no-video"]) == 0
    written = sorted(p.name for p in (arms_file / "out").iterdir())
    assert written == ["fig.png", "rec.rrd", "s.json"]
    assert json.loads((arms_file / "out" / "s.json").read_text())["engine"] == "reference"


def test_a_summary_only_run_leaves_the_files_figure_alone(arms_file, capsys):
    out = arms_file / "out"
    out.mkdir()
    (out / "fig.png").write_bytes(b"the figure of an earlier run")
    assert main(["run", "arms.toml", "--engine", "reference", "--no-outputs", "--summary", "mine.json"]) == 0
    assert (out / "fig.png").read_bytes() == b"the figure of an earlier run"
    assert sorted(p.name for p in out.iterdir()) == ["fig.png"]
    assert json.loads((arms_file / "mine.json").read_text())["scenario"] == "example1"
    assert "summary written to mine.json" in capsys.readouterr().out


@pytest.mark.parametrize("key", ["summary", "plot", "rrd"])
@pytest.mark.slow
def test_one_output_switched_off(arms_file, key):
    assert main(["run", "arms.toml", "--engine", "reference", "--no-video", f"--no-{key}"]) == 0
    names = {"summary": "s.json", "plot": "fig.png", "rrd": "rec.rrd"}
    assert sorted(p.name for p in (arms_file / "out").iterdir()) == sorted(v for k, v in names.items() if k != key)


def test_switching_off_an_output_while_asking_for_it_is_refused(arms_file, capsys):
    code = main(["run", "arms.toml", "--no-plot", "--plot", "x.png"])
    assert_one_line_error(capsys, code, "--no-plot and --plot contradict each other")
