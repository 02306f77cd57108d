"""The benchmark judges its targets only on runs as long as the targets are meant for."""

from __future__ import annotations

import pytest

from mjconsensus.cli import main
from mjconsensus.studies.bench import (
    PARTS,
    SECTIONS,
    TARGET_MIN_DURATION_S,
    TARGETS,
    Section,
    Target,
    _judge,
    add_section,
    format_table,
    run_bench,
)


@pytest.mark.slow
def test_a_short_bench_reports_ratios_without_judging_them(capsys):
    res = run_bench(duration=0.2, repeat=1, arms=(5,), arms_duration=0.2, realistic=(5,), sweep_cases=2)
    targets = res["targets"]
    assert set(targets) == {  # no 1000-arm row ran; the live row streamed to a real local gRPC server
        "example1_controlled",
        "example1_controlled_recording",
        "example1_controlled_live",
        "realistic_n5_controlled",
        "env_dm_env_step",
        "env_pettingzoo_step",
        "whole_command",
        "sweep_non_stepping_fraction",
        "sweep_efficiency_2",
        "python_controller_100_hz",
        "python_controller_1000_hz",
    }
    whole = res["whole_command"]["rows"]["whole_command"]
    assert whole["whole_s"] > whole["raw_physics_s"] > 0 and res["whole_command"]["duration_s"] == 0.2
    for row in (*res["example1"]["rows"].values(), whole, *res["sweep"]["throughput"]):
        if "parts" in row:
            assert set(row["parts"]) == set(PARTS) and min(row["parts"].values()) >= 0
    assert res["sweep"]["cases"] == 2 and 0 < res["sweep"]["non_stepping_fraction"] < 1
    live = res["example1"]["rows"]["controlled_live"]
    assert live.get("status") is None and live["us_per_step"] > 0, live  # measured, not unavailable or failed
    assert "controlled_live" in format_table(res)
    for name, t in targets.items():  # the whole command less its start-up: within the noise of a 0.2 s run
        assert t["met"] is None and (t["ratio"] > 0 or name == "whole_command")
        assert (
            t["not_judged"]
            == f"the target is for runs of at least {TARGET_MIN_DURATION_S[name]:g} s; this one is 0.2 s"
        )
    table = format_table(res)
    assert "NOT met" not in table and table.count("not judged: the target is for runs of at least 60 s") == 6
    assert table.count("not judged: the target is for runs of at least 10 s") == 4  # environments and sweep
    assert res["environments"]["rows"]["dm_env_step"]["us_per_env_step"] > 0
    assert res["builds"]["equal_5"]["build_s"] > 0
    assert "not judged: the target is for runs of at least 40 s" in table and "Whole command" in table
    assert res["example1"]["accuracy"]["ok"]


def test_a_run_long_enough_is_judged():
    limit = TARGETS["example1_controlled"]
    assert _judge("example1_controlled", limit * 0.9, 60.0)["met"] is True
    assert _judge("example1_controlled", limit * 1.1, 120.0)["met"] is False
    assert _judge("n1000_controlled", 1.0, 0.5)["met"] is None
    assert _judge("example1_controlled", None, 60.0)["not_judged"].startswith("no ratio")
    assert TARGETS["example1_controlled_live"] == 1.3 and _judge("example1_controlled_live", 1.25, 60.0)["met"] is True
    assert (
        _judge("sweep_efficiency_2", 0.95, 10.0)["met"] is True
        and _judge("sweep_efficiency_2", 0.8, 10.0)["met"] is False
    )


def test_a_section_added_to_the_registry_runs_prints_and_is_judged():
    row = Section(
        "constant",
        lambda st, log: {"rows": {"one": {"ratio": 1.1}}},
        lambda res, st: [f"constant row: {res['rows']['one']['ratio']}"],
        (Target("constant_one", 1.0, lambda res: res["rows"]["one"]["ratio"]),),
    )
    add_section(row)
    try:
        res = run_bench(duration=0.1, repeat=1, only=("constant",))
        assert set(res) >= {"constant", "targets"} and "example1" not in res
        assert res["targets"] == {"constant_one": _judge("constant_one", 1.1, 0.1)}
        assert res["targets"]["constant_one"]["met"] is False
        assert "constant row: 1.1" in format_table(res) and "constant_one" in format_table(res)
    finally:
        SECTIONS.remove(row)


@pytest.mark.slow
def test_the_command_prints_the_verdicts(capsys):
    assert (
        main(
            [
                *("bench", "--duration", "0.1", "--repeat", "1", "--arms", "5", "--arms-duration", "0.1"),
                *("--realistic", "5", "--sweep-cases", "0", "--only", "example1,whole_command", "--quiet"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "example1_controlled" in out and "not judged" in out and "NOT met" not in out
