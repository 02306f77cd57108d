"""Run a scenario on an engine: the one entry point both engines share."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from mjconsensus.scenarios.conditions import check_conditions
from mjconsensus.scenarios.robot_effects import reference_refusal
from mjconsensus.scenarios.types import (
    ENGINES,
    ChainScenario,
    DiscreteScenario,
    LTIScenario,
    RobotScenario,
    Scenario,
)
from mjconsensus.simulation import reference
from mjconsensus.simulation.limits import check_option_types, check_run, check_run_types
from mjconsensus.simulation.trajectory import Trajectory
from mjconsensus.theory.schedules import STEP_TOL

__all__ = ["RunResult", "run", "judged", "default_engine", "ConditionsNotMet", "ENGINES"]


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


class ConditionsNotMet(ValueError):
    """A scenario built in Python fails a theorem condition and ``allow_unproven`` was not given."""


def judged(scenario: Scenario, *, allow_unproven: bool = False) -> Scenario:
    """``scenario`` with ``unproven`` set from :func:`~mjconsensus.scenarios.conditions.check_conditions`.

    The conditions are judged again on every call, so a scenario changed after loading (with
    ``dataclasses.replace``) is judged as it is now. A failure already listed in the scenario's
    ``unproven`` was accepted when it was loaded with ``allow_unproven``; any other raises
    :class:`ConditionsNotMet` unless ``allow_unproven``, and one the protocol cannot do without
    (``required``) always does.
    """
    accepted = set(scenario.unproven or ())
    failures = check_conditions(scenario)
    for f in failures:
        if f.required or not (allow_unproven or f.advisory or f.reason in accepted):
            hint = "" if f.required else "; pass allow_unproven=True to run it anyway"
            raise ConditionsNotMet(f"scenario {scenario.name!r}: {f.field}: {f.reason}{hint}")
    return replace(scenario, unproven=tuple(f.reason for f in failures))


def default_engine(scenario: Scenario) -> str:
    """The scenario's own ``engine`` if set, else mujoco for robot arms and reference otherwise."""
    if scenario.engine:
        return scenario.engine
    return "mujoco" if isinstance(scenario, RobotScenario) else "reference"


# simulate_mujoco's keywords that run() passes on (tests/test_public_api.py checks them against it)
MUJOCO_OPTIONS = ("controller", "world", "integrator", "on_chunk")
RUN_KEYWORDS = ("engine", "duration", "dt", "allow_unproven", "progress")


def _check_run_arguments(scenario: object, engine_options: dict[str, Any]) -> None:
    """``TypeError`` for a ``scenario`` that is none of what :func:`run` takes, or an unknown keyword."""
    if not isinstance(scenario, (str, Path, RobotScenario, ChainScenario, LTIScenario, DiscreteScenario)):
        raise TypeError(
            f"run(): scenario must be a scenario object (mc.load, mc.example1, ...), a shipped name or the path "
            f"of a scenario file; got {type(scenario).__name__}"
        )
    check_option_types(engine_options)
    unknown = [k for k in engine_options if k not in MUJOCO_OPTIONS]
    if unknown:
        raise TypeError(
            f"run() got an unexpected keyword argument {unknown[0]!r}; its keywords are "
            f"{', '.join(RUN_KEYWORDS)} and, for the mujoco engine, {', '.join(MUJOCO_OPTIONS)}"
        )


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
    them given to the reference engine a ``ValueError``. The field behind each entry of the
    result's ``scenario.unproven`` is in :func:`~mjconsensus.scenarios.conditions.check_conditions`.
    """
    _check_run_arguments(scenario, engine_options)
    check_run_types(engine=engine, duration=duration, dt=dt, allow_unproven=allow_unproven, progress=progress)
    if isinstance(scenario, (str, Path)):
        from mjconsensus.scenarios.loader import load

        scenario = load(scenario, allow_unproven=allow_unproven, duration=duration, dt=dt)
        duration = dt = None
    else:
        scenario = judged(scenario, allow_unproven=allow_unproven)
    engine = default_engine(scenario) if engine is None else engine
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    duration = scenario.duration if duration is None else duration
    if isinstance(scenario, DiscreteScenario):
        if dt not in (None, 1):
            raise ValueError("a discrete-time scenario has dt = 1 step; --dt does not apply")
        dt = 1
    else:
        dt = scenario.dt if dt is None else dt
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive, got {dt}")
    if duration < dt * (1 - STEP_TOL):
        raise ValueError(f"duration {duration:g} is shorter than one step of dt = {dt:g}; expected at least one step")
    check_run(scenario, engine, duration=duration, dt=dt)  # steps and memory, as the command line checks them
    t0 = time.perf_counter()
    warnings = None
    if engine == "mujoco":
        if not isinstance(scenario, RobotScenario):
            raise ValueError(
                f"the mujoco engine simulates robot arms only; scenario {scenario.name!r} is {scenario.kind}"
            )
        from mjconsensus.simulation.mujoco_engine import simulate_mujoco

        traj, warnings = simulate_mujoco(scenario, duration=duration, dt=dt, progress=progress, **engine_options)
    else:
        if isinstance(scenario, RobotScenario):
            refusal = reference_refusal(scenario)  # the reference models the ideal arms (and observers) only
            if refusal is not None:
                raise ValueError(f"scenario {scenario.name!r}: {refusal}")
        if engine_options:
            raise ValueError(
                f"{', '.join(f'{k}=' for k in engine_options)} applies to the mujoco engine only; "
                f"this run is on the reference engine"
            )
        traj = reference.simulate(scenario, duration=duration, dt=dt)
    wall = time.perf_counter() - t0
    steps = traj.extra.get("steps", len(traj.times) - 1)  # "steps": kept when only the endpoints are (out of memory)
    return RunResult(scenario, traj, engine, float(duration), float(dt), steps, wall, warnings)
