"""The sections of a scenario file ([agent], [gains], [observer], [[graphs]], [schedule],
[initial], [outputs]), each read and checked into model objects (docs/scenario-files.md).

These readers check what a value must be to build the model at all (types, shapes, ranges,
finiteness); the theorem conditions (controllability, detectability, the observer and gain
polynomials, UJQSC) are judged afterwards, on the built scenario, by
:func:`mjconsensus.scenarios.conditions.check_conditions`."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from mjconsensus._util.files import names_directory
from mjconsensus._util.sysmem import format_bytes, memory_limit
from mjconsensus.scenarios.arm_models import MODEL_FIELDS, ArmModel, ArmModelError, read_arm_model
from mjconsensus.scenarios.fields import (
    KINDS,
    MAX_AGENTS,
    MAX_ORDER,
    MAX_STEPS,
    MISSING,
    OUTPUT_KEYS,
    ROBOT_PARAMS,
    STEP_TOL,
    Ctx,
    Table,
    describe_value,
    multiple_of,
)
from mjconsensus.scenarios.robot_effects import ControllerTiming, EffectError, Network, Plant, Sensing
from mjconsensus.theory.families import FAMILIES, family
from mjconsensus.theory.gains import (
    ChainGains,
    DiscreteGains,
    chain_matrices,
    coefficients_from_roots,
    controllability_matrix,
)
from mjconsensus.theory.graphs import Digraph, source_groups, union
from mjconsensus.theory.robot import INERTIA_RTOL, MIN_INERTIA, RobotParams, below_point_mass
from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule, RandomSchedule, Schedule

# Which kinds have each field, for "applies to kind ... only" and "belongs in ..." hints.
AGENT_FIELDS = {
    "kind": KINDS,
    "count": KINDS,
    "order": ("chain", "lti", "discrete"),
    "A": ("lti",),
    "B": ("lti",),
    "torque_limit": ("robot",),
    "model": ("robot",),
    **{k: ("robot",) for k in ROBOT_PARAMS},
}
EFFECT_SECTIONS = {"sensing": Sensing, "controller": ControllerTiming, "network": Network, "plant": Plant}
TOP_FIELDS = {
    "dt": ("robot", "chain", "lti"),
    "integrator": ("robot",),
    "observer": KINDS,
    **{k: ("robot",) for k in EFFECT_SECTIONS},
    **{
        k: KINDS
        for k in (
            "name",
            "description",
            "duration",
            "engine",
            "agent",
            "gains",
            "graphs",
            "schedule",
            "initial",
            "outputs",
        )
    },
}


def hints_for(kind: str | None, here: dict, other: dict, other_name: str) -> dict[str, str]:
    out = {k: f"{k!r} belongs in {other_name}" for k in other if k not in here}
    if kind is not None:
        out.update(
            {
                k: f"{k!r} applies to kind {', '.join(map(repr, v))} only, this is kind {kind!r}"
                for k, v in here.items()
                if kind not in v
            }
        )
    if kind == "discrete":
        out["dt"] = (
            "'dt' does not apply to kind 'discrete': a discrete-time scenario has dt = 1 step (durations in steps)"
        )
    return out


def read_agent(ctx: Ctx, raw: Any) -> tuple[str, int, int, dict]:
    """``(kind, N, m, model)``; model has RobotParams/torque_limit or A, B."""
    if not isinstance(raw, dict):
        ctx.expect("agent", "a table [agent] with kind and count", raw)
    if "kind" not in raw:
        ctx.error("agent.kind", "missing: a required field, expected one of " + ", ".join(map(repr, KINDS)))
    kind = ctx.string("agent.kind", raw["kind"], KINDS)
    if kind == "robot" and "model" in raw:
        both = [k for k in MODEL_FIELDS if k in raw]
        if both:
            ctx.error(
                f"agent.{both[0]}",
                f"expected agent.model or agent.{both[0]}, found both (the model file gives M, L, I, J and k)",
            )
    robot_fields = ("gravity", "model") if kind == "robot" and "model" in raw else tuple(ROBOT_PARAMS)
    required = {"robot": robot_fields, "chain": ("order",), "lti": ("A", "B"), "discrete": ("order",)}[kind]
    optional = {"robot": ("torque_limit",), "lti": ("order",)}.get(kind, ())
    t = Table(
        ctx,
        raw,
        "agent",
        ("kind", "count", *required),
        optional,
        hints_for(kind, AGENT_FIELDS, TOP_FIELDS, "the top level"),
    )
    n = ctx.integer("agent.count", t.get("count"), f"a whole number of agents, 1..{MAX_AGENTS}", lo=1, hi=MAX_AGENTS)
    model: dict = {}
    if kind == "robot" and "model" in t:
        model.update(_read_models(ctx, t, n))
        model["torque_limit"] = None
        if "torque_limit" in t:
            model["torque_limit"] = ctx.positive("agent.torque_limit", t.get("torque_limit"), "a positive torque [N m]")
        return kind, n, 4, model
    if kind == "robot":
        per_arm: list[dict[str, float]] = [{} for _ in range(n)]
        for key, what in ROBOT_PARAMS.items():
            raw_value = t.get(key)
            listed = isinstance(raw_value, list)
            if listed and key == "gravity":
                ctx.expect(f"agent.{key}", f"one {what} for all arms (they share one world)", raw_value)
            if listed and len(raw_value) != n:
                ctx.expect(f"agent.{key}", f"{what}: a number, or a list of one per arm (N = {n})", raw_value)
            for i in range(n):
                path, v = (f"agent.{key}[{i}]", raw_value[i]) if listed else (f"agent.{key}", raw_value)
                per_arm[i][key] = _robot_value(ctx, path, key, what, v)
        for i, vals in enumerate(per_arm):
            ml2 = vals["mass"] * vals["com_length"] * vals["com_length"]  # (** raises on overflow)
            if below_point_mass(vals["link_inertia"], ml2):
                raw_value = t.get("link_inertia")
                path = f"agent.link_inertia[{i}]" if isinstance(raw_value, list) else "agent.link_inertia"
                which = f" for arm {i + 1}" if any(isinstance(t.get(k), list) for k in ("mass", "com_length")) else ""
                ctx.expect(
                    path,
                    f"a link inertia about the joint axis of at least M L^2 = {ml2:g} kg m^2{which} "
                    f"(to a relative {INERTIA_RTOL:g}, for rounding; it includes the link's own M L^2)",
                    raw_value[i] if isinstance(raw_value, list) else raw_value,
                )
        arms = tuple(RobotParams(**vals) for vals in per_arm)
        model["params"] = arms[0]
        model["arms"] = arms if any(isinstance(t.get(key), list) for key in ROBOT_PARAMS) else None
        model["torque_limit"] = None
        if "torque_limit" in t:
            model["torque_limit"] = ctx.positive("agent.torque_limit", t.get("torque_limit"), "a positive torque [N m]")
        return kind, n, 4, model
    if kind == "lti":
        A = t.get("A")
        if not (isinstance(A, list) and A and all(isinstance(r, list) and len(r) == len(A) for r in A)):
            ctx.expect("agent.A", "a square m x m array (the agent's A)", A)
        m = len(A)
        if not 2 <= m <= MAX_ORDER:
            ctx.expect("agent.A", f"agent order m in 2..{MAX_ORDER}", A)
        if "order" in t and t.get("order") != m:
            ctx.expect("agent.order", f"{m}, the size of agent.A", t.get("order"))
        model["A"] = ctx.matrix("agent.A", A, m, m, "the agent's A")
        model["B"] = ctx.vector("agent.B", t.get("B"), m, f"the single input column B, agent order m = {m}")
        Wc = controllability_matrix(model["A"], model["B"])
        if not np.all(np.isfinite(Wc)):
            ctx.error("agent.A", "expected A and B small enough that [B, AB, ..., A^{m-1} B] is finite, found overflow")
        return kind, n, m, model
    m = ctx.integer("agent.order", t.get("order"), f"the agent order m, an integer 2..{MAX_ORDER}", lo=2, hi=MAX_ORDER)
    return kind, n, m, model


def _read_models(ctx: Ctx, t: Table, n: int) -> dict:
    """``params``, ``arms`` and ``models`` of arms read from MJCF files (``[agent] model``), paths
    relative to the scenario file; the parameters come from the compiled models."""
    gravity = _robot_value(ctx, "agent.gravity", "gravity", ROBOT_PARAMS["gravity"], t.get("gravity"))
    raw = t.get("model")
    listed = isinstance(raw, list)
    what = f"an MJCF file of one arm, or a list of one per arm (N = {n})"
    if listed and len(raw) != n:
        ctx.expect("agent.model", what, raw)
    here = Path(ctx.file).parent if not ctx.file.startswith("<") else Path.cwd()
    read: dict[str, ArmModel] = {}
    models = []
    for i in range(n):
        path, v = (f"agent.model[{i}]", raw[i]) if listed else ("agent.model", raw)
        if not isinstance(v, str) or not v:
            ctx.expect(path, what, v)
        if v not in read:
            try:
                read[v] = read_arm_model(here / v, gravity)
            except ArmModelError as e:
                ctx.error(path, str(e))
        models.append(read[v])
    arms = tuple(a.params for a in models)
    return {"params": arms[0], "arms": arms if len(set(arms)) > 1 else None, "models": tuple(models)}


def _robot_value(ctx: Ctx, path: str, key: str, what: str, v: Any) -> float:
    """One arm's value of ``[agent].key``: positive (gravity: >= 0), an inertia above MuJoCo's floor."""
    x = ctx.number(path, v, what)
    if (x < 0) if key == "gravity" else (x <= 0):
        ctx.expect(path, f"{what}, " + (">= 0" if key == "gravity" else "> 0"), v)
    if key in ("rotor_inertia", "link_inertia") and x < MIN_INERTIA:
        ctx.expect(
            path,
            f"{what}, at least {MIN_INERTIA:g} (MuJoCo warns INERTIA when a pivot of "
            "its mass matrix, which is this inertia up to rounding, falls below mjMINVAL = 1e-15)",
            v,
        )
    return x


def _read_roots(ctx: Ctx, path: str, v: Any, count: int) -> np.ndarray:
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
            ctx.error(
                path,
                f"expected complex roots in conjugate pairs (real coefficients), found "
                f"[{z.real:g}, {z.imag:g}] without [{z.real:g}, {-z.imag:g}]",
            )
    a = coefficients_from_roots(out)
    if not np.all(np.isfinite(a)):
        ctx.error(path, "expected roots small enough that the polynomial's coefficients are finite, found overflow")
    return a


def read_gains(ctx: Ctx, raw: Any, kind: str, m: int) -> ChainGains | DiscreteGains:
    coeff = "b" if kind == "discrete" else "a"
    t = Table(
        ctx, raw, "gains", (), (coeff, "roots"), {("a" if coeff == "b" else "b"): f"kind {kind!r} has gains {coeff!r}"}
    )
    if (coeff in t) == ("roots" in t):
        ctx.error(
            "gains",
            f"expected exactly one of {coeff!r} (coefficients) or 'roots', found "
            + ("both" if coeff in t else "neither"),
        )
    if coeff in t:
        values = ctx.vector(
            f"gains.{coeff}", t.get(coeff), m - 1, f"{coeff}_1 .. {coeff}_{m - 1}, m - 1 for agent order m = {m}"
        )
    else:
        values = _read_roots(ctx, "gains.roots", t.get("roots"), m - 1)
    return DiscreteGains(values) if kind == "discrete" else ChainGains(values)


def read_observer(ctx: Ctx, raw: Any, kind: str, m: int, A: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    if raw is None:
        if kind in ("lti", "discrete"):
            ctx.error(
                "observer",
                f"missing: kind {kind!r} needs a table [observer] with C and " + ("K6" if kind == "discrete" else "K3"),
            )
        return None
    if kind == "robot":
        return _read_robot_observer(ctx, raw)
    gain = "K6" if kind == "discrete" else "K3"
    t = Table(ctx, raw, "observer", ("C", gain), (), {("K3" if gain == "K6" else "K6"): f"kind {kind!r} has {gain!r}"})
    C = ctx.vector("observer.C", t.get("C"), m, f"the output row C, agent order m = {m}")
    K = ctx.vector(f"observer.{gain}", t.get(gain), m, f"the observer gain column, agent order m = {m}")
    if not np.all(np.isfinite(A + np.outer(K, C))):
        ctx.error(f"observer.{gain}", f"expected A + {gain} C to be finite, found overflow")
    return C, K


def _read_robot_observer(ctx: Ctx, raw: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(C, K3)`` of the arms' observer: C = e1 (the link angle), K3 given or placed by its roots."""
    t = Table(
        ctx,
        raw,
        "observer",
        (),
        ("K3", "roots"),
        {"C": "the arms measure their link angle: C = (1, 0, 0, 0) is fixed"},
    )
    if ("K3" in t) == ("roots" in t):
        ctx.error(
            "observer",
            "expected exactly one of 'K3' (the gain) or 'roots' (the poles of A + K3 C), found "
            + ("both" if "K3" in t else "neither"),
        )
    A, C = chain_matrices(4)[0], np.eye(4)[0]
    if "K3" in t:
        K3 = ctx.vector("observer.K3", t.get("K3"), 4, "the observer gain column of the arm's order-4 chain")
    else:
        poles = t.get("roots")
        if not isinstance(poles, list) or len(poles) != 4:
            ctx.expect("observer.roots", "a list of 4 poles of A + K3 C, each a number or [re, im]", poles)
        # A + K3 C with A the shift and C = e1 has characteristic polynomial s^4 - K3_1 s^3 - ... - K3_4.
        K3 = -_read_roots(ctx, "observer.roots", poles, 4)[::-1]
    if not np.all(np.isfinite(A + np.outer(K3, C))):
        ctx.error("observer.K3", "expected A + K3 C to be finite, found overflow")
    return C, K3


def read_effect(ctx: Ctx, raw: Any, section: str):
    """One of ``[sensing]``, ``[controller]``, ``[network]``, ``[plant]`` (robot scenarios) as its dataclass."""
    cls = EFFECT_SECTIONS[section]
    t = Table(ctx, raw, section, (), tuple(f.name for f in fields(cls)))
    values = {}
    for f in fields(cls):
        if f.name not in t:
            continue
        v, path = t.get(f.name), f"{section}.{f.name}"
        integer = isinstance(f.default, int)
        if path == "controller.python":  # a user controller: imported now, so that a bad one stops the load
            v = _user_controller(ctx, v, t.get("params", {}) if "params" in t else {})
        elif path == "controller.params":
            if not isinstance(v, dict):
                ctx.expect(path, "a table of keyword arguments for the controller, e.g. {threshold = 0.01}", v)
        elif isinstance(f.default, str):
            ctx.string(path, v)
        elif isinstance(v, bool) or not isinstance(v, int if integer else (int, float)):
            ctx.expect(path, "an integer" if integer else "a number", v)
        values[f.name] = v
    try:
        return cls(**values)
    except EffectError as e:
        ctx.error(e.field, e.reason)


def _user_controller(ctx: Ctx, spec: Any, params: Any) -> str:
    """``controller.python`` resolved against the scenario file's folder, its class imported and built once."""
    from pathlib import Path

    from mjconsensus.scenarios.user_code import UserCodeError, make_controller, resolve_spec

    ctx.string("controller.python", spec)
    file = Path(ctx.file)
    try:
        resolved = resolve_spec(spec, file.parent if file.is_file() else Path.cwd())
        if isinstance(params, dict):
            make_controller(resolved, params)
    except UserCodeError as e:
        ctx.error("controller.python", str(e))
    return resolved


DENSE_WORK_MATRICES = 3  # the peak of loading besides the graphs: 2.1 more N x N matrices (measured), and a margin


def graphs_memory(n: int, count: int) -> int:
    """Bytes that loading ``count`` graphs on ``n`` agents needs at its peak: each graph is a dense
    ``n x n`` float64 weight matrix, and the checks (Laplacians, unions) work in about
    :data:`DENSE_WORK_MATRICES` more of them."""
    return (count + DENSE_WORK_MATRICES) * n * n * 8


_SURELY_FITS = 1 << 20  # bytes: a sliver of what Python and numpy already hold here (tens of MiB)


def read_graphs(ctx: Ctx, raw: Any, n: int) -> tuple[Digraph, ...]:
    """The graphs in ``sigma``'s numbering, as :class:`~mjconsensus.theory.graphs.Digraph` objects:
    each table is one graph, or a generated family of ``split`` (:mod:`mjconsensus.theory.families`).

    Their memory (:func:`graphs_memory`) is checked against what this process may use
    (:func:`~mjconsensus._util.sysmem.memory_limit`) before any matrix is allocated.
    """
    if not isinstance(raw, list) or not raw or not all(isinstance(g, dict) for g in raw):
        ctx.expect(
            "graphs",
            "one or more [[graphs]] tables, each with edges = [[receiver, sender], ...] or generate = 'ring', "
            "'star' or 'random'",
            raw,
        )
    count = sum(_tables_graphs(g) for g in raw)
    need = graphs_memory(n, count)
    limit = memory_limit() if need > _SURELY_FITS else None  # reading the limit costs more than small graphs
    if limit is not None and need > limit:
        ctx.error(
            "graphs",
            f"expected graphs that fit in memory: {count} graphs on {n} agents are dense {n} x {n} "
            f"weight matrices, about {format_bytes(need)} while loading, more than the {format_bytes(limit)} "
            "this process may use; use fewer agents or fewer graphs",
        )
    out: list[Digraph] = []
    for k, g in enumerate(raw):
        path = f"graphs[{k}]"
        if "generate" in g:
            out += _read_family(ctx, g, path, n, first=len(out))
            continue
        t = Table(ctx, g, path, ("edges",), ("name",), _FAMILY_ONLY)
        name = ctx.string(f"{path}.name", t.get("name")) if "name" in t else f"G{len(out) + 1}"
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
                ctx.error(
                    p,
                    f"expected an edge between two different agents, found a self-loop on agent {i} "
                    "(the paper's graphs have none)",
                )
            weight = 1.0
            if len(edge) == 3:
                weight = ctx.number(f"{p}[2]", edge[2], "a positive weight")
                if weight <= 0:
                    ctx.expect(f"{p}[2]", "a positive weight", edge[2])
            if (i, j) in seen:
                ctx.error(
                    p, f"duplicate edge {i}<-{j} (also {path}.edges[{seen[i, j]}]); give one edge with the total weight"
                )
            seen[i, j] = e
            w[i - 1, j - 1] = weight
        out.append(Digraph(w, name=name))
    return tuple(out)


def blame_dt(ctx: Ctx, path: str, what: str, v: Any, dt: float) -> None:
    """If ``dt`` was overridden (``--dt``) and the file's own ``path`` was not, the new dt is what
    is wrong: the error names dt (and its option), not the file's field."""
    if "dt" in ctx.overridden and not ctx._touched(path):
        what = what.removeprefix("a ").removeprefix("an ")
        ctx.error("dt", f"dt = {dt:g} s does not divide the scenario's {what} of {describe_value(v)} s ({path})")


def _tables_graphs(g: dict) -> int:
    """How many graphs a ``[[graphs]]`` table makes (a family's ``split``), for the memory check."""
    split = g.get("split", 1) if "generate" in g else 1
    return split if isinstance(split, int) and not isinstance(split, bool) and split >= 1 else 1


_FAMILY_FIELDS = {"ring": (), "star": (), "random": ("seed", "edges_per_agent")}
_FAMILY_ONLY = {
    "split": "'split' belongs to a generated family (generate = 'ring', 'star' or 'random')",
    "weight": "'weight' belongs to a generated family; an edge gives its weight as [receiver, sender, weight]",
    "seed": "'seed' belongs to a generated family with generate = 'random'",
    "edges_per_agent": "'edges_per_agent' belongs to a generated family with generate = 'random'",
}


def _read_family(ctx: Ctx, g: dict, path: str, n: int, *, first: int) -> list[Digraph]:
    """A generated family (:mod:`mjconsensus.theory.families`): ``split`` graphs for the N agents."""
    kind = ctx.string(f"{path}.generate", g["generate"], FAMILIES)
    hints = {"edges": "a generated family has no edges: give either edges or generate"}
    for other, only in _FAMILY_FIELDS.items():
        for f in only:
            if f not in _FAMILY_FIELDS[kind]:
                hints[f] = f"{f!r} applies to generate = {other!r} only, this is {kind!r}"
    t = Table(
        ctx,
        g,
        path,
        ("generate", *(("seed",) if kind == "random" else ())),
        ("name", "split", "weight", *(("edges_per_agent",) if kind == "random" else ())),
        hints,
    )
    seed, per = None, 1
    if kind == "random":
        seed = ctx.integer(f"{path}.seed", t.get("seed"), "a non-negative integer seed", lo=0)
        if n < 2:
            ctx.error(
                f"{path}.generate",
                "expected at least 2 agents for random graphs (each receives from another), found N = 1",
            )
        if "edges_per_agent" in t:
            per = ctx.integer(
                f"{path}.edges_per_agent",
                t.get("edges_per_agent"),
                f"a whole number 1..{n - 1} of distinct agents each agent receives from (N = {n} agents)",
                lo=1,
                hi=n - 1,
            )
    n_edges = {"ring": n if n > 1 else 0, "star": n - 1, "random": n * per}[kind]
    split = 1
    if "split" in t:
        split = ctx.integer(
            f"{path}.split",
            t.get("split"),
            f"a whole number 1..{max(1, n_edges)} of graphs to deal the edges into (no graph left empty: "
            f"this family has {n_edges} edges for N = {n} agents)",
            lo=1,
            hi=max(1, n_edges),
        )
    weight = 1.0
    if "weight" in t:
        weight = ctx.positive(f"{path}.weight", t.get("weight"), "a positive weight for every edge")
    if "name" in t:
        base = ctx.string(f"{path}.name", t.get("name"))
        names = [base] if split == 1 else [f"{base} {j + 1}" for j in range(split)]
    else:
        names = [f"G{first + j + 1}" for j in range(split)]
    return list(family(kind, n, split=split, edges_per_agent=per, seed=seed, weight=weight, names=names))


def _off_grid(ctx: Ctx, path: str, what: str, v: Any, dt: float, discrete: bool, name: str = "dt"):
    if name == "dt" and not discrete:
        blame_dt(ctx, path, what, v, dt)
    grid = "a whole number of steps" if discrete else f"a multiple of {name} = {dt:g} s"
    ctx.error(
        path, f"expected {what} on the step grid (switches must fall on a step), found {describe_value(v)}, not {grid}"
    )


def _read_time(
    ctx: Ctx, path: str, v: Any, dt: float, discrete: bool, what: str, *, minimum: float | None = None, grid: str = "dt"
):
    """A positive time span (seconds, or whole steps in discrete time) on the ``dt`` grid, at least ``minimum``."""
    unit = "steps" if discrete else "s"
    x = ctx.number(path, v, f"{what} [{unit}]")
    lo = dt if minimum is None else max(dt, minimum)
    if x < lo - STEP_TOL * dt:
        if grid == "dt" and not discrete and (minimum is None or minimum <= dt):
            blame_dt(ctx, path, what, v, dt)  # --dt longer than the file's dwell
        why = f"one {grid}" if minimum is None or minimum <= dt else "the minimum dwell time, Assumption 1"
        ctx.expect(path, f"{what} of at least {lo:g} {unit} ({why})", v)
    if x / dt > MAX_STEPS:
        ctx.expect(path, f"{what} of at most {MAX_STEPS:.0e} steps of {grid}", v)
    if not multiple_of(x, dt):
        _off_grid(ctx, path, what, v, dt, discrete, grid)
    return int(round(x)) if discrete else x


def _graph_number(ctx: Ctx, path: str, v: Any, p: int) -> int:
    return ctx.integer(path, v, f"a graph number 1..{p} (the [[graphs]] tables in order, as in sigma(t))", 1, p) - 1


def read_schedule(
    ctx: Ctx, raw: Any, graphs, dt: float, duration: float, discrete: bool, *, file_dt: Any = None
) -> Schedule:
    """``file_dt``: the file's own dt when --dt overrides it (a random schedule's default quantum)."""
    if not isinstance(raw, dict):
        ctx.expect("schedule", "a table [schedule] with kind = 'periodic', 'explicit' or 'random'", raw)
    if "kind" not in raw:
        ctx.error("schedule.kind", "missing: a required field, expected 'periodic', 'explicit' or 'random'")
    kind = ctx.string("schedule.kind", raw["kind"], ("periodic", "explicit", "random"))
    p = len(graphs)
    fields = {
        "periodic": (("dwell",), ("order", "min_dwell")),
        "explicit": (("switches",), ("min_dwell",)),
        "random": (("seed", "min_dwell", "max_dwell"), ("quantum",)),
    }[kind]
    t = Table(ctx, raw, "schedule", ("kind", *fields[0]), fields[1])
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
        times: list[float] = []
        idx: list[int] = []
        for k, s in enumerate(sw):
            path = f"schedule.switches[{k}]"
            if not isinstance(s, list) or len(s) != 2:
                ctx.expect(path, f"a pair [time {unit}, graph number]", s)
            tk = ctx.number(f"{path}[0]", s[0], f"a switch time [{unit}]")
            if k == 0 and tk != 0:
                ctx.expect(f"{path}[0]", "0 (the first switch starts the run)", s[0])
            if not multiple_of(tk, dt):
                _off_grid(ctx, f"{path}[0]", "a switch time", s[0], dt, discrete)
            if k and tk <= times[-1]:
                ctx.expect(f"{path}[0]", f"a time later than the previous switch at {times[-1]:g} {unit}", s[0])
            if k and min_dwell is not None and tk - times[-1] < min_dwell - STEP_TOL * dt:
                ctx.error(
                    f"{path}[0]",
                    f"expected a dwell of at least min_dwell = {min_dwell:g} {unit} (Assumption 1), "
                    f"found {tk - times[-1]:g} {unit} since the switch at {times[-1]:g} {unit}",
                )
            if tk >= duration and "duration" not in ctx.overridden:  # a shortened run may stop before a switch
                ctx.expect(
                    f"{path}[0]", f"a switch time before the end of the run (duration = {duration:g} {unit})", s[0]
                )
            times.append(int(round(tk)) if discrete else tk)
            idx.append(_graph_number(ctx, f"{path}[1]", s[1], p))
        return ExplicitSchedule(graphs, tuple(times), tuple(idx), 0.0 if min_dwell is None else min_dwell)
    seed = ctx.integer("schedule.seed", t.get("seed"), "a non-negative integer seed", lo=0)
    quantum, grid = dt, "dt"
    if "quantum" in t:
        quantum = _read_time(ctx, "schedule.quantum", t.get("quantum"), dt, discrete, "a dwell quantum")
        grid = "quantum"
    elif file_dt is not None:  # dt overridden: the quantum stays the file's dt, and must be on the new grid
        quantum = _read_time(
            ctx, "schedule.quantum (not given: the file's dt)", file_dt, dt, discrete, "a dwell quantum"
        )
        grid = "the file's dt"
    lo = _read_time(ctx, "schedule.min_dwell", t.get("min_dwell"), quantum, discrete, "a minimum dwell time", grid=grid)
    hi = ctx.number("schedule.max_dwell", t.get("max_dwell"), f"a maximum dwell time [{unit}]")
    if hi / quantum > MAX_STEPS:
        ctx.expect(
            "schedule.max_dwell",
            f"a maximum dwell time of at most {MAX_STEPS:.0e} steps of {grid} = {quantum:g} {unit}",
            t.get("max_dwell"),
        )
    if hi < lo:
        ctx.expect("schedule.max_dwell", f"a maximum dwell time >= min_dwell = {lo:g} {unit}", t.get("max_dwell"))
    groups = source_groups(union(graphs).weights)
    if len(groups) != 1:
        shown = [
            "{" + ", ".join(map(str, (i + 1 for i in g[:10]))) + (", ..." if len(g) > 10 else "") + "}"
            for g in groups[:5]
        ]
        text = " and ".join(shown) + (f" and {len(groups) - 5} more groups" if len(groups) > 5 else "")
        ctx.error(
            "schedule",
            "expected graphs whose union has a root (a random schedule visits them all; without a "
            f"root UJQSC cannot hold and no random schedule is built, even with --allow-unproven), found agent "
            f"groups {text} that each receive from no one outside themselves",
        )
    return RandomSchedule(graphs, seed, lo, hi, quantum)


def _initial_entries(kind: str, observer: bool) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Required and optional state entries, in the order random draws are made."""
    if kind == "robot":
        return ("q_link", "q_rotor"), ("dq_link", "dq_rotor")
    estimate = {"chain": "s", "lti": "s", "discrete": "z"}[kind]
    return ("x",), ((estimate,) if observer else ())


def read_initial(
    ctx: Ctx, raw: Any, kind: str, n: int, m: int, observer: bool
) -> tuple[dict[str, np.ndarray], int | None]:
    required, optional = _initial_entries(kind, observer)
    hints = {
        "s": "'s' (initial estimates) needs an observer: add [observer] with C and K3",
        "z": "'z' applies to kind 'discrete' only",
        "x": "kind 'robot' has q_link, q_rotor, dq_link, dq_rotor",
        "estimate": "'estimate' (the observers' initial estimates) needs an observer: "
        '[sensing] measure = "link_angle" and [observer]',
    }
    if kind == "robot":
        hints["s"] = "kind 'robot' calls the observers' initial estimates 'estimate'"
    robot_estimate = ("estimate",) if kind == "robot" and observer else ()
    t = Table(ctx, raw, "initial", required, (*optional, *robot_estimate, "seed", "range"), hints)
    order = ("q_link", "dq_link", "q_rotor", "dq_rotor") if kind == "robot" else (*required, *optional)
    random_keys = [k for k in order if t.get(k) == "random"]
    seed = None
    if "seed" in t:
        seed = ctx.integer("initial.seed", t.get("seed"), "a non-negative integer seed", lo=0)
    if random_keys and seed is None:
        ctx.error("initial.seed", f'missing: entries {", ".join(random_keys)} are "random", expected a seed for them')
    if "initial.seed" in ctx.overridden and not random_keys:
        ctx.error("initial.seed", 'expected an initial state with "random" entries for a seed to apply, found none')
    what = f"one per agent, N = {n} [rad or rad/s]" if kind == "robot" else f"N = {n} agents by order m = {m}"
    for key in order:  # a misspelt "random" is reported at its entry, before the range is judged
        v = t.get(key)
        if isinstance(v, str) and v != "random":
            expected = f'{what}, or "random"' + (", in lower case" if v.lower() == "random" else "")
            if kind == "robot":
                ctx.vector(f"initial.{key}", v, n, expected)  # raises: a string is not a list
            ctx.matrix(f"initial.{key}", v, n, m, expected)
    lo = hi = None
    if random_keys:
        r = t.get("range")
        if not (isinstance(r, list) and len(r) == 2):
            ctx.expect("initial.range", 'a pair [low, high] for the "random" entries', MISSING if r is None else r)
        lo, hi = (ctx.number(f"initial.range[{i}]", r[i]) for i in (0, 1))
        if not lo < hi:
            ctx.error("initial.range", f"expected low < high, found [{lo:g}, {hi:g}]")
        if not np.isfinite(hi - lo):
            ctx.error(
                "initial.range",
                f"expected a range whose width high - low is finite (the draws are uniform in "
                f"it), found [{lo:g}, {hi:g}]",
            )
    elif "range" in t:
        ctx.error("initial.range", 'expected no range: no entry is "random"')
    rng = np.random.default_rng(seed) if random_keys else None
    out: dict[str, np.ndarray] = {}
    for key in order:
        path, v = f"initial.{key}", t.get(key)
        shape = (n,) if kind == "robot" else (n, m)
        if v is None:
            out[key] = np.zeros(shape)
        elif v == "random":
            assert rng is not None and lo is not None and hi is not None  # set above for random entries
            out[key] = rng.uniform(lo, hi, size=shape)
        elif kind == "robot":
            out[key] = ctx.vector(path, v, n, f'{what}, or "random"')
        else:
            out[key] = ctx.matrix(path, v, n, m, f'{what}, or "random"')
    if "estimate" in t:
        out["estimate"] = ctx.matrix(
            "initial.estimate", t.get("estimate"), n, 4, "the observers' initial estimates s_i, N rows of 4"
        )
    return out, seed


def read_outputs(ctx: Ctx, raw: Any) -> dict[str, str]:
    if raw is None:
        return {}
    t = Table(ctx, raw, "outputs", (), OUTPUT_KEYS)
    out = {}
    for key in OUTPUT_KEYS:
        if key in t:
            v = ctx.string(f"outputs.{key}", t.get(key))
            if not v.strip():
                ctx.expect(f"outputs.{key}", "a non-empty path", v)
            if names_directory(v):
                ctx.expect(f"outputs.{key}", "a file name (a path ending in '/' names a folder)", v)
            out[key] = v
    return out
