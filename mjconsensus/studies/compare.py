"""MuJoCo against the exact reference: how far each integrator and time step is from the true motion.

For a robot scenario (a function of the scenario, so any :class:`~mjconsensus.scenarios.types.RobotScenario`
works), every integrator MuJoCo offers is run at every time step asked for, with the same
controller as ``mjconsensus run``, and compared with the exact reference at the same sample
times: the difference of each arm's link angle ``|q_i,1^MuJoCo(t) - q_i,1^ref(t)|`` [rad].
For the ideal arms the reference is exact up to rounding (the feedback-linearised arms are a
linear system solved with the matrix exponential); for arms with observers it integrates the
arms and observers with DOP853 at a relative and absolute tolerance of 1e-12. Either way its
error is far below MuJoCo's, so the difference is MuJoCo's integration error. The reference
depends on dt only (not on MuJoCo's integrator), so it is computed once per dt. Scenarios with
the other effects of docs/robots.md (noise, sampling, network, unmodelled physics) have no
reference and are refused (:func:`reference_problem`).

The observed order of an integrator is the least-squares slope of ``log(max difference)``
against ``log(dt)``: about 4 for RK4, 1 for Euler and the implicit integrators.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mjconsensus.scenarios.robot_effects import active_effects
from mjconsensus.scenarios.types import INTEGRATORS, RobotScenario
from mjconsensus.theory.schedules import n_steps

__all__ = [
    "EngineDifference",
    "Comparison",
    "compare_engines",
    "format_comparison",
    "reference_problem",
    "DEFAULT_DTS",
]

DEFAULT_DTS = (0.004, 0.002, 0.001)


@dataclass(frozen=True, eq=False)
class EngineDifference:
    """One MuJoCo run against the reference.

    Attributes:
      integrator, dt: MuJoCo's integrator and time step [s].
      times: ``(T,)`` sample times [s].
      diff: ``(T, N)`` ``|q_i,1^MuJoCo - q_i,1^ref|`` at each sample, per arm [rad].
      status: the MuJoCo run's status (``"completed"`` unless it diverged or was interrupted).
      wall_s: wall-clock seconds of the MuJoCo run.
    """

    integrator: str
    dt: float
    times: np.ndarray
    diff: np.ndarray
    status: str
    wall_s: float

    @property
    def max_diff(self) -> float:
        return float(np.max(self.diff)) if self.diff.size else float("nan")


@dataclass(frozen=True, eq=False)
class Comparison:
    """Every case of :func:`compare_engines`, and the observed order of each integrator."""

    scenario: str
    duration: float
    cases: tuple[EngineDifference, ...]

    def orders(self) -> dict[str, float]:
        """The least-squares slope of log(max difference) against log(dt), per integrator with 2 or more dt."""
        out = {}
        for integrator in dict.fromkeys(c.integrator for c in self.cases):
            cs = [c for c in self.cases if c.integrator == integrator and c.status == "completed" and c.max_diff > 0]
            if len({c.dt for c in cs}) >= 2:
                slope = np.polyfit(np.log([c.dt for c in cs]), np.log([c.max_diff for c in cs]), 1)[0]
                out[integrator] = float(slope)
        return out


def reference_problem(scenario: RobotScenario) -> str | None:
    """Why there is no exact reference to compare MuJoCo with for ``scenario`` (one line), or None.

    A user controller (``controller.python``) is compared with the reference of the paper's
    protocol: how far it is from the motion the paper's protocol makes."""
    effects = [e for e in active_effects(scenario) if e[0] != "controller.python"]
    if not effects:
        return None
    return (
        f"the reference engine cannot simulate {effects[0][1]} (it models the ideal arms, with observers "
        "at most), so there is no exact motion to compare MuJoCo with"
    )


def compare_engines(
    scenario: RobotScenario,
    *,
    integrators: tuple[str, ...] = INTEGRATORS,
    dts: tuple[float, ...] = DEFAULT_DTS,
    duration: float | None = None,
    controller: str = "auto",
    log: Callable[[str], None] | None = None,
) -> Comparison:
    """Run ``scenario`` in MuJoCo with each integrator and dt and compare it with the exact reference.

    ``duration`` [s] overrides the scenario's; ``controller`` as in ``simulate_mujoco``;
    ``log(str)`` gets a line per case. ``ValueError`` for a scenario without a reference
    (:func:`reference_problem`) or a dt the scenario cannot take.
    """
    from mjconsensus.simulation import reference
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    if not isinstance(scenario, RobotScenario):
        raise ValueError(f"MuJoCo simulates robot arms only; scenario {scenario.name!r} is {scenario.kind}")
    unknown = [i for i in integrators if i not in INTEGRATORS]
    if unknown or not integrators:
        raise ValueError(
            f"integrators must be some of {', '.join(INTEGRATORS)}, got {', '.join(integrators) or 'none'}"
        )
    if not dts or not all(np.isfinite(dt) and dt > 0 for dt in dts):
        raise ValueError(f"time steps must be positive, got {dts}")
    problem = reference_problem(scenario)
    if problem is not None:
        raise ValueError(f"scenario {scenario.name!r}: {problem}")
    duration = float(scenario.duration if duration is None else duration)
    per_dt = {dt: replace(scenario, dt=dt, duration=duration) for dt in dict.fromkeys(dts)}
    for dt in per_dt:  # every dt before the first run, not after the runs that fit
        n_steps(duration, dt)
    log = log or (lambda s: None)
    references: dict[float, Any] = {}
    cases = []
    for integrator in integrators:
        for dt in dts:
            sc = replace(per_dt[dt], integrator=integrator)
            t0 = time.perf_counter()
            tr, _ = simulate_mujoco(sc, controller=controller)
            wall = time.perf_counter() - t0
            if dt not in references:  # the same for every integrator: once per dt
                # the paper's protocol (a user controller's scenario without it)
                references[dt] = reference.simulate(
                    replace(sc, controller=replace(sc.controller, python="", params={}))
                )
            ref = references[dt]
            assert tr.joints is not None and ref.joints is not None  # robot arms have joints
            n = min(len(tr.times), len(ref.times))
            diff = np.abs(tr.joints[:n, :, 0] - ref.joints[:n, :, 0])
            case = EngineDifference(integrator, float(dt), tr.times[:n], diff, tr.status, wall)
            cases.append(case)
            log(f"{integrator} dt = {dt:g} s: max |q_link diff| {case.max_diff:.3e} rad ({tr.status}, {wall:.2f} s)")
    return Comparison(scenario.name, duration, tuple(cases))


def format_comparison(c: Comparison) -> str:
    """A plain-text table: the largest difference per case, then the observed orders."""
    lines = [
        f"{c.scenario}: MuJoCo against the exact reference over {c.duration:g} s "
        "(largest |q_i,1 MuJoCo - q_i,1 reference| over the arms and the samples)",
        f"  {'integrator':<14}{'dt [s]':>10}{'max diff [rad]':>17}{'wall [s]':>10}  status",
    ]
    for case in c.cases:
        lines.append(f"  {case.integrator:<14}{case.dt:>10g}{case.max_diff:>17.3e}{case.wall_s:>10.2f}  {case.status}")
    orders = c.orders()
    if orders:
        lines.append("Observed order (slope of log max diff against log dt):")
        lines.extend(f"  {k:<14}{v:>6.2f}" for k, v in orders.items())
    return "\n".join(lines)
