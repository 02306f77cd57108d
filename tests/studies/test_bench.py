"""The benchmark judges its targets only on runs as long as the targets are meant for."""

from __future__ import annotations

from mjconsensus.cli import main
from mjconsensus.studies.bench import TARGET_MIN_DURATION_S, TARGETS, _judge, format_table, run_bench


def test_a_short_bench_reports_ratios_without_judging_them(capsys):
    res = run_bench(duration=0.2, repeat=1, arms=(5,), arms_duration=0.2, realistic=(5,))
    targets = res["targets"]
    assert set(targets) == {  # no 1000-arm row ran; the live row streamed to a real local gRPC server
        "example1_controlled",
        "example1_controlled_recording",
        "example1_controlled_live",
        "realistic_n5_controlled",
        "env_dm_env_step",
        "env_pettingzoo_step",
    }
    live = res["example1"]["rows"]["controlled_live"]
    assert live.get("status") is None and live["us_per_step"] > 0, live  # measured, not unavailable or failed
    assert "controlled_live" in format_table(res)
    for name, t in targets.items():
        assert t["met"] is None and t["ratio"] > 0
        assert (
            t["not_judged"]
            == f"the target is for runs of at least {TARGET_MIN_DURATION_S[name]:g} s; this one is 0.2 s"
        )
    table = format_table(res)
    assert "NOT met" not in table and table.count("not judged: the target is for runs of at least 60 s") == 4
    assert table.count("not judged: the target is for runs of at least 10 s") == 2  # the environments' rows
    assert res["environments"]["rows"]["dm_env_step"]["us_per_env_step"] > 0
    assert res["example1"]["accuracy"]["ok"]


def test_a_run_long_enough_is_judged():
    limit = TARGETS["example1_controlled"]
    assert _judge("example1_controlled", limit * 0.9, 60.0)["met"] is True
    assert _judge("example1_controlled", limit * 1.1, 120.0)["met"] is False
    assert _judge("n1000_controlled", 1.0, 0.5)["met"] is None
    assert _judge("example1_controlled", None, 60.0)["not_judged"].startswith("no ratio")
    assert TARGETS["example1_controlled_live"] == 1.7 and _judge("example1_controlled_live", 1.6, 60.0)["met"] is True


def test_the_command_prints_the_verdicts(capsys):
    assert (
        main(
            [
                *("bench", "--duration", "0.1", "--repeat", "1", "--arms", "5", "--arms-duration", "0.1"),
                *("--realistic", "5", "--quiet"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "example1_controlled" in out and "not judged" in out and "NOT met" not in out
