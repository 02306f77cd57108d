"""Scenario files: a TOML file becomes a validated scenario dataclass, or a ScenarioError.

The format is documented in docs/scenario-files.md. Everything is checked before any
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
import re
import tomllib
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from mjconsensus._util.args import expect, expect_mapping
from mjconsensus._util.files import is_stream
from mjconsensus.scenarios.conditions import ConditionFailure, check_conditions, with_unproven
from mjconsensus.scenarios.fields import (
    ENGINES,
    INTEGRATORS,
    KINDS,
    MAX_STEPS,
    OUTPUT_KEYS,
    STEP_TOL,
    Ctx,
    ScenarioError,
    Table,
    UnknownScenarioError,
    multiple_of,
)
from mjconsensus.scenarios.robot_effects import EffectError, reference_refusal
from mjconsensus.scenarios.sections import (
    AGENT_FIELDS,
    EFFECT_SECTIONS,
    TOP_FIELDS,
    blame_dt,
    hints_for,
    read_agent,
    read_effect,
    read_gains,
    read_graphs,
    read_initial,
    read_observer,
    read_outputs,
    read_schedule,
)
from mjconsensus.scenarios.types import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario, Scenario
from mjconsensus.scenarios.writer import dumps
from mjconsensus.theory.gains import chain_matrices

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
    "load",
    "from_document",
    "with_overrides",
    "read_input",
    "dumps",
]


DEFAULT_DT = 1e-3  # [s], when a continuous-time file gives no dt


def from_document(
    doc: dict,
    *,
    file: str = "<scenario>",
    default_name: str = "scenario",
    allow_unproven: bool = False,
    overrides: Mapping[str, Any] | None = None,
    options: Mapping[str, str] | None = None,
    judge: Callable[[Scenario], list[ConditionFailure]] = check_conditions,
) -> Scenario:
    """Validate a parsed TOML document and build the scenario (see the module docstring).

    ``overrides`` maps dotted paths (``"duration"``, ``"dt"``, ``"initial.seed"``) to values
    that replace the document's before validation. ``options`` names the command-line option
    that set an override (``{"dt": "--dt"}``), so that an error it causes names the option.
    ``judge``: :func:`check_conditions`, or a cache of it that returns what it would (the sweeps').
    """
    try:
        with np.errstate(all="ignore"):  # overflow shows up as non-finite values, checked where it matters
            return _from_document(doc, file, default_name, allow_unproven, overrides, options, judge)
    except (np.linalg.LinAlgError, ArithmeticError) as e:  # a last resort: extreme numbers defeat a check
        raise ScenarioError(f"a numerical check failed ({e}); are some numbers extremely large?", file=file) from None


def _copy_doc(doc: Any) -> Any:
    """A deep copy of a parsed document: its tables and lists copied, TOML's scalars (immutable)
    shared; anything else through :func:`copy.deepcopy` (ten times faster than it on TOML)."""
    if isinstance(doc, dict):
        return {k: _copy_doc(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_copy_doc(v) for v in doc]
    if type(doc) in _SCALARS:
        return doc
    return copy.deepcopy(doc)


_SCALARS = frozenset((str, int, float, bool, type(None)))


def _from_document(doc, file, default_name, allow_unproven, overrides, options, judge) -> Scenario:
    doc = _copy_doc(doc)
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    # The file's own dt, before --dt: a random schedule's default quantum, so that --dt changes
    # the sampling only and not the switching signal.
    file_dt = doc.get("dt", DEFAULT_DT) if isinstance(doc, dict) and "dt" in overrides else None
    for key, value in overrides.items():
        _set_field(doc, key, value, file)
    ctx = Ctx(file, overrides, options)
    if not isinstance(doc, dict):
        ctx.expect("<top level>", "a table", doc)
    if "base" in doc and ("grid" in doc or "random" in doc):  # a sweep file (docs/sweeps.md), not a scenario
        raise ScenarioError(
            "this is a sweep file (base and [grid] or [random]), not a scenario: run it with "
            "'mjconsensus sweep FILE' (mc.load_sweep and mc.run_sweep in Python)",
            file=file,
        )
    raw_agent = doc.get("agent")
    if isinstance(raw_agent, dict) and "kind" in raw_agent:
        kind = ctx.string("agent.kind", raw_agent["kind"], KINDS)
    elif "agent" in doc:
        kind = read_agent(ctx, raw_agent)[0]  # raises: not a table, or no kind
    else:
        kind = None
    discrete = kind == "discrete"
    top_req = ("agent", "gains", "graphs", "schedule", "initial", "duration")
    top_opt = (
        "name",
        "description",
        "engine",
        "outputs",
        *(() if discrete else ("dt",)),
        *(("integrator",) if kind in ("robot", None) else ()),
        "observer",
        *(tuple(EFFECT_SECTIONS) if kind in ("robot", None) else ()),
    )
    hints = hints_for(kind, TOP_FIELDS, AGENT_FIELDS, "[agent]")
    top = Table(ctx, doc, "", top_req, top_opt, hints)
    kind, n, m, model = read_agent(ctx, raw_agent)

    name = ctx.string("name", top.get("name")) if "name" in top else default_name
    description = ctx.string("description", top.get("description")) if "description" in top else ""
    dt: float = 1
    if not discrete:
        dt = ctx.positive("dt", top.get("dt"), "a positive time step [s]") if "dt" in top else DEFAULT_DT
    unit = "steps" if discrete else "s"
    duration = ctx.positive("duration", top.get("duration"), f"a positive duration [{unit}]")
    if discrete and duration != int(duration):
        ctx.expect("duration", "a whole number of steps", top.get("duration"))
    if duration / dt > MAX_STEPS:
        if "dt" in ctx.overridden and not ctx._touched("duration"):  # --dt made the steps many: name it
            ctx.expect("dt", f"at most {MAX_STEPS:.0e} steps over the duration of {duration:g} {unit}", dt)
        ctx.expect("duration", f"at most {MAX_STEPS:.0e} steps of dt = {dt:g} s", top.get("duration"))
    if not multiple_of(duration, dt) or duration < dt * (1 - STEP_TOL):  # 1e-12 s is "0 steps" to the tolerance
        blame_dt(ctx, "duration", "duration", top.get("duration"), dt)
        ctx.expect("duration", f"a whole number of steps of dt = {dt:g} s, at least one", top.get("duration"))
    duration = int(duration) if discrete else duration
    engine = None
    if "engine" in top:
        engine = ctx.string("engine", top.get("engine"), ENGINES)
        if engine == "mujoco" and kind != "robot":
            ctx.expect("engine", f"'reference' for kind {kind!r} (MuJoCo simulates the robot arms only)", engine)
    integrator = (
        ctx.string("integrator", top.get("integrator"), INTEGRATORS, fold=True) if "integrator" in top else "RK4"
    )

    A = model["A"] if kind == "lti" else chain_matrices(m)[0]
    gains: Any = read_gains(ctx, top.get("gains"), kind, m)  # DiscreteGains for kind discrete, else ChainGains
    obs = read_observer(ctx, top.get("observer"), kind, m, A)
    graphs = read_graphs(ctx, top.get("graphs"), n)
    schedule = read_schedule(ctx, top.get("schedule"), graphs, dt, duration, discrete, file_dt=file_dt)
    init, seed = read_initial(ctx, top.get("initial"), kind, n, m, obs is not None)
    outputs = read_outputs(ctx, top.get("outputs"))
    common: dict[str, Any] = dict(
        name=name,
        schedule=schedule,
        duration=duration,
        description=description,
        seed=seed,
        engine=engine,
        outputs=outputs,
    )

    if kind == "robot":
        q0 = np.stack([init["q_link"], init["dq_link"], init["q_rotor"], init["dq_rotor"]], axis=1)
        effects = {name: read_effect(ctx, top.get(name, {}), name) for name in EFFECT_SECTIONS}
        try:
            robot = RobotScenario(
                params=model["params"],
                gains=gains,
                q0=q0,
                dt=dt,
                integrator=integrator,
                torque_limit=model["torque_limit"],
                K3=None if obs is None else obs[1],
                s0=init.get("estimate"),
                arms=model["arms"],
                models=model.get("models"),
                **effects,
                **common,
            )
        except EffectError as e:
            ctx.error(e.field, e.reason)
        sc: Scenario = robot
        if engine == "reference":
            refusal = reference_refusal(robot)
            if refusal is not None:
                ctx.error(refusal.field, refusal.reason)
    elif kind == "chain":
        C, K3 = obs if obs is not None else (None, None)
        sc = ChainScenario(gains=gains, x0=init["x"], dt=dt, C=C, K3=K3, s0=init.get("s"), **common)
    elif kind == "lti":
        assert obs is not None  # [observer] is required for kind lti (read_observer checks it)
        sc = LTIScenario(
            A=A, B=model["B"], C=obs[0], gains=gains, K3=obs[1], x0=init["x"], s0=init["s"], dt=dt, **common
        )
    else:
        assert obs is not None  # and for kind discrete
        sc = DiscreteScenario(gains=gains, K6=obs[1], C=obs[0], x0=init["x"], z0=init["z"], **common)

    failures = judge(sc)
    for f in failures:
        if f.required:
            ctx.error(f.field, f.reason)
    refused = [f for f in failures if not f.advisory]
    if refused and not allow_unproven:
        ctx.error(
            refused[0].field, refused[0].reason + "; pass --allow-unproven (allow_unproven=True) to run it anyway"
        )
    return with_unproven(sc, failures)


_PART = re.compile(r"([^.\[\]]+)((?:\[\d+\])*)")


def with_overrides(doc: dict, overrides: Mapping[str, Any], *, file: str = "<scenario>") -> dict:
    """A copy of the parsed document ``doc`` with ``overrides`` (dotted field names) set, unvalidated."""
    doc = _copy_doc(doc)
    for key, value in overrides.items():
        if value is not None:
            _set_field(doc, key, value, file)
    return doc


def _set_field(doc: Any, key: str, value: Any, file: str) -> None:
    """Set the field ``key`` (dotted, with ``[k]`` for the k-th entry of a list of tables, from 0:
    ``"graphs[1].edges"``) of ``doc`` to ``value``; missing tables are created."""
    parts: list[str | int] = []
    for piece in key.split("."):
        m = _PART.fullmatch(piece)
        if m is None:
            raise ScenarioError(
                f"override {key!r}: expected a dotted field name such as 'schedule.dwell' or 'graphs[0].edges'",
                file=file,
            )
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\d+", m.group(2)))
    node = doc
    for depth, part in enumerate(parts[:-1]):
        if isinstance(part, int):
            if not isinstance(node, list) or not -len(node) <= part < len(node) or not isinstance(node[part], dict):
                raise ScenarioError(
                    f"override {key!r}: {_field_text(parts[:depth])} has no table at index {part}", file=file
                )
            node = node[part]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ScenarioError(
                f"override {key!r}: {_field_text(parts[:depth])} is not a table, so it has no field {part!r}", file=file
            )
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or not -len(node) <= last < len(node):
            raise ScenarioError(f"override {key!r}: {_field_text(parts[:-1])} has no entry at index {last}", file=file)
        node[last] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(
            f"override {key!r}: {_field_text(parts[:-1])} is not a table, so it has no field {last!r}", file=file
        )


def _field_text(parts: list[str | int]) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out or "<top level>"


def shipped() -> dict[str, Path]:
    """Shipped scenario files by name (``mjconsensus/scenarios/files/<name>.toml``)."""
    folder = resources.files("mjconsensus.scenarios.files")
    return {
        p.name[:-5]: Path(str(p)) for p in sorted(folder.iterdir(), key=lambda p: p.name) if p.name.endswith(".toml")
    }


MAX_FILE_BYTES = 32 * 2**20  # a scenario file larger than this is surely not one (10 000 agents' states fit)


def loads(text: str, *, file: str = "<string>", default_name: str = "scenario", **kw: Any) -> Scenario:
    """Load a scenario from TOML text (``file`` labels the messages); ``kw``: as :func:`from_document`.

    A leading byte-order mark is ignored. Nesting so deep that the parser or the checks would
    recurse without end is refused like a syntax error.
    """
    if isinstance(text, (bytes, bytearray)):
        raise TypeError("loads(): text must be str, the TOML text; got bytes (decode it first: data.decode('utf-8'))")
    expect("loads", "text", text, str, "str, the TOML text of a scenario")
    text = text.removeprefix("\ufeff")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"TOML syntax error: {e}", file=file) from None
    except RecursionError:
        raise ScenarioError(
            "TOML nesting too deep for the parser (arrays or tables inside each other)", file=file
        ) from None
    try:
        return from_document(doc, file=file, default_name=default_name, **kw)
    except RecursionError:
        raise ScenarioError("values nested too deeply (arrays or tables inside each other)", file=file) from None


_BOMS = {
    b"\xff\xfe\x00\x00": "UTF-32",
    b"\x00\x00\xfe\xff": "UTF-32",
    b"\xff\xfe": "UTF-16",
    b"\xfe\xff": "UTF-16",
}


def _decode(data: bytes, file: str, kind: str, error: Callable[..., Exception]) -> str:
    """UTF-8 text, with or without a byte-order mark; UTF-16/32 and other encodings are named."""
    for bom, name in _BOMS.items():
        if data.startswith(bom):
            raise error(
                f"the file is {name} (it starts with a {name} byte-order mark); {kind} files are UTF-8", file=file
            )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(
            f"the file is not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}); {kind} files are UTF-8",
            file=file,
        ) from None


def read_input(
    path: Path,
    file: str,
    *,
    kind: str = "scenario",
    error: Callable[..., Exception] = ScenarioError,
    missing: Callable[..., Exception] = UnknownScenarioError,
) -> str:
    """The text of a ``kind`` file (scenario, sweep), read with a bound on its size and, for a pipe
    or device, on the wait; ``error(reason, file=file)`` (``missing`` if there is none) in one line."""
    from mjconsensus._util.files import TooLarge, read_bounded, stream_wait

    try:
        data = read_bounded(path, limit=MAX_FILE_BYTES)
    except FileNotFoundError:
        raise missing(f"{kind} file not found", file=file) from None
    except IsADirectoryError:
        raise error(f"expected a {kind} file, found a directory", file=file) from None
    except TooLarge as e:
        raise error(
            f"expected a {kind} file of at most {e.limit // 2**20} MiB, found a larger one", file=file
        ) from None
    except TimeoutError:
        raise error(
            f"expected a {kind} file, found a pipe or device that sent no complete text within {stream_wait():g} s",
            file=file,
        ) from None
    except OSError as e:
        raise error(f"cannot read the {kind} file: {e.strerror or e}", file=file) from None
    return _decode(data, file, kind, error)


def load_file(
    path: str | Path,
    *,
    allow_unproven: bool = False,
    overrides: Mapping[str, Any] | None = None,
    options: Mapping[str, str] | None = None,
    label: str | None = None,
) -> Scenario:
    """Load and validate a scenario file; its name defaults to the file's stem.

    ``label`` names the file in error messages (default: its path; a shipped scenario's name).
    ``overrides`` and ``options``: as in :func:`from_document`. UTF-8, at most
    :data:`MAX_FILE_BYTES`; a pipe or a device is read for at most
    :func:`~mjconsensus._util.files.stream_wait` seconds (10 by default).
    """
    path = Path(path)
    file = str(path) if label is None else label
    text = read_input(path, file)
    return loads(
        text, file=file, default_name=path.stem, allow_unproven=allow_unproven, overrides=overrides, options=options
    )


_NAMED_OVERRIDES = {"duration": "duration", "dt": "dt", "seed": "initial.seed"}


def _shipped_file(name: str) -> Path:
    files = shipped()
    if name not in files:
        close = difflib.get_close_matches(name, list(files), n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise UnknownScenarioError(
            f"unknown scenario {name!r}: expected one of {', '.join(files)} or the path of a .toml file{hint}"
        )
    return files[name]


def load_named(name: str, *, allow_unproven: bool = False, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A shipped scenario by name; ``overrides`` keys are ``duration``, ``dt``, ``seed``."""
    path = _shipped_file(name)
    bad = [k for k in (overrides or {}) if k not in _NAMED_OVERRIDES]
    if bad:
        raise TypeError(f"unknown override {bad[0]!r}; expected one of {', '.join(_NAMED_OVERRIDES)}")
    ov = {_NAMED_OVERRIDES[k]: v for k, v in (overrides or {}).items()}
    return load_file(path, allow_unproven=allow_unproven, overrides=ov, label=name)


def resolve(
    spec: str | Path,
    *,
    allow_unproven: bool = False,
    overrides: Mapping[str, Any] | None = None,
    options: Mapping[str, str] | None = None,
) -> Scenario:
    """``spec`` is a path (ends in ``.toml`` or is an existing file) or a shipped name.

    ``overrides`` uses dotted paths of the file format (``duration``, ``dt``, ``initial.seed``);
    ``options`` names the command-line option behind each (``{"dt": "--dt"}``) for messages.
    A shipped scenario is named by its name in messages, not by its path inside the package.
    """
    path = scenario_file(str(spec))
    label = str(spec) if str(spec) in shipped() and path == shipped()[str(spec)] else None
    return load_file(path, allow_unproven=allow_unproven, overrides=overrides, options=options, label=label)


def load(
    spec: str | Path, *, allow_unproven: bool = False, fields: Mapping[str, Any] | None = None, **overrides: Any
) -> Scenario:
    """A scenario from a shipped name (``"example1"``) or the path of a scenario file, validated.

    Keyword ``overrides`` replace the file's ``duration``, ``dt`` and ``seed`` (the seed of the
    random initial state, ``[initial].seed``); None values are ignored. ``fields`` sets any field
    of the file by its dotted name (``{"schedule.dwell": 0.2, "initial.seed": 3}``, ``[k]`` for
    the k-th table of a list, from 0: ``"graphs[1].edges"``). Everything is validated as if the
    file said so, and the theorem conditions are judged
    (:func:`~mjconsensus.scenarios.conditions.check_conditions`): one that fails raises
    :class:`ScenarioError` unless ``allow_unproven``, and the scenario's ``unproven`` lists them.
    An unknown override key raises ``TypeError`` naming it and the valid ones.

    Example::

        sc = mc.load("example1", duration=30, fields={"schedule.dwell": 0.2})
    """
    expect("load", "spec", spec, (str, Path), "a shipped scenario name or the path of a scenario file (str or Path)")
    expect_mapping("load", "fields", fields, "a mapping of dotted field names to values ({'schedule.dwell': 0.2})")
    bad = [k for k in overrides if k not in _NAMED_OVERRIDES]
    if bad:
        raise TypeError(
            f"unknown override {bad[0]!r}; expected one of {', '.join(_NAMED_OVERRIDES)} "
            "(other fields by their dotted names in fields={...})"
        )
    merged = {_NAMED_OVERRIDES[k]: v for k, v in overrides.items()}
    for key, value in (fields or {}).items():
        if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
            raise TypeError(f"fields: expected dotted field names such as 'schedule.dwell', got {key!r}")
        merged[key] = value
    return resolve(spec, allow_unproven=allow_unproven, overrides=merged)


def scenario_file(spec: str | Path) -> Path:
    """The file :func:`resolve` reads for ``spec`` (``UnknownScenarioError`` for an unknown name)."""
    spec = str(spec)
    p = Path(spec)
    try:
        if spec.endswith(".toml") or p.is_file() or is_stream(p):
            return p
        if p.is_dir() and spec not in shipped():
            raise ScenarioError("expected a scenario file or a shipped name, found a directory", file=spec)
    except OSError as e:  # a name too long, a loop of symbolic links
        raise ScenarioError(f"cannot read the scenario file: {e.strerror or e}", file=spec) from None
    return _shipped_file(spec)
