"""A misspelt subcommand, option or choice gets the closest name; a prefix of an option is refused."""

from __future__ import annotations

import pytest
from cli_checks import assert_one_line_error

from mjconsensus.cli import main
from mjconsensus.cli.app import _parsers, build_parser


@pytest.mark.parametrize(
    "argv, hint",
    [
        (["rnu", "example1"], "did you mean 'run'?"),
        (["toplogy", "example1"], "did you mean 'topology'?"),
        (["run", "example1", "--durration", "1"], "did you mean --duration?"),
        (["run", "example1", "--durration=1"], "did you mean --duration?"),
        (["topology", "example1", "--jsn"], "did you mean --json?"),
        (["sweep-report", "r.parquet", "--kind", "heatmp"], "did you mean 'heatmap'?"),
    ],
)
def test_a_misspelt_name_gets_the_closest_one(argv, hint, capsys):
    err = assert_one_line_error(capsys, main(argv), hint)
    assert err.count("did you mean") == 1


def test_a_name_close_to_nothing_gets_no_guess(capsys):
    assert_one_line_error(capsys, main(["run", "example1", "--zzzzzzzz", "1"]), "unrecognized arguments: --zzzzzzzz")
    assert "did you mean" not in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["run", "example1", "--dur", "1"], ["run", "example1", "--no-prog"]])
def test_a_prefix_of_an_option_is_refused(argv, capsys, monkeypatch):
    from mjconsensus.simulation import runner

    def refuse(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(runner, "run", refuse)
    assert_one_line_error(capsys, main(argv), f"unrecognized arguments: {argv[2]}", "did you mean --")


def test_no_parser_takes_abbreviations():
    parsers = _parsers(build_parser())
    assert len(parsers) > 8  # the top and every subcommand
    assert all(p.allow_abbrev is False for p in parsers)
