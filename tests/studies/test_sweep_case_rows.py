"""A sweep case on MuJoCo assembles its trajectory at the ends only (its outputs are summary
rows) and still gets every metric of the full run's summary, the time to agreement included."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from mjconsensus.outputs.summary import summary
from mjconsensus.simulation.runner import run
from mjconsensus.studies.sweep import load_sweep
from mjconsensus.studies.sweep_run import METRICS, case_scenario, case_task, run_case

ROBOTS = Path(__file__).resolve().parents[2] / "examples" / "robots"


def _sweep(tmp_path, text: str):
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return load_sweep(path)


@pytest.mark.parametrize(
    "text",
    [
        # Example 1 long enough to agree (time to agreement about 24 s at the shipped dwell)
        'base = "example1"\n[set]\nduration = 26.0\n[grid]\n"schedule.dwell" = [0.1]\n',
        # an observer of the link angle over a lossy network: an estimate error, lost messages
        f'base = "{(ROBOTS / "output_feedback.toml").as_posix()}"\n[set]\nduration = 0.5\n[grid]\n'
        '"network.loss" = [0.2]\n',
    ],
)
@pytest.mark.slow
def test_a_case_row_has_the_full_runs_metrics(tmp_path, text):
    sweep = _sweep(tmp_path, text)
    (case,) = sweep.cases
    row = run_case(case_task(sweep, case))
    assert row["status"] == "completed", row["message"]
    sc = case_scenario(
        tomllib.loads(sweep.base_text), sweep.base_label, case.fields, allow_unproven=sweep.allow_unproven
    )
    full = summary(run(sc, allow_unproven=True))  # every sample kept, as `mjconsensus run` keeps them
    for name in METRICS:
        want = full.get(name)
        if want is None or (isinstance(want, float) and not np.isfinite(want)):
            assert row[name] is None, name
        else:
            assert row[name] == want, name  # the same samples and the same arithmetic: equal
    assert row["steps"] == full["steps"]
    if "example1" in text:
        assert 20 < row["time_to_agreement_s"] < 26 and row["agreed"]
    else:
        assert row["final_estimate_error"] > 0 and 0 < row["messages_lost_fraction"] < 1
