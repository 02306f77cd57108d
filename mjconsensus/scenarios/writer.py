"""Write a scenario back as a scenario file (what ``mjconsensus show`` prints)."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np

from mjconsensus.scenarios.arm_models import MODEL_FIELDS
from mjconsensus.scenarios.conditions import ConditionFailure, check_conditions, theorem_for
from mjconsensus.scenarios.fields import ROBOT_PARAMS
from mjconsensus.scenarios.sections import EFFECT_SECTIONS
from mjconsensus.scenarios.types import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario, Scenario
from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule

__all__ = ["dumps"]


def _f(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return "[" + ", ".join(_f(x) for x in np.ravel(v)) + "]"


def _mat(M) -> str:
    return "[\n" + "".join(f"  {_vec(r)},\n" for r in np.atleast_2d(M)) + "]"


_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _str(s: str) -> str:
    """A TOML basic string in ASCII: the quote, the backslash and the control characters
    escaped as TOML requires, every other character outside printable ASCII as ``\\uXXXX`` or
    ``\\UXXXXXXXX`` (valid TOML, unlike JSON's surrogate pairs), so ``show`` prints on any
    terminal encoding and the file reads back to the same string."""

    def esc(c: str) -> str:
        if c in _TOML_ESCAPES:
            return _TOML_ESCAPES[c]
        if 0x20 <= ord(c) < 0x7F:
            return c
        return f"\\u{ord(c):04x}" if ord(c) <= 0xFFFF else f"\\U{ord(c):08x}"

    return '"' + "".join(map(esc, s)) + '"'


def _value(v) -> str:
    if isinstance(v, str):
        return _str(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):  # [controller] params: an inline table
        return "{" + ", ".join(f"{_str(k)} = {_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return _f(v)


def _effect_sections(sc: RobotScenario) -> list[str]:
    """The ``[sensing]``, ``[controller]``, ``[network]``, ``[plant]`` fields that differ from the ideal run's."""
    lines = []
    for section, cls in EFFECT_SECTIONS.items():
        value, default = getattr(sc, section), cls()
        changed = [f.name for f in fields(cls) if getattr(value, f.name) != getattr(default, f.name)]
        if changed:
            lines += ["", f"[{section}]"] + [f"{name} = {_value(getattr(value, name))}" for name in changed]
    return lines


def _model_lines(sc: RobotScenario) -> list[str]:
    """``model = ...`` (absolute paths) and, as comments, where each parameter was read from the
    compiled model; the parameters themselves follow as commented lines (the file gives them)."""
    assert sc.models is not None
    paths = [a.path for a in sc.models]
    lines = [f"model = {_str(paths[0]) if len(set(paths)) == 1 else '[' + ', '.join(map(_str, paths)) + ']'}"]
    lines.append("# read from the compiled model (docs/mujoco.md), not given in this file:")
    for a in dict.fromkeys(sc.models):
        for key, source in zip(MODEL_FIELDS, a.sources):
            lines.append(f"#   {Path(a.path).name}: {key} = {_f(getattr(a.params, key))}  <- {source}")
        if a.gear != 1:
            lines.append(f"#   {Path(a.path).name}: motor gear {_f(a.gear)} (torques are the rotor joint's)")
    return lines


def dumps(sc: Scenario, *, failures: list[ConditionFailure] | None = None) -> str:
    """The scenario as a TOML scenario file, fully resolved (random draws written out).

    ``loads(dumps(sc))`` rebuilds an equal scenario. ``failures``: ``check_conditions(sc)``, if
    already judged.
    """
    discrete = isinstance(sc, DiscreteScenario)
    unit = "steps" if discrete else "s"
    lines = ["# mjconsensus scenario (resolved; format: docs/scenario-files.md)"]
    failures = check_conditions(sc) if failures is None else failures
    lines += [f"# UNPROVEN (loads only with --allow-unproven): {f.reason}" for f in failures if not f.advisory]
    if not any(not f.advisory for f in failures):
        lines.append(f"# the conditions of {theorem_for(sc)} hold")
    lines += [f"# BEYOND THE PAPER (runs, not proven): {f.reason}" for f in failures if f.advisory]
    lines += [f"name = {_str(sc.name)}"]
    if sc.description:
        lines.append(f"description = {_str(sc.description)}")
    lines.append(f"duration = {int(sc.duration) if discrete else _f(sc.duration)}  # {unit}")
    if not discrete:
        lines.append(f"dt = {_f(sc.dt)}  # s")
    if sc.engine is not None:
        lines.append(f"engine = {_str(sc.engine)}")
    if isinstance(sc, RobotScenario):
        lines.append(f"integrator = {_str(sc.integrator)}")

    lines += ["", "[agent]", f"kind = {_str(sc.kind)}", f"count = {sc.n_agents}"]
    if isinstance(sc, RobotScenario):
        if sc.models is not None:
            lines += _model_lines(sc)
        for key, what in ROBOT_PARAMS.items():
            values = [getattr(p, key) for p in sc.nominal_arms]
            text = _f(values[0]) if len(set(values)) == 1 else _vec(values)
            comment = "# " if sc.models is not None and key != "gravity" else ""
            lines.append(f"{comment}{key} = {text}  # {what}")
        if sc.torque_limit is not None:
            lines.append(f"torque_limit = {_f(sc.torque_limit)}  # N m")
    elif isinstance(sc, LTIScenario):
        lines += [f"A = {_mat(sc.A)}", f"B = {_vec(sc.B)}"]
    else:
        lines.append(f"order = {sc.gains.m}")

    coeff = "b" if discrete else "a"
    lines += ["", "[gains]", f"{coeff} = {_vec(getattr(sc.gains, coeff))}"]
    if isinstance(sc, DiscreteScenario):
        lines += ["", "[observer]", f"C = {_vec(sc.C)}", f"K6 = {_vec(sc.K6)}"]
    elif isinstance(sc, LTIScenario) or (isinstance(sc, ChainScenario) and sc.observer):
        lines += ["", "[observer]", f"C = {_vec(sc.C)}", f"K3 = {_vec(sc.K3)}"]
    if isinstance(sc, RobotScenario):
        if sc.observer:
            lines += ["", "[observer]  # C = (1, 0, 0, 0): the link angle", f"K3 = {_vec(sc.K3)}"]
        lines += _effect_sections(sc)

    sch = sc.schedule
    for k, g in enumerate(sch.graphs):
        lines += ["", "[[graphs]]"]
        if g.name != f"G{k + 1}":
            lines.append(f"name = {_str(g.name)}")
        edges = [f"[{i}, {j}]" if w == 1 else f"[{i}, {j}, {_f(w)}]" for i, j, w in g.edges()]
        lines.append(f"edges = [{', '.join(edges)}]")

    num = (lambda x: str(int(x))) if discrete else _f
    lines += ["", "[schedule]"]
    if isinstance(sch, PeriodicSchedule):
        lines += ['kind = "periodic"', f"dwell = {num(sch.dwell)}"]
        if sch.order != tuple(range(len(sch.graphs))):
            lines.append(f"order = [{', '.join(str(k + 1) for k in sch.order)}]")
    elif isinstance(sch, ExplicitSchedule):
        lines.append('kind = "explicit"')
        if np.isfinite(sch.min_dwell):
            lines.append(f"min_dwell = {num(sch.min_dwell)}")
        pairs = ", ".join(f"[{num(t)}, {k + 1}]" for t, k in zip(sch.switch_times, sch.indices))
        lines.append(f"switches = [{pairs}]")
    elif isinstance(sch, RandomSchedule):
        lines += [
            'kind = "random"',
            f"seed = {sch.seed}",
            f"min_dwell = {num(sch.min_dwell)}",
            f"max_dwell = {num(sch.max_dwell)}",
            f"quantum = {num(sch.quantum)}",
        ]
    else:
        raise TypeError(f"cannot write a schedule of type {type(sch).__name__}")

    lines += ["", "[initial]"]
    if sc.seed is not None:
        lines.append(f"seed = {sc.seed}  # the random entries were drawn with this seed; written out below")
    if isinstance(sc, RobotScenario):
        for col, key in enumerate(("q_link", "dq_link", "q_rotor", "dq_rotor")):
            lines.append(f"{key} = {_vec(np.asarray(sc.q0)[:, col])}")
        if sc.s0 is not None:
            lines.append(f"estimate = {_mat(sc.s0)}")
    else:
        lines.append(f"x = {_mat(sc.x0)}")
        est = sc.z0 if isinstance(sc, DiscreteScenario) else sc.s0
        if est is not None:
            lines.append(f"{'z' if discrete else 's'} = {_mat(est)}")
    if sc.outputs:
        lines += ["", "[outputs]"] + [f"{k} = {_str(v)}" for k, v in sc.outputs.items()]
    return "\n".join(lines) + "\n"
