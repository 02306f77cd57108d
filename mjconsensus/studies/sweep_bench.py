"""``mjconsensus sweep --bench``: what a sweep costs beside its simulations.

1. Building the 1000-arm world: :meth:`ArmsWorld.create` (MjSpec) against PyMJCF
   (:func:`build_world` and ``mjcf.Physics``), each compiled once.
2. Throughput: ``cases`` cases of ``duration`` s of Example 1 on MuJoCo (the grid is the
   dwell time, 0.05 s, 0.06 s, ...: the same cost each), on a LocalCluster of 1 and then of 2
   single-threaded workers. Each cluster first runs a warm-up sweep of two cases per worker
   (imports, the compiled controller, the world), then the timed one; cases/s is cases over
   the timed sweep's whole wall time (connecting, submitting, gathering, writing the table).
3. Per-case overhead, as a fraction of the time. The target (issue 23: "everything but
   stepping, at most 3 % of the case's wall time"; 5 % in issue 11) is ``non_stepping_fraction``,
   ``1 - sum(step_time_s) / sum(wall_time_s)`` with one worker: all a case costs on its worker
   beyond MuJoCo's stepping loop (building the scenario, assembling the trajectory from what
   the loop recorded, the summary). Also shown: the same end to end,
   ``1 - sum(step_time_s) / (workers x wall time of the sweep)`` (Dask's scheduling and
   transfers, writing the table, starting the client too); what the sweep adds to the engine's
   whole run end to end, ``1 - sum(sim_time_s) / (workers x wall time)``, where ``sim_time_s``
   is ``simulate_mujoco`` on the worker's warm world (stepping and the trajectory); and that on
   the worker alone (``1 - sum(sim_time_s) / sum(wall_time_s)``).

The 2-worker efficiency is cases/s with 2 workers over twice that with 1 (target 0.9, the
speedup's 1.8 halved). ``mjconsensus bench`` shows 2. and 3. (:func:`sweep_rows`) beside its
other rows, with 24 cases.

The machine's load average is recorded before and after: on a shared machine the other
processes take cores from the 2-worker run first.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["run_sweep_bench", "format_report", "sweep_rows", "format_throughput", "machine_info", "TARGETS"]

TARGETS = {"speedup_2_vs_1": 1.8, "efficiency_2": 0.9, "non_stepping_fraction": 0.03, "build_1000_s": 2.0}
AT_LEAST = ("speedup_2_vs_1", "efficiency_2")


def _sweep_text(cases: int, duration: float, first_dwell: float = 0.05) -> str:
    dwells = ", ".join(f"{first_dwell + 0.01 * k:.2f}" for k in range(cases))
    return f'base = "example1"\n[set]\nduration = {duration!r}\n[grid]\n"schedule.dwell" = [{dwells}]\n'


def _build_times(log: Callable[[str], None]) -> dict:
    from mjconsensus.simulation.arms_world import ArmsWorld, pymjcf_model
    from mjconsensus.theory.robot import RobotParams

    p = RobotParams()
    t0 = time.perf_counter()
    ArmsWorld.create(p, 1000)
    fast = time.perf_counter() - t0
    log(f"1000-arm world, MjSpec: {fast:.2f} s")
    t0 = time.perf_counter()
    pymjcf_model(p, 1000)
    slow = time.perf_counter() - t0
    log(f"1000-arm world, PyMJCF: {slow:.2f} s")
    return {"mjspec_s": fast, "pymjcf_s": slow}


def _throughput(workers: int, cases: int, duration: float, folder: Path, log: Callable[[str], None]) -> dict:
    from mjconsensus.studies.sweep import load_sweep
    from mjconsensus.studies.sweep_run import dask_client, run_sweep

    warm, timed = folder / f"warm{workers}.toml", folder / f"timed{workers}.toml"
    warm.write_text(_sweep_text(2 * workers, duration, first_dwell=0.5))
    timed.write_text(_sweep_text(cases, duration))
    with dask_client(scheduler=None, workers=workers) as client:
        address = client.scheduler.address
        run_sweep(load_sweep(warm), folder / f"warm{workers}.parquet", scheduler=address, progress=False)
        outcome = run_sweep(load_sweep(timed), folder / f"timed{workers}.parquet", scheduler=address, progress=False)
    if outcome.stopped_by is not None:  # a stop signal: the bench stops, it does not time part of a sweep
        from mjconsensus._util.signals import StopNow

        raise StopNow(outcome.stopped_by)
    rows = outcome.rows
    if any(r["status"] != "completed" for r in rows):
        raise RuntimeError(f"a benchmark case did not complete: {[r['message'] for r in rows if r['message']]}")
    step = sum(r["step_time_s"] for r in rows)
    sim = sum(r["sim_time_s"] for r in rows)
    wall = sum(r["wall_time_s"] for r in rows)
    res = {
        "workers": workers,
        "cases": len(rows),
        "elapsed_s": outcome.elapsed_s,
        "cases_per_s": len(rows) / outcome.elapsed_s,
        "mean_case_wall_s": wall / len(rows),
        "mean_case_sim_s": sim / len(rows),
        "mean_case_stepping_s": step / len(rows),
        "overhead_fraction": 1 - sim / (workers * outcome.elapsed_s),
        "worker_overhead_fraction": 1 - sim / wall,
        "non_stepping_fraction": 1 - step / wall,
        "non_stepping_end_to_end_fraction": 1 - step / (workers * outcome.elapsed_s),
    }
    log(
        f"{workers} worker(s): {res['cases_per_s']:.2f} cases/s, case {res['mean_case_wall_s'] * 1e3:.0f} ms "
        f"(simulation {res['mean_case_sim_s'] * 1e3:.0f} ms, stepping {res['mean_case_stepping_s'] * 1e3:.0f} ms)"
    )
    return res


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


def sweep_rows(*, cases: int, duration: float, log: Callable[[str], None] | None = None) -> dict:
    """The throughput measurement (module docstring, 2. and 3.) on 1 and then 2 workers: the rows
    ``mjconsensus bench`` shows, with where a case's time goes (``parts``, per unit of stepping)."""
    log = log or (lambda s: None)
    with tempfile.TemporaryDirectory(prefix="mjconsensus-sweep-bench-") as tmp:
        one = _throughput(1, cases, duration, Path(tmp), log)
        two = _throughput(2, cases, duration, Path(tmp), log)
    speedup = two["cases_per_s"] / one["cases_per_s"]
    for r in (one, two):  # per unit of the stepping loop (MuJoCo and the controller's callback)
        stepping = r["mean_case_stepping_s"]
        r["parts"] = {
            "physics": 1.0,
            "controller": 0.0,
            "recording": 0.0,
            "start-up": 0.0,
            "other": r["mean_case_wall_s"] / stepping - 1.0,
        }
    return {
        "cases": cases,
        "duration_s": duration,
        "throughput": [one, two],
        "speedup_2_vs_1": speedup,
        "efficiency_2": speedup / 2,
        "non_stepping_fraction": one["non_stepping_fraction"],
    }


def run_sweep_bench(*, cases: int = 48, duration: float = 10.0, log: Callable[[str], None] | None = None) -> dict:
    """Run the three measurements (module docstring) and return them with the machine's description."""
    log = log or (lambda s: None)
    load_before = os.getloadavg()
    build = _build_times(log)
    rows = sweep_rows(cases=cases, duration=duration, log=log)
    one = rows["throughput"][0]
    values = {
        "speedup_2_vs_1": rows["speedup_2_vs_1"],
        "efficiency_2": rows["efficiency_2"],
        "non_stepping_fraction": one["non_stepping_fraction"],
        "build_1000_s": build["mjspec_s"],
    }
    return {
        "machine": machine_info(load_average_before=list(load_before), load_average_after=list(os.getloadavg())),
        "settings": {"cases": cases, "duration_s": duration, "scenario": "example1", "engine": "mujoco"},
        "build_1000_arms": build,
        "throughput": rows["throughput"],
        "speedup_2_vs_1": rows["speedup_2_vs_1"],
        "efficiency_2": rows["efficiency_2"],
        "targets": {
            k: {"value": v, "target": TARGETS[k], "met": bool(v >= TARGETS[k] if k in AT_LEAST else v <= TARGETS[k])}
            for k, v in values.items()
        },
    }


def format_throughput(throughput: list[dict]) -> list[str]:
    """The per-worker-count lines of the throughput measurement."""
    lines = [
        f"  {'workers':>8}{'cases/s':>9}{'case ms':>9}{'sim ms':>8}{'step ms':>9}"
        f"{'not stepping, on worker / end to end':>39}{'not simulating, on worker / end to end':>41}",
    ]
    for r in throughput:
        stepping = f"{r['non_stepping_fraction']:.1%} / {r['non_stepping_end_to_end_fraction']:.1%}"
        simulating = f"{r['worker_overhead_fraction']:.1%} / {r['overhead_fraction']:.1%}"
        lines.append(
            f"  {r['workers']:>8}{r['cases_per_s']:>9.2f}{r['mean_case_wall_s'] * 1e3:>9.1f}"
            f"{r['mean_case_sim_s'] * 1e3:>8.1f}{r['mean_case_stepping_s'] * 1e3:>9.1f}{stepping:>39}{simulating:>41}"
        )
    return lines


def format_report(res: dict) -> str:
    """The benchmark as plain text."""
    m, s = res["machine"], res["settings"]
    lines = [
        f"Sweep benchmark: {s['cases']} cases of {s['duration_s']:g} s of Example 1 on MuJoCo; "
        f"{m['cpu_count']} cores, load average {m['load_average_before'][0]:.2f} before, "
        f"{m['load_average_after'][0]:.2f} after",
        *format_throughput(res["throughput"]),
    ]
    b = res["build_1000_arms"]
    lines.append(f"  1000-arm world: {b['mjspec_s']:.2f} s with MjSpec, {b['pymjcf_s']:.2f} s with PyMJCF")
    lines.append("Targets:")
    for k, t in res["targets"].items():
        cmp = ">=" if k in AT_LEAST else "<="
        lines.append(f"  {k:<22}{t['value']:>8.3f} {cmp} {t['target']:g}: {'met' if t['met'] else 'NOT met'}")
    return "\n".join(lines)
