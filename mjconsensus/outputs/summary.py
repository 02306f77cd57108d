"""The run's summary: a typed record that the command prints (:meth:`RunSummary.format_text`) and
writes as JSON (:meth:`RunSummary.to_json`); its fields are in docs/command-line.md."""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any

import numpy as np

from mjconsensus._util.args import expect
from mjconsensus.simulation.runner import RunResult
from mjconsensus.simulation.trajectory import spread, time_to_agreement

__all__ = ["RunSummary", "summary", "json_safe", "AGREEMENT_TOL_RAD"]

AGREEMENT_TOL_RAD = 1e-3  # time_to_agreement: link-angle spread that must hold from then on
ROBOT_STATE_UNITS = ["rad", "rad/s", "rad/s^2", "rad/s^3"]  # x_i = (q, dq, d2q, d3q) of the link angle
SHOWN_AGENTS = 6  # rows of the final-state table in format_text; the JSON has them all
NUMBER_WIDTH = 13  # the longest "%.6g": -1.23457e-100
_TEXT_ONLY = {"json": False}  # a field format_text uses that the JSON does not hold


@dataclass(frozen=True, eq=False)
class RunSummary(Mapping[str, Any]):
    """A run's summary: what ``mjconsensus run`` prints and writes as JSON.

    A field that is None does not apply to the run and is not in the JSON (``time_to_agreement_s``
    excepted: null there when the arms never agreed). It reads like the JSON's dict, too:
    ``s["status"]``, ``"final_q_link" in s``, ``s.get("seed")``, ``dict(s)``.

    ``final_state`` is ``N x m``: rows are agents 1..N, columns ``final_state_columns``
    (``x1..xm``, the paper's state; for robot arms in ``final_state_units``).
    """

    scenario: str
    engine: str
    status: str  # "completed", "diverged" or "interrupted"
    duration: float
    time_reached: float
    dt: float
    steps: int
    wall_time_s: float
    agents_numbering: str
    final_state: list[list[float]]
    final_state_columns: list[str]
    spread: float  # max over components of max_i - min_i of the final state
    final_state_units: list[str] | None = None
    message: str | None = None
    final_estimate: list[list[float]] | None = None
    final_estimate_error: float | None = None
    final_q_link: list[float] | None = None  # rad
    final_q_rotor: list[float] | None = None  # rad
    final_dq_link: list[float] | None = None  # rad/s
    final_dq_rotor: list[float] | None = None  # rad/s
    spread_q_link: float | None = None  # rad
    spread_q_rotor: float | None = None  # rad
    time_to_agreement_s: float | None = None
    time_to_agreement_tol_rad: float | None = None
    peak_torque: float | None = None  # N m
    peak_torque_requested: float | None = None  # N m
    messages_sent: int | None = None
    messages_lost_fraction: float | None = None
    seeds: dict[str, int] | None = None
    seed: int | None = None
    unproven: list[str] | None = None
    mujoco_warnings: dict[str, int] | None = None
    controller: str | None = None
    out_of_memory: str | None = None
    # for format_text only
    beyond_paper: frozenset[str] = field(default=frozenset(), metadata=_TEXT_ONLY)
    measured_component: int | None = field(default=None, metadata=_TEXT_ONLY)  # y = C x picks x_(j+1)
    discrete: bool = field(default=False, metadata=_TEXT_ONLY)

    @cached_property
    def _data(self) -> dict[str, Any]:
        arms = self.final_q_link is not None
        return {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.metadata.get("json", True)
            and (getattr(self, f.name) is not None or (f.name == "time_to_agreement_s" and arms))
        }

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def to_dict(self) -> dict[str, Any]:
        """The JSON's content as plain Python (lists, floats, strings; non-finite numbers as they are)."""
        return dict(self._data)

    def to_json(self, *, indent: int | None = 2) -> str:
        """Strict JSON (a non-finite number is null), as ``--summary`` writes it."""
        return json.dumps(json_safe(self._data), indent=indent, allow_nan=False)

    def format_text(self) -> str:
        """The summary as ``mjconsensus run`` prints it: a few lines, at most SHOWN_AGENTS agents' rows."""
        s = self
        lines = []
        reached = f"{s.steps} steps" if s.discrete else f"{s.time_reached:g} s in {s.steps} steps"
        lines.append(f"{s.scenario} on {s.engine}: {s.status}, {reached}, {s.wall_time_s:.2f} s wall")
        if s.final_q_link is not None:  # x1..x4 of an arm mix rad, rad/s, rad/s^2, rad/s^3: the angles instead
            assert s.final_q_rotor is not None and s.final_dq_link is not None and s.final_dq_rotor is not None
            lines.append(
                f"spread of the link angles (max_i - min_i): {s.spread_q_link:.3e} rad, "
                f"of the rotor angles {s.spread_q_rotor:.3e} rad"
            )
            lines.append("final joint angles and velocities:")
            cols = ["q_link [rad]", "q_rotor [rad]", "dq_link [rad/s]", "dq_rotor [rad/s]"]
            rows = [list(r) for r in zip(s.final_q_link, s.final_q_rotor, s.final_dq_link, s.final_dq_rotor)]
            lines += _table("arm", cols, rows)
            tta = s.time_to_agreement_s
            lines.append(
                f"time to agreement (link spread < {s.time_to_agreement_tol_rad:g} rad): "
                + ("not reached" if tta is None else f"{tta:g} s")
            )
        else:  # one spread per component: they have units of their own
            final = s.final_state
            m = len(final[0])
            spreads = [max(r[j] for r in final) - min(r[j] for r in final) for j in range(m)]
            lines.append(
                "spread of the final states (max_i - min_i): "
                + ", ".join(f"{c} {v:.3e}" for c, v in zip(s.final_state_columns, spreads))
            )
            output = "" if s.measured_component is None else f"; the agents measure x{s.measured_component + 1}"
            lines.append(f"final state (x1..x{m} of each agent{output}):")
            lines += _table("agent", s.final_state_columns, final)
        if s.final_estimate_error is not None:
            lines.append(
                f"largest observer error at the end (max over agents and components of |estimate - x|): "
                f"{s.final_estimate_error:.3e}"
            )
        if s.peak_torque is not None:
            lines.append(f"largest torque applied: {s.peak_torque:.4g} N m")
        if s.messages_lost_fraction is not None:
            lines.append(f"messages lost: {s.messages_lost_fraction:.2%} of {s.messages_sent}")
        if s.mujoco_warnings is not None:
            raised = {k: v for k, v in s.mujoco_warnings.items() if v}
            lines.append("MuJoCo warnings: " + (", ".join(f"{k}={v}" for k, v in raised.items()) if raised else "none"))
        for reason in s.unproven or []:
            if reason in s.beyond_paper:
                lines.append(f"beyond what the paper proves: {reason}")
            else:
                lines.append(f"theorem condition that does not hold (run allowed by --allow-unproven): {reason}")
        return "\n".join(lines)


def _table(label: str, columns: list[str], rows: list[list[float]]) -> list[str]:
    """Rows ``label 1..N`` under labelled columns, at most SHOWN_AGENTS of them; two spaces at
    least between columns, whatever the numbers."""
    width = max(NUMBER_WIDTH, *(len(c) for c in columns)) + 2
    lines = [" " * 10 + "".join(f"{c:>{width}}" for c in columns)]
    for i, row in enumerate(rows[:SHOWN_AGENTS]):
        lines.append(f"{label} {i + 1:<{9 - len(label)}}" + "".join(f"{x:>{width}.6g}" for x in row))
    if len(rows) > SHOWN_AGENTS:
        lines.append(f"... and {len(rows) - SHOWN_AGENTS} more {label}s (every one is in the summary JSON)")
    return lines


def check_result(func: str, result: Any) -> None:
    """``TypeError`` unless ``result`` is a :class:`~mjconsensus.simulation.runner.RunResult`."""
    expect(func, "result", result, RunResult, "the RunResult of mjconsensus.run(...)")


def summary(res: RunResult) -> RunSummary:
    """The run's summary (:class:`RunSummary`), which ``mjconsensus run`` prints and writes as JSON.

    The fields are listed in docs/command-line.md (section "The summary"). Values are plain
    Python (lists, floats, strings); :meth:`RunSummary.to_json` writes them as strict JSON (a
    non-finite number becomes null), as :func:`~mjconsensus.outputs.writers.write_summary` does.
    """
    check_result("summary", res)
    from mjconsensus.scenarios.conditions import check_conditions

    tr, sc = res.trajectory, res.scenario
    mj = tr.mujoco  # what MuJoCo reported; None on the reference engine
    m = tr.states.shape[2]
    robot = tr.joints is not None
    out: dict[str, Any] = {
        "scenario": sc.name,
        "engine": res.engine,
        "status": tr.status,
        "duration": res.duration,
        "time_reached": float(f"{tr.times[-1]:.12g}"),  # k dt, without the float noise of the product
        "dt": res.dt,
        "steps": res.steps,
        "wall_time_s": res.wall_time_s,
        "agents_numbering": "rows are agents 1..N (paper numbering)",
        "final_state": tr.final_state.tolist(),
        "final_state_columns": [f"x{j + 1}" for j in range(m)],
        "spread": tr.spread,
        "final_state_units": ROBOT_STATE_UNITS[:m] if robot else None,
        "message": tr.message or None,
        "discrete": tr.discrete,
        "measured_component": _measured_component(sc),
    }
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
        out["peak_torque"] = float(np.max(np.abs(tr.torques))) if mj is None else float(mj.peak_torque)
        if mj is not None:  # MuJoCo: asked for, before saturation, the stopping step too
            out["peak_torque_requested"] = float(mj.peak_torque_requested)
    if mj is not None and mj.messages_sent:
        out["messages_sent"] = int(mj.messages_sent)
        out["messages_lost_fraction"] = mj.messages_lost / mj.messages_sent
    out["seeds"] = _effect_seeds(sc) or None
    out["seed"] = getattr(sc, "seed", None)  # the seed of a random initial state
    unproven = getattr(sc, "unproven", None)
    if unproven is not None:  # judged on loading or by run(): theorem conditions that fail
        out["unproven"] = list(unproven)
        out["beyond_paper"] = frozenset(f.reason for f in check_conditions(sc) if f.advisory)  # judged once: memo
    out["mujoco_warnings"] = res.mujoco_warnings
    if mj is not None:
        out["controller"] = mj.controller
    if mj is not None and mj.out_of_memory is not None:  # only the first and last samples were kept
        out["out_of_memory"] = mj.out_of_memory
        if "time_to_agreement_s" in out:
            out["time_to_agreement_s"] = None
    return RunSummary(**out)


def _measured_component(sc: object) -> int | None:
    """The state component (0-based) the agents' output ``y = C x`` is, if ``C`` picks one out."""
    C = getattr(sc, "C", None)
    if C is None:
        return None
    picked = np.flatnonzero(np.asarray(C, float).ravel())
    return int(picked[0]) if len(picked) == 1 else None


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
    if isinstance(value, Mapping):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
