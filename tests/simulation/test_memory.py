"""The memory estimate made before a run, against what runs really allocate, and its refusals."""

from __future__ import annotations

import tracemalloc

import pytest
from cli_checks import assert_one_line_error
from scenario_texts import CHAIN

from mjconsensus.cli import main
from mjconsensus.scenarios.examples import example1, example2, example3
from mjconsensus.scenarios.loader import load, loads
from mjconsensus.simulation import memory, runner
from mjconsensus.simulation.memory import MemoryEstimate, check_fits, estimate_run_memory
from mjconsensus.studies.bench import random_scenario

_OBSERVED_EXACTLY = {"sensing.measure": "link_angle", "observer.roots": [-8, -10, -12, -14]}
_OBSERVED = {**_OBSERVED_EXACTLY, "sensing.noise_std": 1e-3}
FACTOR = 1.5  # the estimate is within this factor of the peak numpy/Python allocation (tracemalloc)


def _peak_allocation(fn) -> int:
    """Peak bytes traced while ``fn()`` runs, above what was allocated before."""
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        fn()
        return tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize(
    "make, engine",
    [
        (lambda: example1(duration=5.0), "mujoco"),  # trajectory and the world about equal
        (lambda: example1(duration=10.0), "reference"),
        (lambda: example2(duration=100.0), "reference"),  # observers: 2 N m states
        (lambda: example3(duration=3000), "reference"),  # discrete: a step segment per step
        (lambda: loads(CHAIN, overrides={"duration": 100.0}), "reference"),  # state feedback
        (lambda: random_scenario(120, duration=0.1), "reference"),  # the dense 480 x 480 matrices dominate
        (lambda: load("example1", duration=5.0, fields=_OBSERVED), "mujoco"),  # act, estimates, measured angles
        (lambda: load("example1", duration=1.5, fields=_OBSERVED_EXACTLY), "reference"),  # arms and observers: an ODE
    ],
    ids=[
        "ex1-mujoco",
        "ex1-reference",
        "ex2",
        "ex3",
        "chain",
        "120-arms-reference",
        "observers-mujoco",
        "observers-ref",
    ],
)
@pytest.mark.slow
def test_estimate_is_within_a_factor_of_the_real_allocation(make, engine):
    sc = make()
    runner.run(sc, engine=engine, duration=sc.dt if sc.kind != "discrete" else 1)  # imports, caches, compiled code
    measured = _peak_allocation(lambda: runner.run(sc, engine=engine))
    estimated = estimate_run_memory(sc, engine).total
    assert measured / FACTOR <= estimated <= measured * FACTOR, (estimated, measured)


def test_estimate_grows_with_samples_and_counts_the_video():
    short, long = (estimate_run_memory(example1(duration=d), "mujoco") for d in (1.0, 2.0))
    assert long.samples == 2001 and long.bytes_per_sample == short.bytes_per_sample == 8 * (21 * 5 + 1)
    video = estimate_run_memory(example1(duration=2.0), "mujoco", video_fps=10, video_size=(640, 360))
    assert video.other["video frames"] == 22 * 640 * 360 * 3  # at most 21 ticks and the last sample
    assert video.total - long.total == video.other["video frames"]


def test_check_fits_says_what_is_needed_and_what_to_change():
    est = MemoryEstimate(samples=1_000_001, bytes_per_sample=1000, other={"world": 5})
    check_fits(est, available=est.total)
    with pytest.raises(ValueError) as e:
        check_fits(est, available=est.total - 1)
    msg = str(e.value)
    assert (
        "953.7 MiB" in msg and "1,000,001 samples x 1000 bytes" in msg and "shorter --duration or a larger --dt" in msg
    )
    with pytest.raises(ValueError, match="shorter --duration$"):
        check_fits(est, available=1, discrete=True)
    big = MemoryEstimate(samples=10, bytes_per_sample=8, other={"closed-loop matrices": 10**12})
    with pytest.raises(ValueError, match="931.3 GiB of dense closed-loop matrices.*fewer agents"):
        check_fits(big, available=10**9)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["run", "example3", "--duration", "1000000000"], "shorter --duration"),
        (["run", "example1", "--duration", "1000000"], "larger --dt"),
        (["run", "example1", "--duration", "1000000", "--engine", "reference"], "larger --dt"),
    ],
)
def test_runs_that_cannot_fit_are_refused_before_running(argv, needle, tmp_path, capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the simulation ran")

    monkeypatch.setattr(runner, "run_request", refuse)  # what mc.run and the command call
    monkeypatch.setattr(memory, "physical_memory", lambda: 16 * 2**30)
    summary = tmp_path / "new" / "s.json"
    err = assert_one_line_error(
        capsys, main([*argv, "--summary", str(summary)]), "this run needs about", "GiB of memory", "16.0 GiB", needle
    )
    assert "samples x" in err
    assert not summary.parent.exists()  # refused before the outputs' folders are made


def test_the_limit_is_the_machines_physical_memory(capsys, monkeypatch):
    need = estimate_run_memory(example3(), "reference").total
    monkeypatch.setattr(memory, "physical_memory", lambda: need - 1)
    assert_one_line_error(capsys, main(["run", "example3"]), "memory")
    monkeypatch.setattr(memory, "physical_memory", lambda: need)
    assert main(["run", "example3"]) == 0


def test_physical_memory_reads_sysconf():
    import os

    got = memory.physical_memory()
    assert got == os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") and got > 2**28


def test_memory_error_during_a_run_is_one_line_exit_1(capsys, monkeypatch):
    def oom(*args, **kwargs):
        raise MemoryError("Unable to allocate 74.5 GiB for an array with shape (1000000001, 10) and data type float64")

    monkeypatch.setattr(runner, "run_request", oom)
    code = main(["run", "example3"])
    out, err = capsys.readouterr()
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in out + err
    assert err.startswith("mjconsensus: error: out of memory: Unable to allocate 74.5 GiB")
