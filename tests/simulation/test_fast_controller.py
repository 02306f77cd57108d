"""The compiled controller against the readable Python one, and the benchmark's report."""

from __future__ import annotations

import json
import os
import signal
import threading
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from ci_requirements import needs_native

import mjconsensus as mc
from mjconsensus.cli import main as cli_main
from mjconsensus.scenarios.examples import example1
from mjconsensus.simulation import native
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.control_plan import ControlPlan
from mjconsensus.simulation.mujoco_engine import ConsensusController, simulate_mujoco
from mjconsensus.studies.bench import (
    random_arborescence_graphs,
    random_scenario,
    realistic_effects,
    realistic_scenario,
    run_bench,
)
from mjconsensus.theory.graphs import is_quasi_strongly_connected, union
from mjconsensus.theory.schedules import check_ujqsc


@pytest.fixture(scope="module")
def world5():
    sc = example1()
    return ArmsWorld.create(sc.params, 5, dt=sc.dt, integrator=sc.integrator)


def _index_only_world(n: int, seed: int = 0) -> SimpleNamespace:
    """What the controllers read of a world: index arrays (here scrambled) and sizes."""
    perm = np.random.default_rng(seed).permutation(2 * n)
    return SimpleNamespace(
        n_arms=n,
        model=SimpleNamespace(nq=2 * n, nv=2 * n, nu=n),
        link_qpos=perm[:n],
        rotor_qpos=perm[n:],
        link_dof=perm[n:],
        rotor_dof=perm[:n],
        actuator=np.random.default_rng(seed + 1).permutation(n),
        link_sensor=np.arange(n),
        has_observers=False,
    )


@needs_native
@pytest.mark.parametrize("n", [5, 200])  # 200 > 64: the Python controller then uses sparse Laplacians
def test_native_torque_equals_python_at_random_states(n, world5):
    sc = example1() if n == 5 else random_scenario(n, duration=0.1)
    world = world5 if n == 5 else _index_only_world(n)
    laps = sc.schedule.laplacians()
    plan = ControlPlan.from_scenario(sc, sc.dt)
    fast = native.NativeController(world, plan)
    slow = ConsensusController(world, plan)
    rng = np.random.default_rng(7)
    for g in range(len(laps)):
        fast.graph = slow.graph = g
        for _ in range(5):
            q = rng.normal(scale=3.0, size=(4, n))
            want = slow.torque(*q)
            got = fast.torque(*q)
            # Same formulas in another order of rounding: a few ulp of the largest term.
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * max(1.0, np.abs(want).max()))
    # torque() is a probe: what the controller holds and the largest torque asked for are untouched.
    assert fast.max_abs_torque == 0.0 and all(np.all(a == 0) for a in fast._held)


@needs_native
def test_native_trajectory_equals_python(world5):
    sc = example1(duration=0.35)  # crosses three switches
    fast, wf = simulate_mujoco(sc, controller="native", world=world5)
    slow, ws = simulate_mujoco(sc, controller="python", world=world5)
    assert fast.mujoco.controller == "native" and slow.mujoco.controller == "python"
    assert fast.status == slow.status == "completed"
    np.testing.assert_array_equal(fast.graph_index, slow.graph_index)
    eps = np.finfo(float).eps  # one evaluation's rounding (tests/simulation/test_robot_effects.py)
    assert np.abs(fast.joints - slow.joints).max() <= 32 * eps * np.abs(slow.joints).max()
    assert np.abs(fast.torques - slow.torques).max() <= 32 * eps * np.abs(slow.torques).max()
    assert wf == ws
    assert mujoco.get_mjcb_control() is None  # the context manager removed the callback


@needs_native
def test_native_stops_at_the_same_step_on_a_torque_limit(world5):
    sc = replace(example1(duration=1.5), torque_limit=1000.0)  # the peak, ~2200 N m, comes at t ~ 1.15 s
    fast, _ = simulate_mujoco(sc, controller="native", world=world5)
    slow, _ = simulate_mujoco(sc, controller="python", world=world5)
    assert fast.status == slow.status == "diverged"
    assert len(fast.times) == len(slow.times) > 1
    assert fast.message == slow.message
    assert "exceeded the limit of 1000 N m" in fast.message


@needs_native
def test_native_reports_a_blow_up_as_python_does(world5):
    q0 = example1().q0.copy()
    q0[0, 1] = 1e300  # the first step overflows
    sc = replace(example1(duration=0.1), q0=q0)
    with np.errstate(over="ignore", invalid="ignore"):  # the trajectory's own torques overflow too
        fast, wf = simulate_mujoco(sc, controller="native", world=world5)
        slow, ws = simulate_mujoco(sc, controller="python", world=world5)
    assert fast.status == slow.status == "diverged" and len(fast.times) == len(slow.times) == 1
    assert fast.message == slow.message and "MuJoCo warned BADQVEL" in fast.message
    assert wf == ws


@needs_native
def test_ctrl_c_stops_a_native_run(world5):
    """A real SIGINT from another thread, sent once the run is under way (a 600 s run takes >10 s)."""
    timer = threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT))

    def progress(done, total):  # called between dwell intervals, so the run is inside its loop
        if timer.ident is None:  # not started yet
            timer.start()

    try:
        traj, _ = simulate_mujoco(example1(duration=600.0), controller="native", world=world5, progress=progress)
    finally:
        if timer.ident is not None:
            timer.join()
    assert traj.status == "interrupted"
    assert 1 < len(traj.times) < 600_001
    assert np.all(np.isfinite(traj.joints))
    assert mujoco.get_mjcb_control() is None


@pytest.mark.parametrize("broken", ["compiler", "cache"])
def test_unbuildable_native_falls_back_to_python_with_a_message(broken, monkeypatch, tmp_path, world5):
    monkeypatch.setattr(native, "_LIB", None)
    monkeypatch.setattr(native, "_LIB_ERROR", None)
    if broken == "compiler":
        monkeypatch.setenv("MJCONSENSUS_CACHE", str(tmp_path))  # nothing cached there
        monkeypatch.setenv("CC", "no-such-compiler-mjconsensus")
        match = "no C compiler"
    else:
        (tmp_path / "file").write_text("")
        monkeypatch.setenv("MJCONSENSUS_CACHE", str(tmp_path / "file" / "cache"))  # cannot be created
        match = "cannot write to the cache directory"
    with pytest.warns(RuntimeWarning, match=match):
        traj, _ = simulate_mujoco(example1(duration=0.01), world=world5)
    assert traj.mujoco.controller == "python" and traj.status == "completed"
    with pytest.raises(native.NativeUnavailable, match=match):
        simulate_mujoco(example1(duration=0.01), controller="native", world=world5)


@needs_native
def test_concurrent_builds_share_one_cache_file(monkeypatch, tmp_path):
    monkeypatch.setenv("MJCONSENSUS_CACHE", str(tmp_path))
    out, errors = [], []

    def build():
        try:
            out.append(native._build())
        except Exception as e:
            errors.append(e)

    threads = [threading.Thread(target=build) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(out) == 2 and out[0] == out[1]
    # no temporary files left: the library and the record of its digest
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out[0].name, out[0].with_suffix(".sha256").name])


def test_random_graphs_are_jointly_rooted_but_not_each():
    graphs = random_arborescence_graphs(40, n_graphs=3, seed=3)
    assert is_quasi_strongly_connected(union(graphs))
    assert not any(is_quasi_strongly_connected(g) for g in graphs)
    sc = random_scenario(40, duration=2.0)
    assert check_ujqsc(sc.schedule, horizon=2.0).ujqsc


@pytest.mark.slow
def test_bench_runs_with_tiny_settings_and_reports_ratios(tmp_path, capsys):
    path = tmp_path / "bench.json"
    code = cli_main(
        [
            "bench",
            "--json",
            str(path),
            "--duration",
            "0.05",
            "--repeat",
            "1",
            "--arms",
            "5,12",
            "--arms-duration",
            "0.02",
            "--realistic",
            "5,12",
            "--only",
            "example1,scaling,realistic",  # what this test reads; every section: tests/studies/test_bench.py
            "--quiet",
        ]
    )
    assert code == 0
    res = json.loads(path.read_text())
    rows = res["example1"]["rows"]
    for name in ("raw_physics", "controlled", "reference"):
        assert rows[name]["us_per_step"] > 0 and rows[name]["ratio"] > 0
    assert rows["raw_physics"]["ratio"] == 1.0
    rec = rows["controlled_recording"]
    assert ("ratio" in rec) or rec["status"] in ("unavailable", "failed")
    assert res["example1"]["accuracy"]["ok"]
    assert [s["n_arms"] for s in res["scaling"]] == [5, 12]
    for s in res["scaling"]:
        assert s["rows"]["controlled"]["ratio"] > 0 and s["rows"]["controlled"]["us_per_arm_step"] > 0
    assert set(res["targets"]) >= {"example1_controlled", "example1_controlled_recording", "realistic_n5_controlled"}
    assert [s["n_arms"] for s in res["realistic"]] == [5, 12]
    for s in res["realistic"]:
        assert s["status"] == "completed" and s["rows"]["controlled"]["ratio"] > 0
    assert "raw_physics" in capsys.readouterr().out


def test_bench_realistic_arm_is_the_shipped_example():
    path = Path(__file__).resolve().parents[2] / "examples" / "robots" / "realistic_arm.toml"
    shipped = mc.load(path)
    for name, value in realistic_effects().items():
        assert getattr(shipped, name) == value, name
    ours = realistic_scenario(5, duration=shipped.duration)
    assert ours.simulated_arms == shipped.simulated_arms and np.array_equal(ours.q0, shipped.q0)


def test_bench_rejects_bad_settings():
    with pytest.raises(ValueError, match="repeat must be >= 1"):
        run_bench(repeat=0)


@pytest.mark.parametrize(
    "cc, argv",
    [
        (None, ["cc"]),
        ("", ["cc"]),
        ("gcc", ["gcc"]),
        ("cc -DFOO -O1", ["cc", "-DFOO", "-O1"]),
        ("'/opt/my cc/bin/gcc' -m64", ["/opt/my cc/bin/gcc", "-m64"]),
    ],
)
def test_cc_is_split_into_words_as_make_does(cc, argv, monkeypatch):
    if cc is None:
        monkeypatch.delenv("CC", raising=False)
    else:
        monkeypatch.setenv("CC", cc)
    assert native.compiler_command() == argv


def test_cc_that_cannot_be_split_is_reported(monkeypatch):
    monkeypatch.setenv("CC", "cc '-DFOO")
    with pytest.raises(native.NativeUnavailable, match=r"CC = \"cc '-DFOO\" cannot be split into words"):
        native.compiler_command()


@needs_native
def test_cc_with_flags_builds(monkeypatch, tmp_path):
    monkeypatch.setenv("MJCONSENSUS_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "cc -DMJCONSENSUS_TEST_FLAG=1")
    path = native._build()
    assert path.is_file() and path.parent == tmp_path


def test_a_control_plan_is_read_only():
    plan = ControlPlan.from_scenario(example1(), 1e-3)
    for a in (plan.K1, plan.edges, plan.laplacians[0], plan.graph_edges[0].weights, plan.nominal.mass):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 1.0
