"""The benchmark's live-streaming row: measured against a real local gRPC server, reported beside the others."""

from __future__ import annotations

from mjconsensus.studies.bench import TARGETS, format_table, run_bench


def test_bench_has_the_live_row_and_its_target():
    res = run_bench(duration=0.5, repeat=1, arms=(2,), arms_duration=0.05)
    row = res["example1"]["rows"]["controlled_live"]
    assert row.get("status") is None, row  # measured, not unavailable or failed
    assert row["us_per_step"] > 0 and row["ratio"] > 0
    target = res["targets"]["example1_controlled_live"]
    assert target["max_ratio"] == TARGETS["example1_controlled_live"] == 1.7
    assert target["met"] == (target["ratio"] <= 1.7)
    assert "controlled_live" in format_table(res)
