"""Scenario files: a TOML file becomes a validated scenario dataclass, or a ScenarioError.

The format is documented in ``docs/scenario-format.md``. Everything is checked before any
simulation: types and shapes, finiteness and signs, dwell times against ``dt``, the graphs'
edges, controllability/detectability and observer gains (hard errors), and the conditions of
the paper's theorems (Hurwitz/Schur gains, UJQSC), which are refused unless
``allow_unproven=True``; then the scenario's ``unproven`` lists those that fail.

Every error is one line: ``<file>: <field>: expected ..., found ...``, fields as dotted paths
with array indices from 0 (``graphs[2].edges[0]`` is the first edge of the third graph).
Agent numbers inside edges and graph numbers in schedules are 1-based, as in the paper.
"""

from __future__ import annotations

import copy
import difflib
from dataclasses import replace
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .gains import (
    ChainGains,
    DiscreteGains,
    chain_matrices,
    coefficients_from_roots,
    is_controllable,
    is_detectable,
    is_detectable_discrete,
)
from .graphs import Digraph, union
from .robot import RobotParams
from .scenarios import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario, Scenario
from .schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, Schedule
from .theorems import check_conditions, source_groups, values_text

__all__ = [
    "ScenarioError",
    "UnknownScenarioError",
    "KINDS",
    "INTEGRATORS",
    "OUTPUT_KEYS",
    "shipped",
    "load_file",
    "load_named",
    "loads",
    "resolve",
    "from_document",
    "dumps",
]

KINDS = ("robot", "chain", "lti", "discrete")
INTEGRATORS = ("RK4", "Euler", "implicitfast")
ENGINES = ("reference", "mujoco")
OUTPUT_KEYS = ("summary", "rrd", "plot", "video")
ROBOT_PARAMS = {  # field -> what it is, for messages
    "mass": "link mass M [kg]",
    "gravity": "gravity g [m/s^2]",
    "rotor_inertia": "rotor inertia J [kg m^2]",
    "link_inertia": "link inertia I about the joint axis [kg m^2]",
    "com_length": "joint-to-centre-of-mass distance L [m]",
    "stiffness": "joint stiffness k [N m/rad]",
}
_REQUIRED = {  # what a missing required field should hold, for messages
    **ROBOT_PARAMS, "agent": "a table [agent] with kind and count", "gains": "a table [gains] with coefficients or roots",
    "graphs": "one or more [[graphs]] tables", "schedule": "a table [schedule] with kind = 'periodic', 'explicit' or 'random'",
    "initial": "a table [initial] with the initial states", "duration": "the simulated duration (s, or steps)",
    "count": "the number of agents", "order": "the agent order m, an integer >= 2", "A": "the agent's m x m matrix A",
    "B": "the agent's input column B", "C": "the output row C (y = C x)", "K3": "the observer gain column K3",
    "K6": "the observer gain column K6", "edges": "a list of edges [receiver, sender] (paper numbering)",
    "dwell": "the dwell time of each graph", "switches": "a list of [time, graph number] pairs",
    "seed": "a non-negative integer seed", "min_dwell": "the minimum dwell time", "max_dwell": "the maximum dwell time",
    "x": "the agents' initial states, N rows of m", "q_link": "the initial link angles [rad], one per agent",
    "q_rotor": "the initial rotor angles [rad], one per agent",
}
def _values(v) -> str:
    return "(" + values_text(v) + ")"


_STEP_TOL = 1e-6  # in steps, as schedules.step_segments accepts


class ScenarioError(ValueError):
    """Bad scenario input. ``str(e)`` is one line naming the file and field.

    Attributes: ``file`` (path or label, may be None), ``field`` (dotted path, may be None),
    ``reason`` (the message without them).
    """

    def __init__(self, reason: str, *, file: str | None = None, field: str | None = None):
        self.file, self.field, self.reason = file, field, reason
        text = ": ".join(p for p in (file, field, reason) if p)
        super().__init__(" ".join(text.split("\n")))

    def __str__(self) -> str:
        return self.args[0]


class UnknownScenarioError(ScenarioError, KeyError):
    """No shipped scenario of that name and no such file (also a KeyError, as before)."""


# ---------------------------------------------------------------- value readers

_MISSING = object()


def _describe(v: Any) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, str):
        return f"string {v!r}"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        if v and all(isinstance(r, list) for r in v):
            lens = {len(r) for r in v}
            if len(lens) == 1:
                return f"a {len(v)}x{lens.pop()} array"
            return f"{len(v)} rows of lengths {', '.join(str(len(r)) for r in v)}"
        return f"a list of {len(v)} item{'s' * (len(v) != 1)}"
    return type(v).__name__


class _Ctx:
    """Where we are: the file label and which fields an override set."""

    def __init__(self, file: str, overridden: set[str] = frozenset()):
        self.file, self.overridden = file, set(overridden)

    def error(self, path: str | None, reason: str):
        if path in self.overridden:
            path = f"{path} (overridden)"
        raise ScenarioError(reason, file=self.file, field=path)

    def expect(self, path: str, expected: str, found: Any = _MISSING):
        self.error(path, f"expected {expected}" + ("" if found is _MISSING else f", found {_describe(found)}"))

    # scalars
    def number(self, path: str, v: Any, what: str = "a number") -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.expect(path, what, v)
        if not np.isfinite(v):
            self.expect(path, f"{what}, finite", v)
        return float(v)

    def positive(self, path: str, v: Any, what: str = "a positive number") -> float:
        x = self.number(path, v, what)
        if x <= 0:
            self.expect(path, what, v)
        return x

    def integer(self, path: str, v: Any, what: str = "an integer", lo: int | None = None, hi: int | None = None) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            self.expect(path, what, v)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.expect(path, what, v)
        return int(v)

    def string(self, path: str, v: Any, choices: tuple[str, ...] | None = None, *, fold: bool = False) -> str:
        if not isinstance(v, str):
            self.expect(path, "a string" if choices is None else "one of " + ", ".join(map(repr, choices)), v)
        if choices is not None:
            hit = [c for c in choices if (c.lower() == v.lower() if fold else c == v)]
            if not hit:
                self.expect(path, "one of " + ", ".join(map(repr, choices)), v)
            return hit[0]
        return v

    # arrays
    def vector(self, path: str, v: Any, n: int, what: str) -> np.ndarray:
        if not isinstance(v, list) or len(v) != n or any(isinstance(x, list) for x in v):
            self.expect(path, f"a list of {n} numbers ({what})", v)
        return np.array([self.number(f"{path}[{i}]", x) for i, x in enumerate(v)])

    def matrix(self, path: str, v: Any, rows: int, cols: int, what: str) -> np.ndarray:
        ok = isinstance(v, list) and len(v) == rows and all(isinstance(r, list) and len(r) == cols for r in v)
        if not ok:
            self.expect(path, f"a {rows}x{cols} array ({what})", v)
        return np.array([[self.number(f"{path}[{i}][{j}]", x) for j, x in enumerate(r)] for i, r in enumerate(v)])


class _Table:
    """A TOML table checked against its allowed fields: unknown ones first, then missing ones."""

    def __init__(self, ctx: _Ctx, data: Any, path: str, required: tuple[str, ...], optional: tuple[str, ...] = (),
                 hints: Mapping[str, str] | None = None, describe: Mapping[str, str] | None = None):
        if not isinstance(data, dict):
            ctx.expect(path or "<top level>", "a table", data)
        self.ctx, self.data, self.path = ctx, data, path
        allowed = (*required, *optional)
        for key in data:
            if key not in allowed:
                reason = f"unknown field (expected one of: {', '.join(allowed)})"
                if hints and key in hints:
                    reason = f"unknown field here: {hints[key]}"
                else:
                    close = difflib.get_close_matches(key, allowed, n=1)
                    if close:
                        reason += f"; did you mean {close[0]!r}?"
                ctx.error(self.sub(key), reason)
        for key in required:
            if key not in data:
                what = (describe or {}).get(key) or _REQUIRED.get(key)
                ctx.error(self.sub(key), "missing: a required field" + (f", expected {what}" if what else ""))

    def sub(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any = None) -> Any:
        return self.data.get(key, default)


def _multiple_of(x: float, dt: float) -> bool:
    r = x / dt
    return abs(r - round(r)) <= _STEP_TOL


# ---------------------------------------------------------------- sections

# Which kinds have each field, for "applies to kind ... only" and "belongs in ..." hints.
_AGENT_FIELDS = {"kind": KINDS, "count": KINDS, "order": ("chain", "lti", "discrete"), "A": ("lti",), "B": ("lti",),
                 "torque_limit": ("robot",), **{k: ("robot",) for k in ROBOT_PARAMS}}
_TOP_FIELDS = {"dt": ("robot", "chain", "lti"), "integrator": ("robot",), "observer": ("chain", "lti", "discrete"),
               **{k: KINDS for k in ("name", "description", "duration", "engine", "agent", "gains", "graphs",
                                     "schedule", "initial", "outputs")}}


def _hints(kind: str | None, here: dict, other: dict, other_name: str) -> dict[str, str]:
    out = {k: f"{k!r} belongs in {other_name}" for k in other if k not in here}
    if kind is not None:
        out.update({k: f"{k!r} applies to kind {', '.join(map(repr, v))} only, this is kind {kind!r}"
                    for k, v in here.items() if kind not in v})
    if kind == "discrete":
        out["dt"] = "'dt' does not apply to kind 'discrete': it steps k = 0, 1, 2, ... (durations in steps)"
    return out


def _read_agent(ctx: _Ctx, raw: Any) -> tuple[str, int, int, dict]:
    """``(kind, N, m, model)``; model has RobotParams/torque_limit or A, B."""
    if not isinstance(raw, dict):
        ctx.expect("agent", "a table [agent] with kind and count", raw)
    if "kind" not in raw:
        ctx.error("agent.kind", "missing: a required field, expected one of " + ", ".join(map(repr, KINDS)))
    kind = ctx.string("agent.kind", raw["kind"], KINDS)
    required = {"robot": tuple(ROBOT_PARAMS), "chain": ("order",), "lti": ("A", "B"), "discrete": ("order",)}[kind]
    optional = {"robot": ("torque_limit",), "lti": ("order",)}.get(kind, ())
    t = _Table(ctx, raw, "agent", ("kind", "count", *required), optional,
               _hints(kind, _AGENT_FIELDS, _TOP_FIELDS, "the top level"))
    n = ctx.integer("agent.count", t.get("count"), "a whole number of agents >= 1", lo=1)
    model: dict = {}
    if kind == "robot":
        vals = {}
        for key, what in ROBOT_PARAMS.items():
            x = ctx.number(f"agent.{key}", t.get(key), what)
            if (x < 0) if key == "gravity" else (x <= 0):
                ctx.expect(f"agent.{key}", f"{what}, " + (">= 0" if key == "gravity" else "> 0"), t.get(key))
            vals[key] = x
        ml2 = vals["mass"] * vals["com_length"] ** 2
        if vals["link_inertia"] < ml2:
            ctx.expect("agent.link_inertia", f"a link inertia about the joint axis of at least M L^2 = {ml2:g} kg m^2 "
                       "(it includes the link's own M L^2)", t.get("link_inertia"))
        model["params"] = RobotParams(**vals)
        model["torque_limit"] = None
        if "torque_limit" in t:
            model["torque_limit"] = ctx.positive("agent.torque_limit", t.get("torque_limit"), "a positive torque [N m]")
        return kind, n, 4, model
    if kind == "lti":
        A = t.get("A")
        if not (isinstance(A, list) and A and all(isinstance(r, list) and len(r) == len(A) for r in A)):
            ctx.expect("agent.A", "a square m x m array (the agent's A)", A)
        m = len(A)
        if m < 2:
            ctx.expect("agent.A", "agent order m >= 2", A)
        if "order" in t and t.get("order") != m:
            ctx.expect("agent.order", f"{m}, the size of agent.A", t.get("order"))
        model["A"] = ctx.matrix("agent.A", A, m, m, "the agent's A")
        model["B"] = ctx.vector("agent.B", t.get("B"), m, f"the single input column B, agent order m = {m}")
        return kind, n, m, model
    m = ctx.integer("agent.order", t.get("order"), "the agent order m, an integer >= 2", lo=2)
    return kind, n, m, model


def _read_roots(ctx: _Ctx, path: str, v: Any, count: int) -> np.ndarray:
    if not isinstance(v, list) or len(v) != count:
        ctx.expect(path, f"a list of {count} roots (m - 1), each a number or [re, im]", v)
    out = []
    for i, r in enumerate(v):
        p = f"{path}[{i}]"
        if isinstance(r, list):
            if len(r) != 2:
                ctx.expect(p, "a root: a number or a pair [re, im]", r)
            out.append(complex(ctx.number(f"{p}[0]", r[0]), ctx.number(f"{p}[1]", r[1])))
        else:
            out.append(complex(ctx.number(p, r, "a root: a number or a pair [re, im]")))
    for z in out:
        if z.imag != 0 and sum(np.isclose(w, z.conjugate()) for w in out) != sum(np.isclose(w, z) for w in out):
            ctx.error(path, f"expected complex roots in conjugate pairs (real coefficients), found "
                      f"[{z.real:g}, {z.imag:g}] without [{z.real:g}, {-z.imag:g}]")
    return coefficients_from_roots(out)


def _read_gains(ctx: _Ctx, raw: Any, kind: str, m: int) -> ChainGains | DiscreteGains:
    coeff = "b" if kind == "discrete" else "a"
    t = _Table(ctx, raw, "gains", (), (coeff, "roots"), {("a" if coeff == "b" else "b"): f"kind {kind!r} has gains {coeff!r}"})
    if (coeff in t) == ("roots" in t):
        ctx.error("gains", f"expected exactly one of {coeff!r} (coefficients) or 'roots', found "
                  + ("both" if coeff in t else "neither"))
    if coeff in t:
        values = ctx.vector(f"gains.{coeff}", t.get(coeff), m - 1,
                            f"{coeff}_1 .. {coeff}_{m - 1}, m - 1 for agent order m = {m}")
    else:
        values = _read_roots(ctx, "gains.roots", t.get("roots"), m - 1)
    return DiscreteGains(values) if kind == "discrete" else ChainGains(values)


def _read_observer(ctx: _Ctx, raw: Any, kind: str, m: int, A: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    if raw is None:
        if kind in ("lti", "discrete"):
            ctx.error("observer", f"missing: kind {kind!r} needs a table [observer] with C and "
                      + ("K6" if kind == "discrete" else "K3"))
        return None
    if kind == "robot":
        ctx.error("observer", "unknown section for kind 'robot': the robot protocol is state feedback")
    gain = "K6" if kind == "discrete" else "K3"
    t = _Table(ctx, raw, "observer", ("C", gain), (), {("K3" if gain == "K6" else "K6"): f"kind {kind!r} has {gain!r}"})
    C = ctx.vector("observer.C", t.get("C"), m, f"the output row C, agent order m = {m}")
    K = ctx.vector(f"observer.{gain}", t.get(gain), m, f"the observer gain column, agent order m = {m}")
    detectable = is_detectable_discrete if kind == "discrete" else is_detectable
    if not detectable(A, C):
        bad = [lam for lam in np.linalg.eigvals(A) if (abs(lam) >= 1 - 1e-12 if kind == "discrete" else lam.real >= -1e-12)
               and np.linalg.matrix_rank(np.vstack([A - lam * np.eye(m), C])) < m]
        region = "|lambda| >= 1" if kind == "discrete" else "Re >= 0"
        ctx.error("observer.C", f"expected (A, C) detectable (every mode with {region} seen in y = C x), found "
                  f"unobservable mode(s) lambda = {_values(bad)}: no {gain} can make the observer converge")
    ev = np.linalg.eigvals(A + np.outer(K, C))
    if kind == "discrete":
        if not np.all(np.abs(ev) < 1):
            ctx.error(f"observer.{gain}", f"expected A + K6 C to be Schur (all eigenvalues inside the unit circle, as "
                      f"Theorem 3 assumes), found eigenvalues {_values(ev)}")
    elif not np.all(ev.real < 0):
        ctx.error(f"observer.{gain}", f"expected A + K3 C to be Hurwitz (all eigenvalues with Re < 0, as Theorem 2 "
                  f"assumes), found eigenvalues {_values(ev)}")
    return C, K


def _read_graphs(ctx: _Ctx, raw: Any, n: int) -> tuple[Digraph, ...]:
    if not isinstance(raw, list) or not raw or not all(isinstance(g, dict) for g in raw):
        ctx.expect("graphs", "one or more [[graphs]] tables, each with edges = [[receiver, sender], ...]", raw)
    out = []
    for k, g in enumerate(raw):
        path = f"graphs[{k}]"
        t = _Table(ctx, g, path, ("edges",), ("name",))
        name = ctx.string(f"{path}.name", t.get("name")) if "name" in t else f"G{k + 1}"
        edges = t.get("edges")
        if not isinstance(edges, list):
            ctx.expect(f"{path}.edges", "a list of edges [receiver, sender] or [receiver, sender, weight]", edges)
        w = np.zeros((n, n))
        seen: dict[tuple[int, int], int] = {}
        for e, edge in enumerate(edges):
            p = f"{path}.edges[{e}]"
            if not isinstance(edge, list) or len(edge) not in (2, 3):
                ctx.expect(p, "an edge [receiver, sender] or [receiver, sender, weight]", edge)
            i, j = (ctx.integer(f"{p}[{a}]", edge[a], f"an agent number 1..{n} (paper numbering)") for a in (0, 1))
            for a, who in ((0, i), (1, j)):
                if not 1 <= who <= n:
                    ctx.expect(f"{p}[{a}]", f"an agent number 1..{n} (paper numbering; there are {n} agents)", who)
            if i == j:
                ctx.error(p, f"expected an edge between two different agents, found a self-loop on agent {i} "
                          "(the paper's graphs have none)")
            weight = 1.0
            if len(edge) == 3:
                weight = ctx.number(f"{p}[2]", edge[2], "a positive weight")
                if weight <= 0:
                    ctx.expect(f"{p}[2]", "a positive weight", edge[2])
            if (i, j) in seen:
                ctx.error(p, f"duplicate edge {i}<-{j} (also {path}.edges[{seen[i, j]}]); give one edge with the total weight")
            seen[i, j] = e
            w[i - 1, j - 1] = weight
        out.append(Digraph(w, name=name))
    return tuple(out)


def _grid(dt: float, discrete: bool, name: str = "dt") -> str:
    return "a whole number of steps" if discrete else f"a multiple of {name} = {dt:g} s"


def _read_time(ctx: _Ctx, path: str, v: Any, dt: float, discrete: bool, what: str, *, minimum: float | None = None,
               grid: str = "dt"):
    """A positive time span (seconds, or whole steps in discrete time) on the ``dt`` grid, at least ``minimum``."""
    unit = "steps" if discrete else "s"
    x = ctx.number(path, v, f"{what} [{unit}]")
    lo = dt if minimum is None else max(dt, minimum)
    if x < lo - _STEP_TOL * dt:
        why = f"one {grid}" if minimum is None or minimum <= dt else "the minimum dwell time, Assumption 1"
        ctx.expect(path, f"{what} of at least {lo:g} {unit} ({why})", v)
    if not _multiple_of(x, dt):
        ctx.expect(path, f"{what} that is {_grid(dt, discrete, grid)} (switches must fall on the step grid)", v)
    return int(round(x)) if discrete else x


def _graph_number(ctx: _Ctx, path: str, v: Any, p: int) -> int:
    return ctx.integer(path, v, f"a graph number 1..{p} (the [[graphs]] tables in order, as in sigma(t))", 1, p) - 1


def _read_schedule(ctx: _Ctx, raw: Any, graphs, dt: float, duration: float, discrete: bool) -> Schedule:
    if not isinstance(raw, dict):
        ctx.expect("schedule", "a table [schedule] with kind = 'periodic', 'explicit' or 'random'", raw)
    if "kind" not in raw:
        ctx.error("schedule.kind", "missing: a required field, expected 'periodic', 'explicit' or 'random'")
    kind = ctx.string("schedule.kind", raw["kind"], ("periodic", "explicit", "random"))
    p = len(graphs)
    fields = {"periodic": (("dwell",), ("order", "min_dwell")), "explicit": (("switches",), ("min_dwell",)),
              "random": (("seed", "min_dwell", "max_dwell"), ("quantum",))}[kind]
    t = _Table(ctx, raw, "schedule", ("kind", *fields[0]), fields[1])
    unit = "steps" if discrete else "s"
    min_dwell = None
    if kind != "random" and "min_dwell" in t:
        min_dwell = _read_time(ctx, "schedule.min_dwell", t.get("min_dwell"), dt, discrete, "a minimum dwell time")
    if kind == "periodic":
        dwell = _read_time(ctx, "schedule.dwell", t.get("dwell"), dt, discrete, "a dwell time", minimum=min_dwell)
        order = None
        if "order" in t:
            o = t.get("order")
            if not isinstance(o, list) or not o:
                ctx.expect("schedule.order", "a non-empty list of graph numbers", o)
            order = tuple(_graph_number(ctx, f"schedule.order[{i}]", k, p) for i, k in enumerate(o))
        return PeriodicSchedule(graphs, dwell, order)
    if kind == "explicit":
        sw = t.get("switches")
        if not isinstance(sw, list) or not sw:
            ctx.expect("schedule.switches", "a non-empty list of [time, graph number] pairs", sw)
        times, idx = [], []
        for k, s in enumerate(sw):
            path = f"schedule.switches[{k}]"
            if not isinstance(s, list) or len(s) != 2:
                ctx.expect(path, f"a pair [time {unit}, graph number]", s)
            tk = ctx.number(f"{path}[0]", s[0], f"a switch time [{unit}]")
            if k == 0 and tk != 0:
                ctx.expect(f"{path}[0]", "0 (the first switch starts the run)", s[0])
            if not _multiple_of(tk, dt):
                ctx.expect(f"{path}[0]", f"a switch time that is {_grid(dt, discrete)}", s[0])
            if k and tk <= times[-1]:
                ctx.expect(f"{path}[0]", f"a time later than the previous switch at {times[-1]:g} {unit}", s[0])
            if k and min_dwell is not None and tk - times[-1] < min_dwell - _STEP_TOL * dt:
                ctx.error(f"{path}[0]", f"expected a dwell of at least min_dwell = {min_dwell:g} {unit} (Assumption 1), "
                          f"found {tk - times[-1]:g} {unit} since the switch at {times[-1]:g} {unit}")
            if tk >= duration:
                ctx.expect(f"{path}[0]", f"a switch time before the end of the run (duration = {duration:g} {unit})", s[0])
            times.append(int(round(tk)) if discrete else tk)
            idx.append(_graph_number(ctx, f"{path}[1]", s[1], p))
        return ExplicitSchedule(graphs, tuple(times), tuple(idx), 0.0 if min_dwell is None else min_dwell)
    seed = ctx.integer("schedule.seed", t.get("seed"), "a non-negative integer seed", lo=0)
    quantum = dt
    if "quantum" in t:
        quantum = _read_time(ctx, "schedule.quantum", t.get("quantum"), dt, discrete, "a dwell quantum")
    lo = _read_time(ctx, "schedule.min_dwell", t.get("min_dwell"), quantum, discrete, "a minimum dwell time",
                    grid="quantum" if "quantum" in t else "dt")
    hi = ctx.number("schedule.max_dwell", t.get("max_dwell"), f"a maximum dwell time [{unit}]")
    if hi < lo:
        ctx.expect("schedule.max_dwell", f"a maximum dwell time >= min_dwell = {lo:g} {unit}", t.get("max_dwell"))
    groups = source_groups(union(graphs).weights)
    if len(groups) != 1:
        text = " and ".join("{" + ", ".join(str(i + 1) for i in g) + "}" for g in groups)
        ctx.error("schedule", "expected graphs whose union has a root (a random schedule visits them all; without a "
                  f"root UJQSC cannot hold and no random schedule is built, even with --allow-unproven), found agent "
                  f"groups {text} that each receive from no one outside themselves")
    return RandomSchedule(graphs, seed, lo, hi, quantum)


def _initial_entries(kind: str, observer: bool) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Required and optional state entries, in the order random draws are made."""
    if kind == "robot":
        return ("q_link", "q_rotor"), ("dq_link", "dq_rotor")
    estimate = {"chain": "s", "lti": "s", "discrete": "z"}[kind]
    return ("x",), ((estimate,) if observer else ())


def _read_initial(ctx: _Ctx, raw: Any, kind: str, n: int, m: int, observer: bool) -> tuple[dict[str, np.ndarray], int | None]:
    required, optional = _initial_entries(kind, observer)
    hints = {"s": "'s' (initial estimates) needs an observer: add [observer] with C and K3",
             "z": "'z' applies to kind 'discrete' only", "x": "kind 'robot' has q_link, q_rotor, dq_link, dq_rotor"}
    t = _Table(ctx, raw, "initial", required, (*optional, "seed", "range"), hints)
    order = ("q_link", "dq_link", "q_rotor", "dq_rotor") if kind == "robot" else (*required, *optional)
    random_keys = [k for k in order if t.get(k) == "random"]
    seed = None
    if "seed" in t:
        seed = ctx.integer("initial.seed", t.get("seed"), "a non-negative integer seed", lo=0)
    if random_keys and seed is None:
        ctx.error("initial.seed", f"missing: entries {', '.join(random_keys)} are \"random\", expected a seed for them")
    if "initial.seed" in ctx.overridden and not random_keys:
        ctx.error("initial.seed", "expected an initial state with \"random\" entries for a seed to apply, found none")
    lo = hi = None
    if random_keys:
        r = t.get("range")
        if not (isinstance(r, list) and len(r) == 2):
            ctx.expect("initial.range", "a pair [low, high] for the \"random\" entries", _MISSING if r is None else r)
        lo, hi = (ctx.number(f"initial.range[{i}]", r[i]) for i in (0, 1))
        if not lo < hi:
            ctx.error("initial.range", f"expected low < high, found [{lo:g}, {hi:g}]")
    elif "range" in t:
        ctx.error("initial.range", "expected no range: no entry is \"random\"")
    rng = np.random.default_rng(seed) if random_keys else None
    out: dict[str, np.ndarray] = {}
    for key in order:
        path, v = f"initial.{key}", t.get(key)
        shape = (n,) if kind == "robot" else (n, m)
        if v is None:
            out[key] = np.zeros(shape)
        elif v == "random":
            out[key] = rng.uniform(lo, hi, size=shape)
        elif kind == "robot":
            out[key] = ctx.vector(path, v, n, f"one per agent, N = {n} [rad or rad/s], or \"random\"")
        else:
            out[key] = ctx.matrix(path, v, n, m, f"N = {n} agents by order m = {m}, or \"random\"")
    return out, seed


def _read_outputs(ctx: _Ctx, raw: Any) -> dict[str, str]:
    if raw is None:
        return {}
    t = _Table(ctx, raw, "outputs", (), OUTPUT_KEYS)
    out = {}
    for key in OUTPUT_KEYS:
        if key in t:
            v = ctx.string(f"outputs.{key}", t.get(key))
            if not v.strip():
                ctx.expect(f"outputs.{key}", "a non-empty path", v)
            out[key] = v
    return out


# ---------------------------------------------------------------- the document

def from_document(doc: dict, *, file: str = "<scenario>", default_name: str = "scenario", allow_unproven: bool = False,
                  overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate a parsed TOML document and build the scenario (see the module docstring).

    ``overrides`` maps dotted paths (``"duration"``, ``"dt"``, ``"initial.seed"``) to values
    that replace the document's before validation.
    """
    doc = copy.deepcopy(doc)
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    for key, value in overrides.items():
        *parents, last = key.split(".")
        node = doc
        for part in parents:
            node = node.setdefault(part, {}) if isinstance(node, dict) else node
        if isinstance(node, dict):
            node[last] = value
    ctx = _Ctx(file, set(overrides))
    if not isinstance(doc, dict):
        ctx.expect("<top level>", "a table", doc)
    raw_agent = doc.get("agent")
    if isinstance(raw_agent, dict) and "kind" in raw_agent:
        kind = ctx.string("agent.kind", raw_agent["kind"], KINDS)
    elif "agent" in doc:
        kind = _read_agent(ctx, raw_agent)[0]  # raises: not a table, or no kind
    else:
        kind = None
    discrete = kind == "discrete"
    top_req = ("agent", "gains", "graphs", "schedule", "initial", "duration")
    top_opt = ("name", "description", "engine", "outputs", *(() if discrete else ("dt",)),
               *(("integrator",) if kind in ("robot", None) else ()), *(("observer",) if kind != "robot" else ()))
    hints = _hints(kind, _TOP_FIELDS, _AGENT_FIELDS, "[agent]")
    if kind == "robot":
        hints["observer"] = "kind 'robot' uses state feedback: it has no [observer]"
    top = _Table(ctx, doc, "", top_req, top_opt, hints)
    kind, n, m, model = _read_agent(ctx, raw_agent)

    name = ctx.string("name", top.get("name")) if "name" in top else default_name
    description = ctx.string("description", top.get("description")) if "description" in top else ""
    dt: float = 1
    if not discrete:
        dt = ctx.positive("dt", top.get("dt"), "a positive time step [s]") if "dt" in top else 1e-3
    unit = "steps" if discrete else "s"
    duration = ctx.positive("duration", top.get("duration"), f"a positive duration [{unit}]")
    if discrete and duration != int(duration):
        ctx.expect("duration", "a whole number of steps", top.get("duration"))
    if not _multiple_of(duration, dt):
        ctx.expect("duration", f"a whole number of steps of dt = {dt:g} s", top.get("duration"))
    duration = int(duration) if discrete else duration
    engine = None
    if "engine" in top:
        engine = ctx.string("engine", top.get("engine"), ENGINES)
        if engine == "mujoco" and kind != "robot":
            ctx.expect("engine", f"'reference' for kind {kind!r} (MuJoCo simulates the robot arms only)", engine)
    integrator = ctx.string("integrator", top.get("integrator"), INTEGRATORS, fold=True) if "integrator" in top else "RK4"

    A = model["A"] if kind == "lti" else chain_matrices(m)[0]
    if kind == "lti" and not is_controllable(A, model["B"]):
        ctx.error("agent.B", "expected (A, B) controllable (the canonical transform T_g needs it), found rank "
                  f"{np.linalg.matrix_rank(np.column_stack([np.linalg.matrix_power(A, k) @ model['B'] for k in range(m)]))}"
                  f" < {m} for [B, AB, ..., A^{m - 1} B]")
    gains = _read_gains(ctx, top.get("gains"), kind, m)
    obs = _read_observer(ctx, top.get("observer"), kind, m, A)
    graphs = _read_graphs(ctx, top.get("graphs"), n)
    schedule = _read_schedule(ctx, top.get("schedule"), graphs, dt, duration, discrete)
    init, seed = _read_initial(ctx, top.get("initial"), kind, n, m, obs is not None)
    outputs = _read_outputs(ctx, top.get("outputs"))
    common = dict(name=name, schedule=schedule, duration=duration, description=description, seed=seed,
                  engine=engine, outputs=outputs)

    if kind == "robot":
        q0 = np.stack([init["q_link"], init["dq_link"], init["q_rotor"], init["dq_rotor"]], axis=1)
        sc: Scenario = RobotScenario(params=model["params"], gains=gains, q0=q0, dt=dt, integrator=integrator,
                                     torque_limit=model["torque_limit"], **common)
    elif kind == "chain":
        C, K3 = obs if obs is not None else (None, None)
        sc = ChainScenario(gains=gains, x0=init["x"], dt=dt, C=C, K3=K3, s0=init.get("s"), **common)
    elif kind == "lti":
        sc = LTIScenario(A=A, B=model["B"], C=obs[0], gains=gains, K3=obs[1], x0=init["x"], s0=init["s"], dt=dt, **common)
    else:
        sc = DiscreteScenario(gains=gains, K6=obs[1], C=obs[0], x0=init["x"], z0=init["z"], **common)

    failures = check_conditions(sc)
    if failures and not allow_unproven:
        path, reason = failures[0]
        ctx.error(path, reason + "; pass --allow-unproven (allow_unproven=True) to run it anyway")
    return replace(sc, unproven=tuple(reason for _, reason in failures))


# ---------------------------------------------------------------- files and names

def shipped() -> dict[str, Path]:
    """Shipped scenario files by name (``scenario_files/<name>.toml``)."""
    folder = resources.files("mjconsensus.scenario_files")
    return {p.name[:-5]: Path(str(p)) for p in sorted(folder.iterdir(), key=lambda p: p.name) if p.name.endswith(".toml")}


def loads(text: str, *, file: str = "<string>", default_name: str = "scenario", **kw) -> Scenario:
    """Load a scenario from TOML text (``file`` labels the messages)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"TOML syntax error: {e}", file=file) from None
    return from_document(doc, file=file, default_name=default_name, **kw)


def load_file(path: str | Path, *, allow_unproven: bool = False, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file; its name defaults to the file's stem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UnknownScenarioError("scenario file not found", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"cannot read the scenario file: {e}", file=str(path)) from None
    return loads(text, file=str(path), default_name=path.stem, allow_unproven=allow_unproven, overrides=overrides)


_NAMED_OVERRIDES = {"duration": "duration", "dt": "dt", "seed": "initial.seed"}


def load_named(name: str, *, allow_unproven: bool = False, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A shipped scenario by name; ``overrides`` keys are ``duration``, ``dt``, ``seed``."""
    files = shipped()
    if name not in files:
        raise UnknownScenarioError(f"unknown scenario {name!r}: expected one of {', '.join(files)} "
                                   "or the path of a .toml file")
    bad = [k for k in (overrides or {}) if k not in _NAMED_OVERRIDES]
    if bad:
        raise TypeError(f"unknown override {bad[0]!r}; expected one of {', '.join(_NAMED_OVERRIDES)}")
    ov = {_NAMED_OVERRIDES[k]: v for k, v in (overrides or {}).items()}
    return load_file(files[name], allow_unproven=allow_unproven, overrides=ov)


def resolve(spec: str, *, allow_unproven: bool = False, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """``spec`` is a path (ends in ``.toml`` or is an existing file) or a shipped name.

    ``overrides`` uses dotted paths of the file format (``duration``, ``dt``, ``initial.seed``).
    """
    p = Path(spec)
    if spec.endswith(".toml") or p.is_file():
        return load_file(p, allow_unproven=allow_unproven, overrides=overrides)
    files = shipped()
    if spec not in files:
        raise UnknownScenarioError(f"unknown scenario {spec!r}: expected one of {', '.join(files)} "
                                   "or the path of a .toml file")
    return load_file(files[spec], allow_unproven=allow_unproven, overrides=overrides)


# ---------------------------------------------------------------- writing

def _f(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return "[" + ", ".join(_f(x) for x in np.ravel(v)) + "]"


def _mat(M) -> str:
    return "[\n" + "".join(f"  {_vec(r)},\n" for r in np.atleast_2d(M)) + "]"


def _str(s: str) -> str:
    import json

    return json.dumps(s)  # JSON string escapes are valid TOML basic-string escapes


def dumps(sc: Scenario) -> str:
    """The scenario as a TOML scenario file, fully resolved (random draws written out).

    ``loads(dumps(sc))`` rebuilds an equal scenario.
    """
    from .theorems import check_conditions, theorem_for

    discrete = isinstance(sc, DiscreteScenario)
    unit = "steps" if discrete else "s"
    lines = ["# mjconsensus scenario (resolved; format: docs/scenario-format.md)"]
    failures = [r for _, r in check_conditions(sc)] if sc.unproven is None else list(sc.unproven)
    if failures:
        lines += [f"# UNPROVEN (loads only with --allow-unproven): {r}" for r in failures]
    else:
        lines.append(f"# the conditions of {theorem_for(sc)} hold")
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
        for key, what in ROBOT_PARAMS.items():
            lines.append(f"{key} = {_f(getattr(sc.params, key))}  # {what}")
        if sc.torque_limit is not None:
            lines.append(f"torque_limit = {_f(sc.torque_limit)}  # N m")
    elif isinstance(sc, LTIScenario):
        lines += [f"A = {_mat(sc.A)}", f"B = {_vec(sc.B)}"]
    else:
        lines.append(f"order = {sc.gains.m}")

    coeff = "b" if discrete else "a"
    lines += ["", "[gains]", f"{coeff} = {_vec(getattr(sc.gains, coeff))}"]
    if isinstance(sc, LTIScenario) or (isinstance(sc, ChainScenario) and sc.observer) or discrete:
        gain = "K6" if discrete else "K3"
        lines += ["", "[observer]", f"C = {_vec(sc.C)}", f"{gain} = {_vec(sc.K6 if discrete else sc.K3)}"]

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
        lines += ['kind = "random"', f"seed = {sch.seed}", f"min_dwell = {num(sch.min_dwell)}",
                  f"max_dwell = {num(sch.max_dwell)}", f"quantum = {num(sch.quantum)}"]
    else:
        raise TypeError(f"cannot write a schedule of type {type(sch).__name__}")

    lines += ["", "[initial]"]
    if sc.seed is not None:
        lines.append(f"seed = {sc.seed}  # the random entries were drawn with this seed; written out below")
    if isinstance(sc, RobotScenario):
        for col, key in enumerate(("q_link", "dq_link", "q_rotor", "dq_rotor")):
            lines.append(f"{key} = {_vec(np.asarray(sc.q0)[:, col])}")
    else:
        lines.append(f"x = {_mat(sc.x0)}")
        est = sc.z0 if discrete else sc.s0
        if est is not None:
            lines.append(f"{'z' if discrete else 's'} = {_mat(est)}")
    if sc.outputs:
        lines += ["", "[outputs]"] + [f"{k} = {_str(v)}" for k, v in sc.outputs.items()]
    return "\n".join(lines) + "\n"
