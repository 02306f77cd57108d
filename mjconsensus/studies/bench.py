"""``mjconsensus bench``: what the consensus controller costs beside MuJoCo's own step.

Rows, each in microseconds per simulation step and as a ratio to raw physics of the same
model (the limit: stepping with zero control, same integrator, dt and number of steps):

1. ``raw_physics``: ``mj_step`` on the compiled world, no callback.
2. ``controlled``: the full controlled run of Example 1 (:func:`simulate_mujoco` on the same
   world, which records ``qpos``/``qvel`` at every step and builds the trajectory).
3. ``controlled_recording``: the same plus writing a rerun recording (if
   ``mjconsensus.recording`` is installed, else reported as unavailable), the same file
   ``mjconsensus run --rrd`` writes: time series, graph and the 3D arms.
4. ``controlled_live``: the same run streamed live (as ``mjconsensus run --connect URL``) to
   a ``rerun --serve-grpc`` server in another process on this machine: samples go out as
   columns about every 0.1 s of wall time while the run goes, the rest at the end, flushed.
5. ``reference``: the exact reference simulation of the same scenario at the same ``dt``.
6. ``scaling``: raw physics and the controlled run for N arms on a random UJQSC schedule.
8. ``python_controller``: Example 1 sampled at 100 Hz and 1 kHz, a Python ``mc.Controller``
   (the paper's protocol in numpy) against the compiled controller at the same rate, in CPU time.
7. ``realistic``: the realistic arm of ``examples/robots/realistic_arm.toml`` (every effect of
   docs/robots.md on: 1 kHz sampling, delays, loss, noise, quantisation, damping, friction,
   armature, saturation, mismatch), at 5 arms (Example 1) and N arms (random schedule): raw
   physics of that same model (damping, friction constraints and all) and the controlled run.
8. ``environments``: one step of ``mc.env`` at 100 Hz on Example 1 (dm_env, Gymnasium,
   PettingZoo) beside raw physics of its 10 steps (:mod:`mjconsensus.studies.env_bench`).

Each figure is the median over ``repeat`` repetitions; a ratio is the median over
repetitions of (row time / raw-physics time of the same repetition), so slow drifts of the
machine cancel. Model compilation is timed separately and not counted.
"""

from __future__ import annotations

import contextlib
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mjconsensus.scenarios.fields import MAX_AGENTS  # the cap on a scenario's agents applies to the scaling rows too
from mjconsensus.scenarios.types import RobotScenario

if TYPE_CHECKING:
    from mjconsensus.scenarios.types import RobotScenario

# MuJoCo, dm_control and the engine are imported where they are used, so that building the
# command's parser (which adds the bench options) stays cheap.

__all__ = [
    "run_bench",
    "format_table",
    "machine_info",
    "random_arborescence_graphs",
    "random_scenario",
    "realistic_scenario",
    "realistic_effects",
    "TARGETS",
]

# The issues' targets: ratio to raw physics of the same N (RK4, dt = 1 ms, 2-core machine).
TARGETS = {
    "example1_controlled": 1.5,
    "example1_controlled_recording": 1.7,
    "example1_controlled_live": 1.7,
    "n1000_controlled": 1.3,
    "realistic_n5_controlled": 1.5,
    "realistic_n1000_controlled": 1.2,
    "env_dm_env_step": 1.5,  # mc.env (issue 21): one env step at 100 Hz beside raw physics of its 10 steps
    "env_pettingzoo_step": 2.0,
}
# The run length (simulated s) each target is meant for: the defaults of `mjconsensus bench`. A shorter
# run spends a larger share on fixed costs (building the trajectory, the recording's file), so its
# ratio is reported but not judged against the target.
TARGET_MIN_DURATION_S = {
    "example1_controlled": 60.0,
    "example1_controlled_recording": 60.0,
    "example1_controlled_live": 60.0,
    "n1000_controlled": 1.0,
    "realistic_n5_controlled": 60.0,
    "realistic_n1000_controlled": 1.0,
    "env_dm_env_step": 10.0,
    "env_pettingzoo_step": 10.0,
}
ACCURACY_TOL_RAD = 1e-5


def random_arborescence_graphs(n: int, *, n_graphs: int = 3, extra_edges: int | None = None, seed: int = 0) -> tuple:
    """``n_graphs`` random digraphs on ``n`` nodes whose union is quasi-strongly connected.

    A random spanning arborescence (every node but the root receives from one earlier node of
    a random order) is split at random across the graphs, and each graph gets
    ``extra_edges`` (default ``max(1, n // 20)``) random extra edges. All weights 1.
    """
    from mjconsensus.theory.graphs import Digraph, is_quasi_strongly_connected, union

    if n < 1 or n_graphs < 1:
        raise ValueError(f"need n >= 1 and n_graphs >= 1, got {n}, {n_graphs}")
    rng = np.random.default_rng(seed)
    extra = max(1, n // 20) if extra_edges is None else int(extra_edges)
    order = rng.permutation(n)
    w = np.zeros((n_graphs, n, n))
    for pos in range(1, n):
        parent = order[rng.integers(0, pos)]
        w[rng.integers(0, n_graphs), order[pos], parent] = 1.0
    if n > 1:
        for g in range(n_graphs):
            i, j = rng.integers(0, n, size=(2, extra))
            keep = i != j
            w[g, i[keep], j[keep]] = 1.0
    graphs = tuple(Digraph(w[g], name=f"G{g + 1}") for g in range(n_graphs))
    assert is_quasi_strongly_connected(union(graphs))
    return graphs


def random_scenario(n: int, *, duration: float, dt: float = 1e-3, seed: int = 0) -> RobotScenario:
    """Example 1's arms and gains, ``n`` of them, random start, on a random UJQSC schedule.

    Dwell times are random multiples of ``dt`` in [50 dt, 150 dt] (a :class:`RandomSchedule`).
    """
    from mjconsensus.scenarios.examples import example1
    from mjconsensus.theory.schedules import RandomSchedule

    base = example1(duration=duration, dt=dt)
    rng = np.random.default_rng(seed)
    q0 = np.zeros((n, 4))
    q0[:, 0] = rng.uniform(-np.pi, np.pi, n)
    q0[:, 2] = q0[:, 0] + rng.uniform(-0.5, 0.5, n)
    graphs = random_arborescence_graphs(n, seed=seed)
    schedule = RandomSchedule(graphs, seed=seed, min_dwell=50 * dt, max_dwell=150 * dt, quantum=dt)
    return RobotScenario(
        name=f"random{n}",
        params=base.params,
        gains=base.gains,
        schedule=schedule,
        q0=q0,
        duration=duration,
        dt=dt,
        description=f"{n} arms on a random UJQSC schedule (seed {seed})",
    )


def realistic_effects() -> dict:
    """The sections of ``examples/robots/realistic_arm.toml`` as dataclasses (a test keeps the two equal)."""
    from mjconsensus.scenarios.robot_effects import ControllerTiming, Network, Plant, Sensing

    return {
        "sensing": Sensing(noise_std=1e-4, encoder_counts=65536),
        "controller": ControllerTiming(rate_hz=1000.0, delay_s=0.001),
        "network": Network(delay_s=0.002, loss=0.01),
        "plant": Plant(damping=0.01, frictionloss=0.01, armature=0.01, torque_saturation=500.0, mismatch=0.05),
    }


def realistic_scenario(n: int, *, duration: float, dt: float = 1e-3, seed: int = 0) -> RobotScenario:
    """The realistic arm: Example 1 for ``n = 5``, else :func:`random_scenario`, with every effect on."""
    from dataclasses import replace

    from mjconsensus.scenarios.examples import example1

    base = example1(duration=duration, dt=dt) if n == 5 else random_scenario(n, duration=duration, dt=dt, seed=seed)
    return replace(base, name=f"realistic{n}", **realistic_effects())


def _raw_physics(world, q0: np.ndarray, n_steps: int) -> float:
    import mujoco

    m, d = world.model, world.data
    mujoco.mj_resetData(m, d)
    world.set_joints(q0)
    d.ctrl[:] = 0.0
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, n_steps)
    return time.perf_counter() - t0


def _timed(fn, clock=time.perf_counter):
    t0 = clock()
    out = fn()
    return clock() - t0, out


def _row(times: list[float], raw: list[float], n_steps: int, n_arms: int) -> dict:
    us = [t / n_steps * 1e6 for t in times]
    med = float(np.median(us))
    return {
        "us_per_step": med,
        "min_us_per_step": float(min(us)),
        "us_per_arm_step": med / n_arms,
        "ratio": float(np.median([t / r for t, r in zip(times, raw)])),
        "samples_us_per_step": us,
    }


def _optional_row(times: list[float], raw: list[float], n_steps: int, n_arms: int, missing: str, error: str) -> dict:
    """A row that may not have run: ``missing`` says why it could not (unavailable), ``error`` why it failed."""
    if missing or error:
        return {"status": "unavailable" if missing else "failed", "reason": missing or error}
    return _row(times, raw, n_steps, n_arms)


def _load_recording():
    try:
        from mjconsensus.outputs.writers import write_recording  # what `run --rrd` writes, 3D arms included
    except ImportError as e:
        return None, f"mjconsensus.recording is not available ({e})"
    return write_recording, ""


def _live_runner(sc, n_steps: int, controller: str, world, url: str):
    """A function that runs ``sc`` streamed live to ``url`` (what ``run --connect URL`` does)."""
    from mjconsensus.outputs.live import LiveRecording, LiveTargets
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    def sim_and_stream() -> None:
        live = LiveRecording(sc, LiveTargets(connect=url).check(), planned_steps=n_steps, dt=sc.dt)
        try:
            tr, _ = simulate_mujoco(sc, controller=controller, world=world, on_chunk=live.on_chunk)
            live.finish(tr)
        finally:
            live.close()
        if live.error or live.flush_problem:
            raise RuntimeError(live.error or live.flush_problem)

    return sim_and_stream


def _live_server():
    """A local gRPC server for the live row, or ``(None, reason)``."""
    try:
        from mjconsensus.outputs.live import local_grpc_server

        return local_grpc_server(), ""
    except ImportError as e:
        return None, f"live streaming is not available ({e})"


def _bench_example1(duration: float, repeat: int, controller: str, log) -> dict:
    from mjconsensus.scenarios.examples import example1
    from mjconsensus.simulation import reference
    from mjconsensus.simulation.arms_world import ArmsWorld
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco
    from mjconsensus.simulation.runner import RunResult

    sc = example1(duration=duration)
    n_steps = reference.n_steps_for(duration, sc.dt)
    build_s, world = _timed(lambda: ArmsWorld.create(sc.params, sc.n_agents, dt=sc.dt, integrator=sc.integrator))
    write_recording, rec_reason = _load_recording()
    raw, ctrl, rec, live, ref = [], [], [], [], []
    rec_error = live_error = ""
    used = None
    traj = ref_traj = None
    server, live_reason = _live_server()
    with tempfile.TemporaryDirectory(prefix="mjconsensus-bench-") as tmp, contextlib.ExitStack() as stack:
        url = None
        if server is not None:
            try:
                url = stack.enter_context(server)
            except (OSError, RuntimeError) as e:
                live_error = f"no local gRPC server: {e}"
        for r in range(repeat):
            raw.append(_raw_physics(world, sc.q0, n_steps))
            t, (traj, _) = _timed(lambda: simulate_mujoco(sc, controller=controller, world=world))
            ctrl.append(t)
            used = traj.mujoco.controller
            if write_recording is not None and not rec_error:
                path = Path(tmp) / f"example1-{r}.rrd"

                def sim_and_record(path=path):
                    tr, _ = simulate_mujoco(sc, controller=controller, world=world)
                    write_recording(RunResult(sc, tr, "mujoco", sc.duration, sc.dt, n_steps, 0.0), path)

                try:
                    rec.append(_timed(sim_and_record)[0])
                except Exception as e:
                    rec_error = f"{type(e).__name__}: {e}"
            if url is not None and not live_error:
                try:
                    live.append(_timed(_live_runner(sc, n_steps, controller, world, url))[0])
                except Exception as e:
                    live_error = f"{type(e).__name__}: {e}"
            t, ref_traj = _timed(lambda: reference.simulate(sc))
            ref.append(t)
            log(
                f"example1 repetition {r + 1}/{repeat}: raw {raw[-1]:.3f} s, controlled {ctrl[-1]:.3f} s"
                + (f", with recording {rec[-1]:.3f} s" if len(rec) == r + 1 else "")
                + (f", streamed live {live[-1]:.3f} s" if len(live) == r + 1 else "")
                + f", reference {ref[-1]:.3f} s"
            )
    rows = {"raw_physics": _row(raw, raw, n_steps, sc.n_agents), "controlled": _row(ctrl, raw, n_steps, sc.n_agents)}
    rows["controlled_recording"] = _optional_row(rec, raw, n_steps, sc.n_agents, rec_reason, rec_error)
    rows["controlled_live"] = _optional_row(live, raw, n_steps, sc.n_agents, live_reason, live_error)
    rows["reference"] = _row(ref, raw, n_steps, sc.n_agents)
    assert traj is not None and ref_traj is not None  # repeat >= 1
    diff = np.abs(traj.joints - ref_traj.joints)
    return {
        "n_arms": sc.n_agents,
        "steps": n_steps,
        "dt": sc.dt,
        "integrator": sc.integrator,
        "duration_s": duration,
        "controller": used,
        "status": traj.status,
        "build_s": build_s,
        "rows": rows,
        "accuracy": {
            "max_abs_link_angle_diff_rad": float(diff[..., 0].max()),
            "max_abs_rotor_angle_diff_rad": float(diff[..., 2].max()),
            "max_abs_velocity_diff_rad_s": float(diff[..., [1, 3]].max()),
            "tolerance_rad": ACCURACY_TOL_RAD,
            "ok": bool(max(diff[..., 0].max(), diff[..., 2].max()) <= ACCURACY_TOL_RAD),
        },
    }


def _raw_and_controlled(sc, world, n_steps: int, repeat: int, controller: str, log, label: str):
    """``(raw seconds, controlled seconds, last trajectory)``, alternating the two, ``repeat`` times."""
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    raw, ctrl = [], []
    traj = None
    for r in range(repeat):
        raw.append(_raw_physics(world, sc.q0, n_steps))
        t, (traj, _) = _timed(lambda: simulate_mujoco(sc, controller=controller, world=world))
        ctrl.append(t)
        log(f"{label} repetition {r + 1}/{repeat}: raw {raw[-1]:.3f} s, controlled {ctrl[-1]:.3f} s")
    return raw, ctrl, traj


def _bench_arms(n: int, duration: float, repeat: int, controller: str, log) -> dict:
    from mjconsensus.simulation import reference
    from mjconsensus.simulation.arms_world import ArmsWorld

    sc = random_scenario(n, duration=duration)
    n_steps = reference.n_steps_for(duration, sc.dt)
    build_s, world = _timed(lambda: ArmsWorld.create(sc.params, n, dt=sc.dt, integrator=sc.integrator))
    raw, ctrl, traj = _raw_and_controlled(sc, world, n_steps, repeat, controller, log, f"N = {n}")
    nnz = [int(np.count_nonzero(g.weights)) for g in sc.schedule.graphs]
    assert traj is not None  # repeat >= 1
    return {
        "n_arms": n,
        "steps": n_steps,
        "duration_s": duration,
        "build_s": build_s,
        "graphs": len(nnz),
        "edges_per_graph": nnz,
        "controller": traj.mujoco.controller,
        "status": traj.status,
        "rows": {"raw_physics": _row(raw, raw, n_steps, n), "controlled": _row(ctrl, raw, n_steps, n)},
    }


def _bench_realistic(n: int, duration: float, repeat: int, controller: str, log) -> dict:
    from mjconsensus.simulation import reference
    from mjconsensus.simulation.arms_world import ArmsWorld

    sc = realistic_scenario(n, duration=duration)
    n_steps = reference.n_steps_for(duration, sc.dt)
    build_s, world = _timed(lambda: ArmsWorld.for_scenario(sc))
    raw, ctrl, traj = _raw_and_controlled(sc, world, n_steps, repeat, controller, log, f"realistic N = {n}")
    return {
        "n_arms": n,
        "steps": n_steps,
        "duration_s": duration,
        "build_s": build_s,
        "controller": traj.mujoco.controller,
        "status": traj.status,
        "peak_torque": traj.mujoco.peak_torque,
        "final_link_spread_rad": float(np.ptp(traj.joints[-1, :, 0])),
        "rows": {"raw_physics": _row(raw, raw, n_steps, n), "controlled": _row(ctrl, raw, n_steps, n)},
    }


# A user's Python controller (mc.controllers.Consensus: the paper's protocol in vectorised numpy)
# against the compiled controller at the same sample rate on Example 1: at most these ratios (issue 19).
PYTHON_CONTROLLER_TARGETS = {100.0: 1.3, 1000.0: 2.0}


def _bench_python_controller(duration: float, repeat: int, log) -> dict:
    """Example 1 sampled at 100 Hz and 1 kHz: the compiled controller and a Python ``mc.Controller``."""
    from dataclasses import replace

    from mjconsensus.scenarios.examples import example1
    from mjconsensus.scenarios.robot_effects import ControllerTiming
    from mjconsensus.simulation.arms_world import ArmsWorld
    from mjconsensus.simulation.controllers import Consensus
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    rows = {}
    for rate, limit in PYTHON_CONTROLLER_TARGETS.items():
        sc = replace(example1(duration=duration), controller=ControllerTiming(rate_hz=rate))
        world = ArmsWorld.for_scenario(sc)
        compiled, python = [], []
        for r in range(repeat):
            # CPU time of the process: on a shared machine wall time holds the other jobs' turns.
            cpu = time.process_time
            compiled.append(_timed(lambda sc=sc, world=world: simulate_mujoco(sc, world=world), cpu)[0])
            t, (traj, _) = _timed(
                lambda sc=sc, world=world: simulate_mujoco(sc, world=world, controller=Consensus()), cpu
            )
            python.append(t)
            log(
                f"Python controller at {rate:g} Hz repetition {r + 1}/{repeat}: compiled {compiled[-1]:.3f} s, "
                f"Python {python[-1]:.3f} s"
            )
        ratio = float(np.median([p / c for p, c in zip(python, compiled)]))
        rows[f"{rate:g}_hz"] = {
            "rate_hz": rate,
            "controller": traj.mujoco.controller,
            "compiled_s": float(np.median(compiled)),
            "python_s": float(np.median(python)),
            "ratio": ratio,
            "max_ratio": limit,
            "met": bool(ratio <= limit) if duration >= 60.0 else None,  # judged on the default run length only
        }
    return rows


def run_bench(
    *,
    duration: float = 60.0,
    repeat: int = 5,
    arms: tuple[int, ...] = (5, 50, 500, 1000),
    arms_duration: float = 1.0,
    realistic: tuple[int, ...] = (5, 1000),
    controller: str = "auto",
    log: Callable[[str], None] | None = None,
) -> dict:
    """Run every row once per repetition and return the results (see the module docstring).

    ``duration``: simulated seconds of Example 1 (and of the 5-arm realistic run); ``arms``: the
    N of the scaling rows, each run for ``arms_duration`` simulated seconds; ``realistic``: the N
    of the realistic-arm rows (5: ``duration``, others: ``arms_duration``); ``controller``: as in
    :func:`simulate_mujoco`. ``log(str)`` gets a line per repetition.
    """

    from mjconsensus.simulation.mujoco_engine import CONTROLLERS

    if repeat < 1:
        raise ValueError(f"repeat must be >= 1, got {repeat}")
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; expected one of {', '.join(CONTROLLERS)}")
    for name, values in (("arms", arms), ("realistic", realistic)):
        if any(int(n) != n or n < 1 for n in values):
            raise ValueError(f"{name} must be positive integers, got {values}")
        if max(values, default=0) > MAX_AGENTS:
            raise ValueError(
                f"--{name}: at most {MAX_AGENTS} arms per run (as for a scenario's agent.count), got {max(values)}"
            )
    log = log or (lambda s: None)
    ex1 = _bench_example1(duration, repeat, controller, log)
    scaling = [_bench_arms(int(n), arms_duration, repeat, controller, log) for n in arms]
    real = [_bench_realistic(int(n), duration if n == 5 else arms_duration, repeat, controller, log) for n in realistic]
    python_controller = _bench_python_controller(duration, repeat, log)
    from mjconsensus.studies.env_bench import bench_env

    env = bench_env(duration, repeat, log)
    checks = {
        "example1_controlled": ex1["rows"]["controlled"]["ratio"],
        "example1_controlled_recording": ex1["rows"]["controlled_recording"].get("ratio"),
        "example1_controlled_live": ex1["rows"]["controlled_live"].get("ratio"),
    }
    for s in scaling:
        if s["n_arms"] == 1000:
            checks["n1000_controlled"] = s["rows"]["controlled"]["ratio"]
    for s in real:
        if s["n_arms"] in (5, 1000):
            checks[f"realistic_n{s['n_arms']}_controlled"] = s["rows"]["controlled"]["ratio"]
    checks["env_dm_env_step"] = env["rows"]["dm_env_step"]["ratio"]
    checks["env_pettingzoo_step"] = env["rows"]["pettingzoo_step"]["ratio"]
    return {
        "machine": machine_info(),
        "settings": {
            "duration_s": duration,
            "repeat": repeat,
            "arms": list(arms),
            "arms_duration_s": arms_duration,
            "realistic": list(realistic),
            "controller": controller,
        },
        "example1": ex1,
        "scaling": scaling,
        "realistic": real,
        "python_controller": python_controller,
        "environments": env,
        "targets": {k: _judge(k, v, arms_duration if "n1000" in k else duration) for k, v in checks.items()},
    }


def _judge(name: str, ratio: float | None, duration: float) -> dict:
    """A target's verdict: ``met`` is None when the ratio is missing or the run too short to judge."""
    out: dict = {"ratio": ratio, "max_ratio": TARGETS[name], "met": None, "min_duration_s": TARGET_MIN_DURATION_S[name]}
    if ratio is None:
        out["not_judged"] = "no ratio (the row did not run)"
    elif duration < TARGET_MIN_DURATION_S[name]:
        out["not_judged"] = (
            f"the target is for runs of at least {TARGET_MIN_DURATION_S[name]:g} s; this one is {duration:g} s"
        )
    else:
        out["met"] = bool(ratio <= TARGETS[name])
    return out


def machine_info(**extra: object) -> dict:
    """The machine a benchmark ran on (cores, platform, versions), with ``extra`` entries."""
    import mujoco

    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        **extra,
    }


def format_table(res: dict) -> str:
    """The results as a plain-text table."""
    lines = []
    ex = res["example1"]
    lines.append(
        f"Example 1: {ex['n_arms']} arms, {ex['integrator']}, dt = {ex['dt'] * 1e3:g} ms, {ex['steps']} steps, "
        f"controller {ex['controller']} (median of {res['settings']['repeat']})"
    )
    lines.append(f"  {'row':<24}{'us/step':>10}{'ratio':>8}")
    for name, row in ex["rows"].items():
        if "us_per_step" in row:
            lines.append(f"  {name:<24}{row['us_per_step']:>10.2f}{row['ratio']:>8.3f}")
        else:
            lines.append(f"  {name:<24}{row['status']:>18}  ({row['reason']})")
    acc = ex["accuracy"]
    lines.append(
        f"  MuJoCo vs reference: max |link angle diff| {acc['max_abs_link_angle_diff_rad']:.2e} rad, "
        f"rotor {acc['max_abs_rotor_angle_diff_rad']:.2e} rad (tolerance {acc['tolerance_rad']:g}: "
        f"{'ok' if acc['ok'] else 'FAILED'})"
    )
    lines.append(f"Scaling: random UJQSC schedule, {res['settings']['arms_duration_s']:g} s simulated per run")
    lines.append(
        f"  {'N':>6}{'raw us/step':>13}{'ctrl us/step':>14}{'ratio':>8}"
        f"{'raw us/arm':>12}{'ctrl us/arm':>13}{'build s':>9}"
    )
    for s in res["scaling"]:
        r, c = s["rows"]["raw_physics"], s["rows"]["controlled"]
        lines.append(
            f"  {s['n_arms']:>6}{r['us_per_step']:>13.2f}{c['us_per_step']:>14.2f}{c['ratio']:>8.3f}"
            f"{r['us_per_arm_step']:>12.3f}{c['us_per_arm_step']:>13.3f}{s['build_s']:>9.2f}"
        )
    if res.get("realistic"):
        lines.append("Realistic arm (examples/robots/realistic_arm.toml: every effect on), same model for raw physics")
        lines.append(f"  {'N':>6}{'raw us/step':>13}{'ctrl us/step':>14}{'ratio':>8}{'peak N m':>10}{'build s':>9}")
        for s in res["realistic"]:
            r, c = s["rows"]["raw_physics"], s["rows"]["controlled"]
            lines.append(
                f"  {s['n_arms']:>6}{r['us_per_step']:>13.2f}{c['us_per_step']:>14.2f}{c['ratio']:>8.3f}"
                f"{s['peak_torque']:>10.4g}{s['build_s']:>9.2f}"
            )
    if res.get("python_controller"):
        lines.append("Python controller (mc.controllers.Consensus) against the compiled one, Example 1, same rate")
        lines.append(f"  {'rate':>8}{'compiled s':>12}{'Python s':>10}{'ratio':>8}  target")
        for row in res["python_controller"].values():
            verdict = "judged on 60 s runs" if row["met"] is None else ("met" if row["met"] else "NOT met")
            lines.append(
                f"  {row['rate_hz']:>6g}Hz{row['compiled_s']:>12.3f}{row['python_s']:>10.3f}{row['ratio']:>8.3f}"
                f"  <= {row['max_ratio']:g}: {verdict}"
            )
    if res.get("environments"):
        from mjconsensus.studies.env_bench import format_env

        lines.extend(format_env(res["environments"]))
    lines.append("Targets (ratio to raw physics):")
    for k, t in res["targets"].items():
        verdict = f"not judged: {t['not_judged']}" if t["met"] is None else ("met" if t["met"] else "NOT met")
        ratio = "n/a" if t["ratio"] is None else f"{t['ratio']:.3f}"
        lines.append(f"  {k:<32}{ratio:>8} <= {t['max_ratio']:g}: {verdict}")
    return "\n".join(lines)
