"""Run a scenario on an engine and summarise the result (what the command prints and writes)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import reference
from .scenarios import ENGINES, DiscreteScenario, RobotScenario
from .trajectory import Trajectory, spread, time_to_agreement

__all__ = ["RunResult", "run", "summary", "ENGINES", "AGREEMENT_TOL_RAD"]

AGREEMENT_TOL_RAD = 1e-3  # time_to_agreement: link-angle spread that must hold from then on


@dataclass(frozen=True, eq=False)
class RunResult:
    scenario: object
    trajectory: Trajectory
    engine: str
    duration: float
    dt: float
    steps: int
    wall_time_s: float
    mujoco_warnings: dict[str, int] | None = None


def default_engine(scenario) -> str:
    """The scenario's own ``engine`` if set, else mujoco for robot arms and reference otherwise."""
    if getattr(scenario, "engine", None):
        return scenario.engine
    return "mujoco" if isinstance(scenario, RobotScenario) else "reference"


def run(scenario, *, engine: str | None = None, duration: float | None = None, dt: float | None = None,
        progress=None, **engine_options) -> RunResult:
    """Simulate ``scenario`` on ``engine`` ("reference" or "mujoco"; MuJoCo is Example 1's default).

    ``progress(done_steps, total_steps)`` is called now and then by the MuJoCo engine (the
    reference takes well under a second and does not report).
    """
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
    t0 = time.perf_counter()
    warnings = None
    if engine == "mujoco":
        if not isinstance(scenario, RobotScenario):
            raise ValueError(f"the mujoco engine simulates robot arms only; scenario {scenario.name!r} is {scenario.kind}")
        from .mujoco_engine import simulate_mujoco

        traj, warnings = simulate_mujoco(scenario, duration=duration, dt=dt, progress=progress, **engine_options)
    else:
        traj = reference.simulate(scenario, duration=duration, dt=dt)
    wall = time.perf_counter() - t0
    steps = len(traj.times) - 1
    return RunResult(scenario, traj, engine, float(duration), float(dt), steps, wall, warnings)


def summary(res: RunResult) -> dict:
    """The JSON summary: see the README for the fields."""
    tr = res.trajectory
    out = {
        "scenario": res.scenario.name,
        "engine": res.engine,
        "status": tr.status,
        "duration": res.duration,
        "time_reached": float(tr.times[-1]),
        "dt": res.dt,
        "steps": res.steps,
        "wall_time_s": res.wall_time_s,
        "agents_numbering": "rows are agents 1..N (paper numbering)",
        "final_state": tr.final_state.tolist(),
        "spread": tr.spread,
    }
    if tr.message:
        out["message"] = tr.message
    if tr.estimates is not None:
        out["final_estimate"] = tr.estimates[-1].tolist()
        out["final_estimate_error"] = float(np.max(np.abs(tr.estimates[-1] - tr.final_state)))
    if tr.joints is not None:
        q_link, q_rotor = tr.joints[-1, :, 0], tr.joints[-1, :, 2]
        out["final_q_link"] = q_link.tolist()
        out["final_q_rotor"] = q_rotor.tolist()
        out["final_dq_link"] = tr.joints[-1, :, 1].tolist()
        out["final_dq_rotor"] = tr.joints[-1, :, 3].tolist()
        out["spread_q_link"] = spread(q_link)
        out["spread_q_rotor"] = spread(q_rotor)
        out["time_to_agreement_s"] = time_to_agreement(tr.times, tr.joints[:, :, 0], AGREEMENT_TOL_RAD)
        out["time_to_agreement_tol_rad"] = AGREEMENT_TOL_RAD
    if getattr(res.scenario, "seed", None) is not None:  # the seed of a random initial state
        out["seed"] = res.scenario.seed
    if getattr(res.scenario, "unproven", None) is not None:  # checked on loading: theorem conditions that fail
        out["unproven"] = list(res.scenario.unproven)
    if res.mujoco_warnings is not None:
        out["mujoco_warnings"] = res.mujoco_warnings
    if "controller" in tr.extra:
        out["controller"] = tr.extra["controller"]
    return out


def json_safe(value):
    """``value`` with every non-finite float as None: JSON has no NaN or infinity."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
