"""Run a scenario on an engine: the one entry point both engines share."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mjconsensus.scenarios.types import ENGINES, RobotScenario, Scenario
from mjconsensus.simulation import reference
from mjconsensus.simulation.limits import check_run_types
from mjconsensus.simulation.request import (
    MUJOCO_OPTIONS,
    RUN_KEYWORDS,
    ConditionsNotMet,
    RunRequest,
    default_engine,
    judged,
    make_request,
)
from mjconsensus.simulation.trajectory import Trajectory

__all__ = [
    "RunResult",
    "run",
    "run_request",
    "judged",
    "default_engine",
    "ConditionsNotMet",
    "ENGINES",
    "MUJOCO_OPTIONS",
    "RUN_KEYWORDS",
]


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run: what was simulated, on which engine, and its trajectory.

    Attributes:
      scenario: the scenario that ran (with ``unproven`` judged).
      trajectory: the samples (:class:`~mjconsensus.simulation.trajectory.Trajectory`).
      engine: ``"reference"`` or ``"mujoco"``.
      duration, dt: the simulated span and the sample time [s] (steps in discrete time).
      steps: steps actually taken (fewer than ``duration / dt`` if the run stopped early).
      wall_time_s: wall-clock seconds of the simulation.
      mujoco_warnings: MuJoCo's warning counts by name (MuJoCo runs only).
    """

    scenario: Scenario
    trajectory: Trajectory
    engine: str
    duration: float
    dt: float
    steps: int
    wall_time_s: float
    mujoco_warnings: dict[str, int] | None = None


def run(
    scenario: Scenario | str | Path,
    *,
    engine: str | None = None,
    duration: float | None = None,
    dt: float | None = None,
    allow_unproven: bool = False,
    progress: Callable[[int, int], None] | None = None,
    **engine_options: Any,
) -> RunResult:
    """Simulate ``scenario`` on ``engine`` ("reference" or "mujoco"; default: the scenario's own
    ``engine``, else MuJoCo for robot arms and the reference otherwise).

    ``scenario``: a scenario object, a shipped name or the path of a scenario file (loaded with
    ``duration`` and ``dt`` as overrides, so they are validated like the file's own values).
    The theorem conditions are judged here as the loader judges a file's (:func:`judged`): one
    that fails raises :class:`ConditionsNotMet` unless ``allow_unproven`` (or the scenario was
    loaded with it and lists that failure already), and the result's scenario lists them in
    ``unproven``.
    ``progress(done_steps, total_steps)`` is called now and then by the MuJoCo engine (the
    reference takes well under a second and does not report). ``engine_options`` go to the
    MuJoCo engine (``controller="auto" | "native" | "python"``, ``world=``, ``integrator=``,
    ``on_chunk=``); any other keyword is a ``TypeError`` that lists the valid ones, and one of
    them given to the reference engine a ``ValueError``; so is a run whose arrays would not fit in
    this machine's memory. Every rule is checked before the run starts, in
    :func:`~mjconsensus.simulation.request.make_request` (the command line checks its runs there
    too). The field behind each entry of the
    result's ``scenario.unproven`` is in :func:`~mjconsensus.scenarios.conditions.check_conditions`.
    """
    check_run_types(engine=engine, duration=duration, dt=dt, allow_unproven=allow_unproven, progress=progress)
    request = make_request(
        scenario, engine=engine, duration=duration, dt=dt, allow_unproven=allow_unproven, **engine_options
    )
    return run_request(request, progress=progress)


def run_request(request: RunRequest, *, progress: Callable[[int, int], None] | None = None) -> RunResult:
    """Simulate a checked request (:func:`~mjconsensus.simulation.request.make_request`)."""
    t0 = time.perf_counter()
    warnings = None
    scenario, duration, dt = request.scenario, request.duration, request.dt
    if request.engine == "mujoco":
        from mjconsensus.simulation.mujoco_engine import simulate_mujoco

        assert isinstance(scenario, RobotScenario)  # make_request: the mujoco engine simulates arms only
        traj, warnings = simulate_mujoco(scenario, duration=duration, dt=dt, progress=progress, **request.options)
    else:
        traj = reference.simulate(scenario, duration=duration, dt=dt)
    wall = time.perf_counter() - t0
    steps = len(traj.times) - 1 if traj.mujoco is None else traj.mujoco.steps  # the endpoints only if out of memory
    return RunResult(scenario, traj, request.engine, float(duration), float(dt), steps, wall, warnings)
