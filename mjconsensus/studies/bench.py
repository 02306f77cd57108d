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
   a ``rerun --serve-relay`` server in another process on this machine: samples go out as
   columns about every 0.1 s of wall time while the run goes, the rest at the end, flushed.
5. ``reference``: the exact reference simulation of the same scenario at the same ``dt``.
6. ``scaling``: raw physics and the controlled run for N arms on a random UJQSC schedule.
7. ``realistic``: the realistic arm of ``examples/robots/realistic_arm.toml`` (every effect of
   docs/robots.md on: 1 kHz sampling, delays, loss, noise, quantisation, damping, friction,
   armature, saturation, mismatch), at 5 arms (Example 1) and N arms (random schedule): raw
   physics of that same model (damping, friction constraints and all) and the controlled run.
8. ``whole_command``: ``mjconsensus run example1 --duration 40 --summary s.json`` in a new
   process, timed from its start to its exit, less the same command for 0.1 s (the start-up
   every run pays), against raw physics of 40 s.
9. ``sweep``: :func:`~mjconsensus.studies.sweep_bench.sweep_rows`, 24 cases of 10 s of Example
   1 on 1 and then 2 Dask workers: everything but stepping per case (one worker) and the
   2-worker efficiency (cases/s with 2 workers over twice that with 1) of the whole sweep.
10. ``python_controller``: a user's Python ``mc.Controller`` (``mc.controllers.Consensus``)
    against the compiled controller at the same sample rate, Example 1 at 100 Hz and 1 kHz, in
    CPU time.
11. ``builds``: seconds to build and compile N arms (the largest N of the scaling rows): equal,
    mismatched (``[plant] mismatch``), and from three model files (targets for N = 1000: 2 s, 3 s).
12. ``environments``: one step of ``mc.env`` at 100 Hz on Example 1 (dm_env, Gymnasium,
    PettingZoo) beside raw physics of its 10 steps (:mod:`mjconsensus.studies.env_bench`).

Each figure is the median over ``repeat`` repetitions; a ratio is the median over
repetitions of (row time / raw-physics time of the same repetition), so slow drifts of the
machine cancel. In Example 1's controlled, recording and live rows that raw-physics time
brackets the row: the mean of raw physics run just before and just after it (a machine whose
speed changes from one second to the next otherwise moves a ratio by a tenth or more); the
reference row is divided by the repetition's first raw run. Model compilation is timed
separately and not counted.

The rows are a registry: :data:`SECTIONS`, in the order they run and print. A new block of
rows is one :func:`add_section` call with a :class:`Section` (its run function, its lines of
the table, its :class:`Target` s); each row may say where its time goes (``parts``, in units of
raw physics: :data:`PARTS`), which ``scripts/performance_figure.py`` draws as a stacked bar.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mjconsensus.scenarios.fields import MAX_AGENTS  # the cap on a scenario's agents applies to the scaling rows too
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.studies.env_bench import ENV_TARGETS  # the environments' rows (issue 21)
from mjconsensus.studies.sweep_bench import machine_info  # one way: sweep_bench does not import this module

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
    "targets",
    "add_section",
    "Section",
    "Target",
    "BenchSettings",
    "SECTIONS",
    "PARTS",
]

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


class Seconds(float):
    """Wall seconds, with the CPU seconds of the same span (``cpu``: every thread of this process,
    or of a child process): on a shared machine the CPU time is not inflated by waiting for a core."""

    cpu: float  # NaN: not measured

    def __new__(cls, wall: float, cpu: float = float("nan")) -> Seconds:
        out = super().__new__(cls, wall)
        out.cpu = cpu
        return out


def _raw_physics(world, q0: np.ndarray, n_steps: int) -> Seconds:
    import mujoco

    m, d = world.model, world.data
    mujoco.mj_resetData(m, d)
    world.set_joints(q0)
    d.ctrl[:] = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    mujoco.mj_step(m, d, n_steps)
    return Seconds(time.perf_counter() - t0, time.process_time() - c0)


def _mean_seconds(a: Seconds, b: Seconds) -> Seconds:
    """The mean of two timings, wall and CPU: raw physics just before and just after a row."""
    return Seconds((a + b) / 2, (a.cpu + b.cpu) / 2)


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return Seconds(time.perf_counter() - t0, time.process_time() - c0), out


def _row(times: Sequence[float], raw: Sequence[float], n_steps: int, n_arms: int) -> dict:
    """A row's figures; ``cpu_ratio`` too where both timings carry their CPU seconds (:class:`Seconds`)."""
    us = [t / n_steps * 1e6 for t in times]
    med = float(np.median(us))
    out = {
        "us_per_step": med,
        "min_us_per_step": float(min(us)),
        "us_per_arm_step": med / n_arms,
        "ratio": float(np.median([t / r for t, r in zip(times, raw)])),
        "samples_us_per_step": us,
    }
    cpu = [(getattr(t, "cpu", np.nan), getattr(r, "cpu", np.nan)) for t, r in zip(times, raw)]
    if cpu and all(np.isfinite(c) and r > 0 for c, r in cpu):
        each = [float(c / r) for c, r in cpu]  # each repetition's: the spread about the median
        out["samples_cpu_ratio"] = each
        out["cpu_ratio"] = float(np.median(each))
    return out


def _optional_row(
    times: Sequence[float], raw: Sequence[float], n_steps: int, n_arms: int, missing: str, error: str
) -> dict:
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
    # each row's raw physics: the mean of the raw runs just before and just after it (bracketed)
    raw_ctrl, raw_rec, raw_live = [], [], []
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
            after = _raw_physics(world, sc.q0, n_steps)
            raw_ctrl.append(_mean_seconds(raw[-1], after))
            before = after
            if write_recording is not None and not rec_error:
                path = Path(tmp) / f"example1-{r}.rrd"

                def sim_and_record(path=path):
                    tr, _ = simulate_mujoco(sc, controller=controller, world=world)
                    write_recording(RunResult(sc, tr, "mujoco", sc.duration, sc.dt, n_steps, 0.0), path)

                try:
                    rec.append(_timed(sim_and_record)[0])
                except Exception as e:
                    rec_error = f"{type(e).__name__}: {e}"
                after = _raw_physics(world, sc.q0, n_steps)  # the live row's bracket starts here in any case
                if not rec_error:
                    raw_rec.append(_mean_seconds(before, after))
                before = after
            if url is not None and not live_error:
                try:
                    live.append(_timed(_live_runner(sc, n_steps, controller, world, url))[0])
                    raw_live.append(_mean_seconds(before, _raw_physics(world, sc.q0, n_steps)))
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
    rows = {
        "raw_physics": _row(raw, raw, n_steps, sc.n_agents),
        "controlled": _row(ctrl, raw_ctrl, n_steps, sc.n_agents),
    }
    rows["controlled_recording"] = _optional_row(rec, raw_rec, n_steps, sc.n_agents, rec_reason, rec_error)
    rows["controlled_live"] = _optional_row(live, raw_live, n_steps, sc.n_agents, live_reason, live_error)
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


# --- the rows: a registry of sections, each with its targets -------------------------------------


@dataclass(frozen=True)
class BenchSettings:
    """What one ``mjconsensus bench`` runs (the arguments of :func:`run_bench`)."""

    duration: float = 60.0
    repeat: int = 5
    arms: tuple[int, ...] = (5, 50, 500, 1000)
    arms_duration: float = 1.0
    realistic: tuple[int, ...] = (5, 1000)
    controller: str = "auto"
    sweep_cases: int = 24
    sweep_duration: float | None = None  # None: min(10, duration)

    @property
    def command_duration(self) -> float:
        """Simulated seconds of the whole-command row: 40 (the issue's command), less for a short bench."""
        return min(COMMAND_DURATION_S, self.duration)

    @property
    def case_duration(self) -> float:
        return min(10.0, self.duration) if self.sweep_duration is None else self.sweep_duration


def _always(result: Any) -> bool:
    """Every run: a target that applies whatever ran."""
    return True


def _bench_duration(st: BenchSettings) -> float:
    """The run length a target is judged by: Example 1's simulated seconds."""
    return st.duration


def _every_run(st: BenchSettings) -> bool:
    """A section that every run includes."""
    return True


@dataclass(frozen=True)
class Target:
    """A limit on one figure of a section's result.

    ``value(result)`` is the figure (None if its row did not run); ``present(result)`` whether the
    target applies at all to this run (e.g. a 1000-arm target only when 1000 arms ran); the target
    is judged only when ``duration(settings) >= min_duration_s`` (a shorter run weighs fixed costs
    more). ``at_least``: the figure must reach the limit (an efficiency), else stay under it (a ratio).
    """

    name: str
    limit: float
    value: Callable[[Any], float | None]
    min_duration_s: float = 0.0
    duration: Callable[[BenchSettings], float] = _bench_duration
    at_least: bool = False
    present: Callable[[Any], bool] = _always


@dataclass(frozen=True)
class Section:
    """A block of rows: ``run(settings, log)`` returns the section's result (JSON-able), stored
    under ``name``; ``format(result, settings)`` its lines of the table; ``enabled(settings)``
    whether this run includes it. Each row's dict may carry ``parts``: where its time goes, in
    units of raw physics (:data:`PARTS`), for the stacked bars of docs/performance.md."""

    name: str
    run: Callable[[BenchSettings, Callable[[str], None]], Any]
    format: Callable[[Any, BenchSettings], list[str]]
    targets: tuple[Target, ...] = ()
    enabled: Callable[[BenchSettings], bool] = _every_run


PARTS = ("physics", "controller", "recording", "start-up", "other")  # the stacked bars' parts, in this order
COMMAND_DURATION_S = 40.0
SECTIONS: list[Section] = []  # in the order they run and print; add rows with add_section


def add_section(section: Section) -> Section:
    """Register a block of rows (replacing one of the same name); returns it."""
    SECTIONS[:] = [s for s in SECTIONS if s.name != section.name]
    SECTIONS.append(section)
    return section


def _target(name: str) -> Target:
    for s in SECTIONS:
        for t in s.targets:
            if t.name == name:
                return t
    raise KeyError(name)


def _ratio_of(row: str) -> Callable[[dict], float | None]:
    return lambda res: res["rows"][row].get("ratio")


def _n_arms_ratio(n: int) -> Callable[[list], float | None]:
    return lambda res: next(s["rows"]["controlled"]["ratio"] for s in res if s["n_arms"] == n)


def _has_n(n: int) -> Callable[[list], bool]:
    return lambda res: any(s["n_arms"] == n for s in res)


def _parts(**parts: float) -> dict:
    return {k: float(max(parts.get(k.replace("-", "_"), 0.0), 0.0)) for k in PARTS}


def _example1_parts(rows: dict) -> None:
    """Where each MuJoCo row of Example 1 spends its time, in units of raw physics: ``parts`` from
    the wall-clock ratios, ``cpu_parts`` from the CPU-time ones."""
    for key, ratio in (("parts", "ratio"), ("cpu_parts", "cpu_ratio")):
        if ratio not in rows["controlled"]:
            continue
        ctrl = rows["controlled"][ratio]
        rows["raw_physics"][key] = _parts(physics=1.0)
        rows["controlled"][key] = _parts(physics=1.0, controller=ctrl - 1)
        for name in ("controlled_recording", "controlled_live"):
            if ratio in rows[name]:
                rows[name][key] = _parts(physics=1.0, controller=ctrl - 1, recording=rows[name][ratio] - ctrl)


def _section_example1(st: BenchSettings, log) -> dict:
    res = _bench_example1(st.duration, st.repeat, st.controller, log)
    _example1_parts(res["rows"])
    return res


def _format_example1(ex: dict, st: BenchSettings) -> list[str]:
    lines = [
        f"Example 1: {ex['n_arms']} arms, {ex['integrator']}, dt = {ex['dt'] * 1e3:g} ms, {ex['steps']} steps, "
        f"controller {ex['controller']} (median of {st.repeat})",
        f"  {'row':<24}{'us/step':>10}{'ratio':>8}{'CPU-time ratio':>16}  (its repetitions: min-max)",
    ]
    for name, row in ex["rows"].items():
        if "us_per_step" in row:
            cpu = ""
            if "cpu_ratio" in row:
                each = row["samples_cpu_ratio"]
                cpu = f"{row['cpu_ratio']:>16.3f}  ({min(each):.3f}-{max(each):.3f})"
            lines.append(f"  {name:<24}{row['us_per_step']:>10.2f}{row['ratio']:>8.3f}{cpu}")
        else:
            lines.append(f"  {name:<24}{row['status']:>18}  ({row['reason']})")
    acc = ex["accuracy"]
    lines.append(
        f"  MuJoCo vs reference: max |link angle diff| {acc['max_abs_link_angle_diff_rad']:.2e} rad, "
        f"rotor {acc['max_abs_rotor_angle_diff_rad']:.2e} rad (tolerance {acc['tolerance_rad']:g}: "
        f"{'ok' if acc['ok'] else 'FAILED'})"
    )
    return lines


def _format_arm_runs(title: str, runs: list, extra: tuple[tuple[str, int, Callable[[dict], str]], ...]) -> list[str]:
    """A table of N-arm runs: raw and controlled us/step and their ratio, then ``extra`` columns
    (header, width, cell of a run)."""
    head = "".join(f"{h:>{w}}" for h, w, _ in extra)
    lines = [title, f"  {'N':>6}{'raw us/step':>13}{'ctrl us/step':>14}{'ratio':>8}{head}"]
    for s in runs:
        r, c = s["rows"]["raw_physics"], s["rows"]["controlled"]
        cells = "".join(f"{cell(s):>{w}}" for _, w, cell in extra)
        lines.append(f"  {s['n_arms']:>6}{r['us_per_step']:>13.2f}{c['us_per_step']:>14.2f}{c['ratio']:>8.3f}{cells}")
    return lines


def _format_scaling(scaling: list, st: BenchSettings) -> list[str]:
    return _format_arm_runs(
        f"Scaling: random UJQSC schedule, {st.arms_duration:g} s simulated per run",
        scaling,
        (
            ("raw us/arm", 12, lambda s: f"{s['rows']['raw_physics']['us_per_arm_step']:.3f}"),
            ("ctrl us/arm", 13, lambda s: f"{s['rows']['controlled']['us_per_arm_step']:.3f}"),
            ("build s", 9, lambda s: f"{s['build_s']:.2f}"),
        ),
    )


def _format_realistic(real: list, st: BenchSettings) -> list[str]:
    return _format_arm_runs(
        "Realistic arm (examples/robots/realistic_arm.toml: every effect on), same model for raw physics",
        real,
        (("peak N m", 10, lambda s: f"{s['peak_torque']:.4g}"), ("build s", 9, lambda s: f"{s['build_s']:.2f}")),
    )


def _command(args: list[str], cwd: str) -> Seconds:
    """Wall (and CPU) seconds of ``python -m mjconsensus ARGS`` in a new process, from its start to its exit."""
    import resource
    import subprocess
    import sys

    root = str(Path(__file__).resolve().parents[2])  # the folder that holds the package
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "mjconsensus", *args], cwd=cwd, env=env, capture_output=True, text=True
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    t = Seconds(time.perf_counter() - t0, cpu)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise RuntimeError(f"mjconsensus {' '.join(args)} exited {done.returncode}: {last}")
    return t


def _section_command(st: BenchSettings, log) -> dict:
    """``mjconsensus run example1 --duration D --summary s.json`` timed from process start to exit."""
    from mjconsensus.scenarios.examples import example1
    from mjconsensus.simulation import reference
    from mjconsensus.simulation.arms_world import ArmsWorld
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    d = st.command_duration
    sc = example1(duration=d)
    n_steps = reference.n_steps_for(d, sc.dt)
    world = ArmsWorld.create(sc.params, sc.n_agents, dt=sc.dt, integrator=sc.integrator)
    raw: list[Seconds] = []
    ctrl: list[Seconds] = []
    whole: list[Seconds] = []
    start: list[Seconds] = []
    with tempfile.TemporaryDirectory(prefix="mjconsensus-bench-") as tmp:
        for r in range(st.repeat):
            raw.append(_raw_physics(world, sc.q0, n_steps))
            ctrl.append(_timed(lambda: simulate_mujoco(sc, world=world))[0])
            whole.append(_command(["run", "example1", "--duration", f"{d:g}", "--summary", "s.json"], tmp))
            start.append(_command(["run", "example1", "--duration", "0.1", "--summary", "s0.json"], tmp))
            log(
                f"whole command repetition {r + 1}/{st.repeat}: {whole[-1]:.3f} s for {d:g} s, "
                f"{start[-1]:.3f} s for 0.1 s; raw physics {raw[-1]:.3f} s, controlled in-process {ctrl[-1]:.3f} s"
            )
    row = _row([Seconds(w - s, w.cpu - s.cpu) for w, s in zip(whole, start)], raw, n_steps, sc.n_agents)
    row.update(
        whole_s=float(np.median(whole)),
        startup_s=float(np.median(start)),
        raw_physics_s=float(np.median(raw)),
        controlled_s=float(np.median(ctrl)),
        whole_cpu_s=float(np.median([w.cpu for w in whole])),
        startup_cpu_s=float(np.median([s.cpu for s in start])),
    )
    for key, of in (("parts", float), ("cpu_parts", lambda t: t.cpu)):
        c = float(np.median([of(t) / of(r) for t, r in zip(ctrl, raw)]))
        su = float(np.median([of(s) / of(r) for s, r in zip(start, raw)]))
        w = float(np.median([of(t) / of(r) for t, r in zip(whole, raw)]))
        row[key] = _parts(physics=1.0, controller=c - 1, start_up=su, other=w - su - c)
    return {
        "duration_s": d,
        "steps": n_steps,
        "command": f"run example1 --duration {d:g} --summary s.json",
        "rows": {"whole_command": row},
    }


def _format_command(res: dict, st: BenchSettings) -> list[str]:
    r = res["rows"]["whole_command"]
    return [
        f"Whole command: mjconsensus {res['command']}, process start to exit (median of {st.repeat})",
        f"  {r['whole_s']:.3f} s in all, {r['startup_s']:.3f} s for a 0.1 s run, "
        f"raw physics {r['raw_physics_s']:.3f} s: "
        f"(whole - 0.1 s run) / raw physics = {r['ratio']:.3f} (CPU time: {r.get('cpu_ratio', float('nan')):.3f})",
    ]


def _section_sweep(st: BenchSettings, log) -> dict:
    from mjconsensus.studies.sweep_bench import sweep_rows

    return sweep_rows(cases=st.sweep_cases, duration=st.case_duration, log=log)


def _format_sweep(res: dict, st: BenchSettings) -> list[str]:
    from mjconsensus.studies.sweep_bench import format_throughput

    return [
        f"Sweep: {res['cases']} cases of {res['duration_s']:g} s of Example 1 on MuJoCo, 1 then 2 workers",
        *format_throughput(res["throughput"]),
        f"  2 workers against 1: {res['speedup_2_vs_1']:.2f}x, efficiency {res['efficiency_2']:.3f}",
    ]


def _sweep_duration(st: BenchSettings) -> float:
    return st.case_duration


add_section(
    Section(
        "example1",
        _section_example1,
        _format_example1,
        (
            Target("example1_controlled", 1.2, _ratio_of("controlled"), 60.0),
            Target("example1_controlled_recording", 1.4, _ratio_of("controlled_recording"), 60.0),
            Target("example1_controlled_live", 1.3, _ratio_of("controlled_live"), 60.0),
        ),
    )
)
add_section(
    Section(
        "scaling",
        lambda st, log: [_bench_arms(int(n), st.arms_duration, st.repeat, st.controller, log) for n in st.arms],
        _format_scaling,
        (Target("n1000_controlled", 1.3, _n_arms_ratio(1000), 1.0, lambda s: s.arms_duration, present=_has_n(1000)),),
    )
)
add_section(
    Section(
        "realistic",
        lambda st, log: [
            _bench_realistic(int(n), st.duration if n == 5 else st.arms_duration, st.repeat, st.controller, log)
            for n in st.realistic
        ],
        _format_realistic,
        (
            Target("realistic_n5_controlled", 1.5, _n_arms_ratio(5), 60.0, present=_has_n(5)),
            Target(
                "realistic_n1000_controlled",
                1.15,
                _n_arms_ratio(1000),
                1.0,
                lambda s: s.arms_duration,
                present=_has_n(1000),
            ),
        ),
        enabled=lambda st: bool(st.realistic),
    )
)
add_section(
    Section(
        "whole_command",
        _section_command,
        _format_command,
        (Target("whole_command", 1.3, _ratio_of("whole_command"), COMMAND_DURATION_S, lambda s: s.command_duration),),
    )
)
add_section(
    Section(
        "sweep",
        _section_sweep,
        _format_sweep,
        (
            Target("sweep_non_stepping_fraction", 0.03, lambda r: r["non_stepping_fraction"], 10.0, _sweep_duration),
            Target("sweep_efficiency_2", 0.9, lambda r: r["efficiency_2"], 10.0, _sweep_duration, at_least=True),
        ),
        enabled=lambda st: st.sweep_cases > 0,
    )
)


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
            compiled.append(_timed(lambda sc=sc, world=world: simulate_mujoco(sc, world=world))[0].cpu)
            t, (traj, _) = _timed(lambda sc=sc, world=world: simulate_mujoco(sc, world=world, controller=Consensus()))
            python.append(t.cpu)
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


# Building worlds of distinct arms (issue 20): seconds for 1000 arms, build and compile.
BUILD_TARGETS_S = {"mismatched_1000": 2.0, "three_files_1000": 3.0}


def _bench_builds(n: int, repeat: int, log) -> dict:
    """Seconds to build and compile ``n`` arms: equal (Example 1's), each drawn apart by
    ``[plant] mismatch = 0.1``, and a third each from the three shipped arm files (``models/``);
    the median of ``repeat``, each after one untimed build (an arm file is read and compiled
    alone once per process). The targets are judged for ``n = 1000``."""
    from dataclasses import replace

    from mjconsensus.scenarios.robot_effects import Plant, plant_arms
    from mjconsensus.simulation.arm_files import arm_base, model_path
    from mjconsensus.simulation.arms_world import ArmsWorld
    from mjconsensus.theory.robot import RobotParams

    p = RobotParams()
    files = [model_path(f) for f in ("flexible_joint_arm.xml", "desk_arm.xml", "arm_template.xml")]
    models = [files[i % 3] for i in range(n)]
    cases = {
        "equal": lambda: ArmsWorld.create(p, n),
        "mismatched": lambda: ArmsWorld.create(plant_arms((p,) * n, Plant(mismatch=0.1, seed=1)), n),
        "three_files": lambda: ArmsWorld.create(
            [replace(arm_base(f).params, gravity=p.gravity) for f in models], n, models=models
        ),
    }
    out: dict = {}
    for name, build in cases.items():
        build()
        times = [_timed(build)[0] for _ in range(repeat)]
        log(f"build {n} {name} arms: {', '.join(f'{t:.2f} s' for t in times)}")
        key = f"{name}_{n}"
        out[key] = {"n_arms": n, "build_s": float(np.median(times))}
        if key in BUILD_TARGETS_S:
            out[key] |= {"max_s": BUILD_TARGETS_S[key], "met": bool(out[key]["build_s"] <= BUILD_TARGETS_S[key])}
    return out


def _python_ratio(key: str) -> Callable[[dict], float | None]:
    return lambda rows: rows[key]["ratio"]


def _format_python_controller(rows: dict, st: BenchSettings) -> list[str]:
    lines = ["Python controller (mc.controllers.Consensus) against the compiled one, Example 1, same rate"]
    lines.append(f"  {'rate':>8}{'compiled s':>12}{'Python s':>10}{'ratio':>8}")
    for row in rows.values():
        lines.append(f"  {row['rate_hz']:>6g}Hz{row['compiled_s']:>12.3f}{row['python_s']:>10.3f}{row['ratio']:>8.3f}")
    return lines


def _format_builds(builds: dict, st: BenchSettings) -> list[str]:
    lines = ["Building arms (build and compile, s):"]
    for name, b in builds.items():
        verdict = f" <= {b['max_s']:g}: {'met' if b['met'] else 'NOT met'}" if "max_s" in b else ""
        lines.append(f"  {name:<24}{b['build_s']:>8.2f}{verdict}")
    return lines


def _section_environments(st: BenchSettings, log) -> dict:
    from mjconsensus.studies.env_bench import bench_env

    return bench_env(min(10.0, st.duration), st.repeat, log)


def _format_environments(res: dict, st: BenchSettings) -> list[str]:
    from mjconsensus.studies.env_bench import format_env

    return format_env(res)


def _env_ratio(row: str) -> Callable[[dict], float | None]:
    return lambda res: res["rows"][row]["ratio"]


def _env_duration(st: BenchSettings) -> float:
    return min(10.0, st.duration)


add_section(
    Section(
        "python_controller",
        lambda st, log: _bench_python_controller(st.duration, st.repeat, log),
        _format_python_controller,
        tuple(
            Target(f"python_controller_{rate:g}_hz", limit, _python_ratio(f"{rate:g}_hz"), 60.0)
            for rate, limit in PYTHON_CONTROLLER_TARGETS.items()
        ),
    )
)
add_section(
    Section(
        "builds",
        lambda st, log: _bench_builds(int(max(st.arms, default=1000)), st.repeat, log),
        _format_builds,
    )
)
add_section(
    Section(
        "environments",
        _section_environments,
        _format_environments,
        (
            Target("env_dm_env_step", ENV_TARGETS["env_dm_env_step"], _env_ratio("dm_env_step"), 10.0, _env_duration),
            Target(
                "env_pettingzoo_step",
                ENV_TARGETS["env_pettingzoo_step"],
                _env_ratio("pettingzoo_step"),
                10.0,
                _env_duration,
            ),
        ),
    )
)


def targets() -> dict[str, float]:
    """Every registered target's limit by name."""
    return {t.name: t.limit for s in SECTIONS for t in s.targets}


def run_bench(
    *,
    duration: float = 60.0,
    repeat: int = 5,
    arms: tuple[int, ...] = (5, 50, 500, 1000),
    arms_duration: float = 1.0,
    realistic: tuple[int, ...] = (5, 1000),
    controller: str = "auto",
    sweep_cases: int | None = None,
    sweep_duration: float | None = None,
    only: tuple[str, ...] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Run every registered section (:data:`SECTIONS`; ``only``: these by name) and return the results.

    ``duration``: simulated seconds of Example 1 (and of the 5-arm realistic run; the whole
    command runs ``min(40, duration)``); ``arms``: the N of the scaling rows, each run for
    ``arms_duration`` simulated seconds; ``realistic``: the N of the realistic-arm rows (5:
    ``duration``, others: ``arms_duration``); ``controller``: as in :func:`simulate_mujoco`;
    ``sweep_cases`` (default 24, or 2 for a bench shorter than 10 s) cases of ``sweep_duration``
    (default ``min(10, duration)``) s for the sweep
    rows (0: none). ``log(str)`` gets a line per repetition.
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
    if sweep_cases is None:
        sweep_cases = 24 if duration >= 10 else 2  # a short bench is a quick check
    if sweep_cases < 0:
        raise ValueError(f"sweep_cases must be >= 0, got {sweep_cases}")
    known = [s.name for s in SECTIONS]
    if only is not None and (unknown := [n for n in only if n not in known]):
        raise ValueError(f"--only: unknown section {unknown[0]!r}; expected some of {', '.join(known)}")
    st = BenchSettings(
        duration, repeat, tuple(arms), arms_duration, tuple(realistic), controller, sweep_cases, sweep_duration
    )
    log = log or (lambda s: None)
    out: dict = {"machine": machine_info(load_average_before=list(os.getloadavg())), "settings": asdict(st)}
    verdicts: dict = {}
    for section in SECTIONS:
        if (only is not None and section.name not in only) or not section.enabled(st):
            continue
        res = out[section.name] = section.run(st, log)
        for t in section.targets:
            if t.present(res):
                verdicts[t.name] = _judge(t.name, t.value(res), t.duration(st))
    out["machine"]["load_average_after"] = list(os.getloadavg())
    out["targets"] = verdicts
    return out


def _judge(name: str, ratio: float | None, duration: float) -> dict:
    """A target's verdict: ``met`` is None when the figure is missing or the run too short to judge."""
    t = _target(name)
    out: dict = {"ratio": ratio, "max_ratio": t.limit, "met": None, "min_duration_s": t.min_duration_s}
    if t.at_least:
        out["at_least"] = True
    if ratio is None:
        out["not_judged"] = "no ratio (the row did not run)"
    elif duration < t.min_duration_s:
        out["not_judged"] = f"the target is for runs of at least {t.min_duration_s:g} s; this one is {duration:g} s"
    else:
        out["met"] = bool(ratio >= t.limit if t.at_least else ratio <= t.limit)
    return out


def __getattr__(name: str) -> dict:
    """``TARGETS`` (limit by target name) and ``TARGET_MIN_DURATION_S``, from the registry as it is now."""
    if name == "TARGETS":
        return targets()
    if name == "TARGET_MIN_DURATION_S":
        return {t.name: t.min_duration_s for s in SECTIONS for t in s.targets}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def format_table(res: dict) -> str:
    """The results as a plain-text table: each section that ran, then every target's verdict."""
    given: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in res["settings"].items()}
    st = BenchSettings(**given)
    lines = []
    for section in SECTIONS:
        if section.name in res:
            lines += section.format(res[section.name], st)
    lines.append("Targets (ratio to raw physics, or as named):")
    for k, t in res["targets"].items():
        verdict = f"not judged: {t['not_judged']}" if t["met"] is None else ("met" if t["met"] else "NOT met")
        ratio = "n/a" if t["ratio"] is None else f"{t['ratio']:.3f}"
        lines.append(f"  {k:<32}{ratio:>8} {'>=' if t.get('at_least') else '<='} {t['max_ratio']:g}: {verdict}")
    return "\n".join(lines)
