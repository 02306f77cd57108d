"""Input the command refuses before anything runs: one line on stderr, exit status 2."""

from __future__ import annotations

import pytest

from mjconsensus import bench
from mjconsensus.cli import main
from mjconsensus.config_fields import MAX_AGENTS

from test_cli_core import assert_one_line_error


@pytest.fixture
def no_bench(monkeypatch):
    """Fail the test if the benchmark would run."""

    def refuse(**kwargs):
        raise AssertionError("the benchmark ran")

    monkeypatch.setattr(bench, "run_bench", refuse)


def test_bench_json_directory_is_refused_before_running(tmp_path, capsys, no_bench):
    code = main(["bench", "--json", str(tmp_path), "--quiet"])
    assert_one_line_error(capsys, code, "--json", str(tmp_path), "is a directory")


def test_bench_json_under_a_regular_file_is_refused_before_running(tmp_path, capsys, no_bench):
    (tmp_path / "f").write_text("")
    code = main(["bench", "--json", str(tmp_path / "f" / "bench.json"), "--quiet"])
    assert_one_line_error(capsys, code, "cannot create the folder")


@pytest.mark.parametrize("arms", [f"{MAX_AGENTS + 1}", f"5,{2 * MAX_AGENTS}"])
def test_bench_arms_are_capped_like_run_agents(arms, capsys, no_bench):
    code = main(["bench", "--arms", arms, "--quiet"])
    assert_one_line_error(capsys, code, "--arms", f"{MAX_AGENTS}")


def test_run_bench_refuses_too_many_arms():
    with pytest.raises(ValueError, match=f"{MAX_AGENTS}"):
        bench.run_bench(arms=(MAX_AGENTS + 1,))
