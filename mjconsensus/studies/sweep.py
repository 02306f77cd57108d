"""Sweep files: a base scenario and the fields that vary, expanded into validated cases.

A sweep file (TOML, docs/sweeps.md)::

    base = "example1"             # a shipped name, or a scenario file (relative to this file)
    allow_unproven = false        # optional: run cases whose theorem conditions fail
    [set]                         # optional: fields set in every case
    duration = 30.0
    [grid]                        # optional: the product of these lists
    "schedule.dwell" = [0.05, 0.1, 0.2]
    [random]                      # optional: `count` draws with `seed`, crossed with the grid
    count = 20
    seed = 7
    "initial.seed" = { integers = [1, 1000000] }

Fields are the dotted names of the scenario file (``graphs[0].seed``; quoted or not). Random
axes draw from ``integers = [lo, hi]`` (both ends included), ``uniform = [lo, hi]``,
``loguniform = [lo, hi]`` or ``choice = [v, ...]``; one generator
``numpy.random.default_rng(seed)`` makes ``count`` draws, each axis in file order within a
draw, and every grid point runs the same draws. Cases are numbered from 0: grid points in
order (the last axis fastest), the draws within each.

Every case is validated here, before anything runs (the loader once per distinct value of
each group of axes, :func:`_expand`); one that fails refuses the whole sweep with a one-line
:class:`SweepError` naming the sweep file, the case, its values and the scenario field. A
case's id is a hash of the mjconsensus version, the resolved scenario
(:func:`~mjconsensus.scenarios.writer.dumps`; each varying group's, when the axes span several)
and its field values: the same file gives the same ids on any machine, and ``--resume`` finds
what is done by them.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import sys
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjconsensus._util.args import expect, expect_mapping, expect_path
from mjconsensus._util.progress import count_bar
from mjconsensus.scenarios.conditions import ConditionFailure, check_conditions
from mjconsensus.scenarios.fields import ROBOT_PARAMS, Ctx, ScenarioError, Table
from mjconsensus.scenarios.loader import from_document, read_input, scenario_file, shipped, with_overrides
from mjconsensus.scenarios.types import Scenario
from mjconsensus.scenarios.writer import dumps
from mjconsensus.simulation.limits import (
    MAX_CASES,
    LimitExceeded,
    check_axis_size,
    check_case_count,
    check_scenario_loads,
)
from mjconsensus.simulation.runner import default_engine

__all__ = [
    "SweepError",
    "Case",
    "Sweep",
    "load_sweep",
    "loads_sweep",
    "case_scenario",
    "canonical",
    "package_version",
    "DISTRIBUTIONS",
    "MAX_CASES",
]

DISTRIBUTIONS = ("integers", "uniform", "loguniform", "choice")


class SweepError(ScenarioError):
    """A bad sweep file or a case that does not validate (one line; exit status 2 on the command line)."""


class _Ctx(Ctx):
    """The scenario readers' messages, raised as :class:`SweepError`."""

    def error(self, path: str | None, reason: str):
        raise SweepError(reason, file=self.file, field=path)


def canonical(value: Any) -> str:
    """The JSON text of a field value, keys sorted: what case ids hash and non-scalar columns hold."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Case:
    """One scenario variant.

    Attributes:
      index: its number in the sweep, from 0.
      values: the axes' values (axis name -> value), in axis order.
      fields: everything set in the base scenario: ``[set]`` and the values.
      case_id: 16 hex digits (see the module docstring).
      engine: the engine it runs on (the scenario's own, else MuJoCo for robot arms).
      seeds: ``initial``, ``schedule`` (None where not random) and ``graphs`` (the seeds of the
        random graph families, in order).
    """

    index: int
    values: dict[str, Any]
    fields: dict[str, Any]
    case_id: str
    engine: str
    seeds: dict[str, Any]

    def describe(self) -> str:
        """``agent.count = 5, schedule.dwell = 0.1`` (or ``no axes``)."""
        return ", ".join(f"{k} = {canonical(v)}" for k, v in self.values.items()) or "no axes"


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file with its cases, all validated.

    Attributes:
      file: the sweep file's label (its path) for messages.
      text: the sweep file's text (kept in the results' metadata).
      base: ``base`` as written; base_file: the scenario file it names; base_text: its text.
      base_label: what messages call the base: a shipped scenario's name (not its path inside
        the installed package), else ``base_file``.
      allow_unproven: run cases whose theorem conditions fail (their ``unproven`` is recorded).
      grid_axes, random_axes: axis names in file order; axes: both, grid first.
      cases: every case, in order.
    """

    file: str
    text: str
    base: str
    base_file: str
    base_text: str
    allow_unproven: bool
    grid_axes: tuple[str, ...]
    random_axes: tuple[str, ...]
    cases: tuple[Case, ...]

    @property
    def axes(self) -> tuple[str, ...]:
        return self.grid_axes + self.random_axes

    @property
    def base_name(self) -> str:
        return Path(self.base_file).stem

    @property
    def base_label(self) -> str:
        return self.base if shipped().get(self.base) == Path(self.base_file) else self.base_file


def load_sweep(path: str | Path, *, fixed: Mapping[str, Any] | None = None, progress: bool | None = None) -> Sweep:
    """Read, expand and validate a sweep file (:class:`SweepError` on any problem).

    ``fixed``: fields set in every case on top of the file's ``[set]`` (``{"duration": 1.0}``
    for a quick run); a field that is an axis of the sweep is refused. ``progress``: a bar of
    the cases checked, on a terminal (None: when stderr and stdout are terminals), shown once
    checking has taken a second (large agent counts take seconds a case).
    """
    expect_path("load_sweep", "path", path, "the path of a sweep file (str or os.PathLike)")
    expect_mapping("load_sweep", "fixed", fixed, "a mapping of dotted field names to values, or None")
    path = Path(path)
    text = read_input(path, str(path), kind="sweep", error=SweepError, missing=SweepError)
    return loads_sweep(text, file=str(path), folder=path.parent, fixed=fixed, progress=progress)


def loads_sweep(
    text: str,
    *,
    file: str = "<sweep>",
    folder: str | Path = ".",
    fixed: Mapping[str, Any] | None = None,
    progress: bool | None = None,
) -> Sweep:
    """A sweep from TOML text; a relative ``base`` path is taken from ``folder``; ``fixed`` and
    ``progress`` as in :func:`load_sweep`."""
    expect("loads_sweep", "text", text, str, "str, the TOML text of a sweep file")
    expect_mapping("loads_sweep", "fixed", fixed, "a mapping of dotted field names to values, or None")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"TOML syntax error: {e}", file=file) from None
    ctx = _Ctx(file)
    top = Table(ctx, doc, "", ("base",), ("description", "allow_unproven", "set", "grid", "random"))
    if "description" in top:
        ctx.string("description", top.get("description"))
    base = ctx.string("base", top.get("base"))
    allow = top.get("allow_unproven", False)
    if not isinstance(allow, bool):
        ctx.expect("allow_unproven", "true or false", allow)
    given = dict(fixed or {})
    fields = {**_flat(ctx, "set", top.get("set", {})), **given}
    grid = _read_grid(ctx, top.get("grid", {}))
    count, seed, dists = _read_random(ctx, top.get("random"))
    for name in given:
        if name in grid or name in dists:
            raise SweepError(f"{name!r} is an axis of this sweep; it cannot also be fixed", file=file)
    for name in grid:
        if name in fields:
            ctx.error(f'grid["{name}"]', "expected each field in one of [set], [grid], [random], found it in [set] too")
    for name in dists:
        if name in fields or name in grid:
            where = "[set]" if name in fields else "[grid]"
            ctx.error(
                f'random["{name}"]', f"expected each field in one of [set], [grid], [random], found it in {where} too"
            )
    n_points = math.prod(len(v) for v in grid.values())
    total = n_points * (count if dists else 1)
    try:
        check_case_count("grid" if not dists else "random.count", total)
        check_scenario_loads("grid" if not dists else "random.count", *_loads(grid, dists, count))
    except LimitExceeded as e:
        ctx.error(e.field, e.reason)

    base_path = _base_file(ctx, base, Path(folder))
    base_label = base if shipped().get(base) == base_path else str(base_path)  # as the loader names it
    try:
        base_text = read_input(base_path, base_label)
    except ScenarioError as e:
        raise SweepError(str(e), file=file, field="base") from None
    try:
        base_doc = tomllib.loads(base_text)
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"{base_label}: TOML syntax error: {e}", file=file, field="base") from None

    draws = _draws(count, seed, dists) if dists else [{}]
    with count_bar(total, enabled=progress, desc="checking cases", delay=1.0) as tick:
        cases = _expand(file, grid, draws, fields, base_doc, base_label, allow, tick)
    return Sweep(file, text, base, str(base_path), base_text, allow, tuple(grid), tuple(dists), tuple(cases))


def case_scenario(
    base_doc: dict,
    base_label: str,
    fields: Mapping[str, Any],
    *,
    allow_unproven: bool,
    judge: Callable[[Scenario], list[ConditionFailure]] = check_conditions,
) -> Scenario:
    """The scenario of one case: the base document with ``fields`` set, validated (ScenarioError).

    ``base_label``: the base's name in messages (:attr:`Sweep.base_label`); its stem names the
    scenario. ``judge``: as in :func:`~mjconsensus.scenarios.loader.from_document`.
    """
    return from_document(
        base_doc,
        file=base_label,
        default_name=Path(base_label).stem,
        allow_unproven=allow_unproven,
        overrides=fields,
        judge=judge,
    )


def package_version() -> str:
    """mjconsensus's version (the package top is loaded before any of its modules; a layer may not import it)."""
    return sys.modules["mjconsensus"].__version__


# The loader's rules (and mc.check_conditions) as groups of scenario sections: no rule reads
# fields of two groups, except the sections in _READ_BY_INITIAL, which [initial] and [gains] read
# too (the agents' kind, number and order, whether an observer runs: the gains' size and the
# theorem that judges them): an axis there puts [initial] and [gains] in "model". Besides those,
# the gains are read by their own rules and the Hurwitz (Schur) judgement alone.
_LABELS = ("name", "description", "outputs")
_READ_BY_INITIAL = ("agent", "observer", "sensing")
_GROUPS = ("model", "gains", "initial", "labels")


def _section(field: str) -> str:
    """The top-level section of a dotted field name: ``graphs[0].seed`` -> ``graphs``."""
    return re.split(r"[.\[]", field, maxsplit=1)[0]


def _group_of(axes: tuple[str, ...]) -> dict[str, str]:
    """Each axis's group (see _GROUPS): a case's fields are valid when each group's are."""
    joined = any(_section(a) in _READ_BY_INITIAL for a in axes)
    out = {}
    for a in axes:
        section = _section(a)
        if section in _LABELS:
            out[a] = "labels"
        elif section in ("initial", "gains") and not joined:
            out[a] = section
        else:
            out[a] = "model"
    return out


# Fields that mc.check_conditions does not read (directly or through what they build): the
# start, the labels, the engine, the integrator and the arms' physical parameters.
_UNJUDGED_AGENT = (*ROBOT_PARAMS, "torque_limit")


def _conditions_read(field: str) -> bool:
    """Whether the theorem conditions may depend on ``field`` (the key of their cache holds those that may)."""
    section = _section(field)
    if section in ("initial", "engine", "integrator", *_LABELS):
        return False
    return not (section == "agent" and field.removeprefix("agent.") in _UNJUDGED_AGENT)


def _loads(grid: dict[str, list], dists: Mapping[str, Any], count: int) -> tuple[int, str]:
    """How many scenarios :func:`_expand` loads (the first case, then one per distinct value of each
    group of axes), and the largest group's axes with their sizes, for a message."""
    group_of = _group_of((*grid, *dists))
    loads, largest, what = 1, 0, ""
    for g in _GROUPS:
        sizes = [(a, len(vs)) for a, vs in grid.items() if group_of[a] == g]
        sizes += [("random.count", count)] if any(group_of[a] == g for a in dists) else []
        if not sizes:
            continue
        n = math.prod(k for _, k in sizes)
        loads += n
        if n > largest:
            names = " x ".join(a for a, _ in sizes)
            largest, what = n, f"{n} of the {g}: {names} = {' x '.join(str(k) for _, k in sizes)}"
    return loads, what


@dataclass(frozen=True)
class _Judged:
    """One load of the base with some fields set: its verdict, and what case ids and seeds take from it."""

    ok: bool
    text: str = ""  # dumps() of the scenario
    engine: str = ""
    seeds: tuple = (None, None, ())  # initial, schedule, graphs


def _expand(file, grid, draws, fields, base_doc, base_label, allow, tick) -> list[Case]:
    """Every case of the grid crossed with the draws, validated, in order (SweepError at the first bad one).

    The loader (with mc.check_conditions, its judge of the theorem conditions) runs once per
    distinct value of each group of axes (:func:`_group_of`), on the first case with that
    group's values swapped in, not once per case: a case is valid when each of its groups'
    loads is. A case that is not is loaded alone, so its message is the loader's for it.
    A case's id hashes the version, each varying group's resolved scenario (with one group,
    the case's own) and the case's fields.
    """
    axes = (*grid, *draws[0])
    group_of = _group_of(axes)
    groups = [g for g in _GROUPS if g in group_of.values()]
    names = list(grid)
    # A group's key: the indices of its grid values, and the draw's number if it has random axes.
    grid_at = {g: [k for k, a in enumerate(names) if group_of[a] == g] for g in groups}
    drawn = {g: any(group_of[a] == g for a in draws[0]) for g in groups}
    first = {**{a: vs[0] for a, vs in grid.items()}, **draws[0]}
    # canonical(case fields) from the pieces of each field's text, in sorted order (as json.dumps sorts).
    order = sorted({*fields, *axes})
    slot = {name: k for k, name in enumerate(order)}
    template = [f"{json.dumps(n)}:{canonical(fields[n])}" if n in fields else "" for n in order]
    grid_pieces = [[f"{json.dumps(a)}:{canonical(v)}" for v in grid[a]] for a in names]
    grid_slots = [slot[a] for a in names]
    draw_pieces = [[(slot[a], f"{json.dumps(a)}:{canonical(v)}") for a, v in draw.items()] for draw in draws]
    version = package_version()
    judged: dict[tuple, _Judged] = {}

    conditions: dict[str, list[ConditionFailure]] = {}

    def judge(values: dict[str, Any]) -> _Judged:
        every = {**fields, **values}
        key = canonical({f: v for f, v in every.items() if _conditions_read(f)})

        def judged_once(sc: Scenario) -> list[ConditionFailure]:  # what mc.check_conditions says, once a key
            if key not in conditions:
                conditions[key] = check_conditions(sc)
            return list(conditions[key])

        try:
            sc = case_scenario(base_doc, base_label, every, allow_unproven=allow, judge=judged_once)
        except ScenarioError:
            return _Judged(False)
        seeds = (sc.seed, getattr(sc.schedule, "seed", None), tuple(_graph_seeds(base_doc, every, base_label)))
        return _Judged(True, dumps(sc, failures=conditions[key]), default_engine(sc), seeds)

    base_case = judge(first)
    cases: list[Case] = []
    seen: dict[str, int] = {}
    for point in itertools.product(*(range(len(vs)) for vs in grid.values())):
        point_values = {a: grid[a][i] for a, i in zip(names, point)}
        pieces = template.copy()
        for k, i in enumerate(point):
            pieces[grid_slots[k]] = grid_pieces[k][i]
        for d, draw in enumerate(draws):
            values = {**point_values, **draw}
            index = len(cases)
            verdicts = []
            for g in groups:
                key = (g, *(point[k] for k in grid_at[g]), d if drawn[g] else -1)
                verdict = judged.get(key)
                if verdict is None:
                    verdict = judged[key] = judge({a: values[a] if group_of[a] == g else first[a] for a in axes})
                verdicts.append(verdict)
            case_fields = {**fields, **values}
            if base_case.ok and all(v.ok for v in verdicts):
                for k, piece in draw_pieces[d]:
                    pieces[k] = piece
                model = verdicts[groups.index("model")] if "model" in groups else base_case
                initial = verdicts[groups.index("initial")] if "initial" in groups else model
                texts = [v.text for v in verdicts] or [base_case.text]
                fields_text = "{" + ",".join(pieces) + "}"
                digest = hashlib.sha256("\n".join((version, *texts, fields_text)).encode()).hexdigest()[:16]
                seeds = {"initial": initial.seeds[0], "schedule": model.seeds[1], "graphs": list(model.seeds[2])}
                case = Case(index, values, case_fields, digest, model.engine, seeds)
            else:
                case = _build_case(file, index, values, case_fields, base_doc, base_label, allow, version)
            if case.case_id in seen:
                raise SweepError(
                    f"case {case.index} ({case.describe()}) repeats case {seen[case.case_id]}: expected every "
                    "case to differ (random draws that coincide: widen the range, draw fewer, or list the values "
                    "in [grid])",
                    file=file,
                )
            seen[case.case_id] = case.index
            cases.append(case)
            tick(0)
    return cases


def _build_case(file, index, values, fields, base_doc, base_label, allow, version) -> Case:
    """One case loaded alone: the loader's message for it if it fails (a SweepError naming the case)."""
    describe = ", ".join(f"{k} = {canonical(v)}" for k, v in values.items()) or "no axes"
    try:
        sc = case_scenario(base_doc, base_label, fields, allow_unproven=allow)
    except ScenarioError as e:
        raise SweepError(f"case {index} ({describe}): {e}", file=file) from None
    digest = hashlib.sha256("\n".join((version, dumps(sc), canonical(fields))).encode()).hexdigest()[:16]
    seeds = {
        "initial": sc.seed,
        "schedule": getattr(sc.schedule, "seed", None),
        "graphs": _graph_seeds(base_doc, fields, base_label),
    }
    return Case(index, values, fields, digest, default_engine(sc), seeds)


def _graph_seeds(base_doc: dict, fields: Mapping[str, Any], base_label: str) -> list:
    """The seeds of the random graph families of the base with ``fields`` set, in order."""
    graphs = {"graphs": base_doc.get("graphs", [])}  # the section alone: the rest is not read
    doc = with_overrides(graphs, {f: v for f, v in fields.items() if _section(f) == "graphs"}, file=base_label)
    return [g["seed"] for g in doc.get("graphs", []) if isinstance(g, dict) and g.get("generate") == "random"]


def _base_file(ctx: Ctx, base: str, folder: Path) -> Path:
    candidate = folder / base
    if base.endswith(".toml") and not candidate.is_file():
        ctx.error(
            "base", f"scenario file not found: {candidate} (a relative path is taken from the sweep file's folder)"
        )
    spec = str(candidate) if (base.endswith(".toml") or candidate.is_file()) else base
    try:
        return scenario_file(spec)
    except ScenarioError as e:
        ctx.error("base", e.reason if e.file is None else f"{e.file}: {e.reason}")
    raise AssertionError("unreachable")


def _flat(ctx: Ctx, section: str, raw: Any, prefix: str = "") -> dict[str, Any]:
    """``{"schedule": {"dwell": 1}}`` (an unquoted dotted key) as ``{"schedule.dwell": 1}``."""
    if not isinstance(raw, dict):
        ctx.expect(section if not prefix else f'{section}["{prefix}"]', "a table of dotted field names", raw)
    out: dict[str, Any] = {}
    for key, value in raw.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict) and not (section == "random" and _is_distribution(value)):
            inner = _flat(ctx, section, value, name)
        else:
            inner = {name: value}
        for field, v in inner.items():
            if field in out:  # a quoted key "a.b" and a dotted key a.b (or a sub-table [grid.a]) name one field
                ctx.error(
                    f'{section}["{field}"]',
                    "expected each field once, found it twice (as a quoted key and as a dotted key or sub-table)",
                )
            out[field] = v
    return out


def _is_distribution(value: dict) -> bool:
    return len(value) == 1 and next(iter(value)) in DISTRIBUTIONS


def _read_grid(ctx: Ctx, raw: Any) -> dict[str, list]:
    grid = _flat(ctx, "grid", raw)
    for name, values in grid.items():
        path = f'grid["{name}"]'
        if not isinstance(values, list) or not values:
            ctx.expect(path, "a non-empty list of values for this field", values)
        try:
            check_axis_size(path, len(values))  # before anything else looks at every value
        except LimitExceeded as e:
            ctx.error(e.field, e.reason)
        seen: set[str] = set()
        for v in values:
            text = _finite_text(ctx, path, v)
            if text in seen:
                ctx.error(path, f"expected distinct values, found {text} twice")
            seen.add(text)
    return grid


def _finite_text(ctx: Ctx, path: str, value: Any) -> str:
    """:func:`canonical` of a value; a one-line error for ``inf`` or ``nan`` (also inside a list or table)."""
    try:
        return canonical(value)
    except ValueError:
        ctx.error(path, f"expected finite values, found {value!r}")
        raise AssertionError("unreachable") from None


def _read_random(ctx: Ctx, raw: Any) -> tuple[int, int, dict[str, tuple[str, list]]]:
    if raw is None:
        return 0, 0, {}
    if not isinstance(raw, dict):
        ctx.expect("random", "a table with count, seed and the fields to draw", raw)
    rest = {k: v for k, v in raw.items() if k not in ("count", "seed")}
    dists: dict[str, tuple[str, list]] = {}
    for name, spec in _flat(ctx, "random", rest).items():
        path = f'random["{name}"]'
        if not (isinstance(spec, dict) and _is_distribution(spec)):
            ctx.expect(
                path,
                "one of { integers = [lo, hi] }, { uniform = [lo, hi] }, { loguniform = [lo, hi] }, "
                "{ choice = [value, ...] }",
                spec,
            )
        kind, args = next(iter(spec.items()))
        path = f"{path}.{kind}"
        if kind == "choice":
            if not isinstance(args, list) or not args:
                ctx.expect(path, "a non-empty list of values", args)
            for v in args:
                _finite_text(ctx, path, v)
        else:
            if not (isinstance(args, list) and len(args) == 2):
                ctx.expect(path, "a pair [lo, hi]", args)
            if kind == "integers":
                first, last = (ctx.integer(f"{path}[{i}]", args[i], "an integer") for i in (0, 1))
                if first > last:
                    ctx.error(path, f"expected lo <= hi, found [{first}, {last}]")
                if first < -(2**63) or last >= 2**63 - 1:  # numpy draws int64
                    ctx.error(path, f"expected bounds within [-2**63, 2**63 - 2], found [{first}, {last}]")
            else:
                lo, hi = (ctx.number(f"{path}[{i}]", args[i]) for i in (0, 1))
                if not (math.isfinite(lo) and math.isfinite(hi)):
                    ctx.error(path, f"expected finite bounds, found [{lo:g}, {hi:g}]")
                if not lo < hi:
                    ctx.error(path, f"expected lo < hi, found [{lo:g}, {hi:g}]")
                if kind == "uniform" and not math.isfinite(hi - lo):
                    ctx.error(path, f"expected a range hi - lo that is a finite number, found [{lo:g}, {hi:g}]")
                if kind == "loguniform" and lo <= 0:
                    ctx.error(path, f"expected 0 < lo (a log-uniform draw), found lo = {lo:g}")
        dists[name] = (kind, args)
    if not dists:
        if raw:
            ctx.error("random", "expected fields to draw besides count and seed, found none")
        return 0, 0, {}
    for key in ("count", "seed"):
        if key not in raw:
            ctx.error(f"random.{key}", "missing: a required field with random draws")
    count = ctx.integer("random.count", raw["count"], "a whole number of draws >= 1", lo=1)
    seed = ctx.integer("random.seed", raw["seed"], "a non-negative integer seed", lo=0)
    return count, seed, dists


def _draws(count: int, seed: int, dists: dict[str, tuple[str, list]]) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        draw: dict[str, Any] = {}
        for name, (kind, args) in dists.items():
            if kind == "integers":
                draw[name] = int(rng.integers(args[0], args[1], endpoint=True))
            elif kind == "uniform":
                draw[name] = float(rng.uniform(args[0], args[1]))
            elif kind == "loguniform":  # exp(log(hi)) may round above hi (or overflow at the largest floats)
                e = rng.uniform(math.log(args[0]), math.log(args[1]))
                draw[name] = float(min(max(math.exp(min(e, math.log(args[1]))), args[0]), args[1]))
            else:
                draw[name] = args[int(rng.integers(len(args)))]
        out.append(draw)
    return out
