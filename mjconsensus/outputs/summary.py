"""The run's summary: the dict the command prints and writes as JSON (docs/command-line.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from mjconsensus.simulation.runner import RunResult
from mjconsensus.simulation.trajectory import spread, time_to_agreement

__all__ = ["summary", "json_safe", "AGREEMENT_TOL_RAD"]

AGREEMENT_TOL_RAD = 1e-3  # time_to_agreement: link-angle spread that must hold from then on


def summary(res: RunResult) -> dict:
    """The run's summary, the dict ``mjconsensus run`` prints and writes as JSON.

    The fields are listed in docs/command-line.md (section "The summary"). Values are plain
    Python (lists, floats, strings); pass the dict through :func:`json_safe` before writing it as
    strict JSON (a non-finite number becomes null), as :func:`~mjconsensus.outputs.writers.write_summary` does.
    """
    tr = res.trajectory
    out = {
        "scenario": res.scenario.name,
        "engine": res.engine,
        "status": tr.status,
        "duration": res.duration,
        "time_reached": float(f"{tr.times[-1]:.12g}"),  # k dt, without the float noise of the product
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
    if tr.torques is not None:  # MuJoCo: over every integrator stage; the reference: at the samples
        peak = tr.extra.get("peak_torque")
        out["peak_torque"] = float(np.max(np.abs(tr.torques))) if peak is None else float(peak)
        if "peak_torque_requested" in tr.extra:  # MuJoCo: asked for, before saturation, the stopping step too
            out["peak_torque_requested"] = float(tr.extra["peak_torque_requested"])
    if tr.extra.get("messages_sent"):
        out["messages_sent"] = tr.extra["messages_sent"]
        out["messages_lost_fraction"] = tr.extra["messages_lost"] / tr.extra["messages_sent"]
    seeds = _effect_seeds(res.scenario)
    if seeds:
        out["seeds"] = seeds
    if getattr(res.scenario, "seed", None) is not None:  # the seed of a random initial state
        out["seed"] = res.scenario.seed
    unproven = getattr(res.scenario, "unproven", None)
    if unproven is not None:  # judged on loading or by run(): theorem conditions that fail
        out["unproven"] = list(unproven)
    if res.mujoco_warnings is not None:
        out["mujoco_warnings"] = res.mujoco_warnings
    if "controller" in tr.extra:
        out["controller"] = tr.extra["controller"]
    if "out_of_memory" in tr.extra:  # only the first and last samples were kept: nothing over time is known
        out["out_of_memory"] = tr.extra["out_of_memory"]
        if "time_to_agreement_s" in out:
            out["time_to_agreement_s"] = None
    return out


def _effect_seeds(scenario: object) -> dict[str, int]:
    """The seeds of a robot scenario's random draws that were used: noise, message loss, mismatch."""
    used = {
        "sensing": ("sensing", "noise_std"),
        "network": ("network", "loss"),
        "plant": ("plant", "mismatch"),
    }
    out = {}
    for name, (section, amount) in used.items():
        part = getattr(scenario, section, None)
        if part is not None and getattr(part, amount):
            out[name] = part.seed
    return out


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float as None: JSON has no NaN or infinity."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
