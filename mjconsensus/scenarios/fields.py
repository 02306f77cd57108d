"""Typed readers for scenario files: each reads one value or table, or raises ScenarioError.

A :class:`Ctx` knows the file and which fields were overridden; its readers take the field's
dotted path (indices from 0) and say what was expected and what was found.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping
from typing import Any, NoReturn

import numpy as np

from mjconsensus.scenarios.types import ENGINES, INTEGRATORS
from mjconsensus.theory.schedules import STEP_TOL, is_multiple_of

__all__ = [
    "ScenarioError",
    "UnknownScenarioError",
    "Ctx",
    "Table",
    "MISSING",
    "multiple_of",
    "KINDS",
    "INTEGRATORS",
    "ENGINES",
    "OUTPUT_KEYS",
    "ROBOT_PARAMS",
    "UNITS",
    "field_unit",
    "STEP_TOL",
    "MAX_STEPS",
    "MAX_AGENTS",
    "MAX_ORDER",
]

KINDS = ("robot", "chain", "lti", "discrete")
OUTPUT_KEYS = (
    "summary",
    "trajectory",
    "video",
    "rrd",
    "plot",
)  # outputs.registry.OUTPUT_NAMES (a test keeps them equal)
ROBOT_PARAMS = {  # field -> what it is, for messages
    "mass": "link mass M [kg]",
    "gravity": "gravity g [m/s^2]",
    "rotor_inertia": "rotor inertia J [kg m^2]",
    "link_inertia": "link inertia I about the joint axis [kg m^2]",
    "com_length": "joint-to-centre-of-mass distance L [m]",
    "stiffness": "joint stiffness k [N m/rad]",
}
UNITS = {  # dotted field (indices left out) -> its unit, for axis labels; docs/scenario-files.md has the same
    "duration": "s",
    "dt": "s",
    "schedule.dwell": "s",
    "schedule.min_dwell": "s",
    "schedule.max_dwell": "s",
    **{f"agent.{k}": v[v.index("[") + 1 : -1] for k, v in ROBOT_PARAMS.items()},
    "agent.torque_limit": "N m",
    "initial.q_link": "rad",
    "initial.q_rotor": "rad",
    "sensing.noise_std": "rad, rad/s",
    "controller.rate_hz": "Hz",
    "controller.delay_s": "s",
    "network.delay_s": "s",
    "plant.damping": "N m s/rad",
    "plant.frictionloss": "N m",
    "plant.armature": "kg m^2",
    "plant.torque_saturation": "N m",
}


def field_unit(path: str) -> str | None:
    """The unit of the scenario field at dotted ``path`` (``"schedule.dwell"`` -> ``"s"``), None if it has none."""
    return UNITS.get(re.sub(r"\[\d+\]", "", path))


REQUIRED = {  # what a missing required field should hold, for messages
    **ROBOT_PARAMS,
    "agent": "a table [agent] with kind and count",
    "gains": "a table [gains] with coefficients or roots",
    "graphs": "one or more [[graphs]] tables",
    "schedule": "a table [schedule] with kind = 'periodic', 'explicit' or 'random'",
    "initial": "a table [initial] with the initial states",
    "duration": "the simulated duration (s, or steps)",
    "count": "the number of agents",
    "order": "the agent order m, an integer >= 2",
    "A": "the agent's m x m matrix A",
    "B": "the agent's input column B",
    "C": "the output row C (y = C x)",
    "K3": "the observer gain column K3",
    "K6": "the observer gain column K6",
    "edges": "a list of edges [receiver, sender] (paper numbering), or generate = 'ring', 'star' or 'random'",
    "dwell": "the dwell time of each graph",
    "switches": "a list of [time, graph number] pairs",
    "seed": "a non-negative integer seed",
    "min_dwell": "the minimum dwell time",
    "max_dwell": "the maximum dwell time",
    "x": "the agents' initial states, N rows of m",
    "q_link": "the initial link angles [rad], one per agent",
    "q_rotor": "the initial rotor angles [rad], one per agent",
}


# Sanity limits: beyond them a file is surely a typo (and arrays would not fit in memory).
MAX_STEPS = 10**9  # longest run or dwell, in steps
MAX_AGENTS = 10_000  # graphs are dense N x N weight matrices
MAX_ORDER = 100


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


MISSING = object()


def describe_value(v: Any) -> str:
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


class Ctx:
    """Where we are: the file label, which fields an override set, and the command-line option
    that set each (``options``: field -> option, e.g. ``{"dt": "--dt"}``).

    An error at an overridden field, or at a table an override reaches into (``gains`` for
    ``gains.a``), is marked ``(overridden)``; an error at a field an option set names the option
    and its value instead (``--dt 0.0015``), since that is what the user typed.
    """

    def __init__(
        self,
        file: str,
        overridden: Mapping[str, Any] | set[str] | frozenset[str] = frozenset(),
        options: Mapping[str, str] | None = None,
    ):
        self.file = file
        self.overridden: dict[str, Any] = (
            dict(overridden) if isinstance(overridden, Mapping) else dict.fromkeys(overridden)
        )
        self.options = dict(options or {})

    def option_for(self, path: str) -> str | None:
        """The option (with its value) that set ``path``, if one did."""
        if path in self.options and path in self.overridden:
            return f"{self.options[path]} {self.overridden[path]}"
        return None

    def _touched(self, path: str) -> bool:
        """An override set ``path``, a part of it, or a table it lies in (``agent.mass[2]`` for ``agent.mass``)."""
        return any(
            k == path or k.startswith((f"{path}.", f"{path}[")) or path.startswith((f"{k}.", f"{k}["))
            for k in self.overridden
        )

    def error(self, path: str | None, reason: str) -> NoReturn:
        """Raise :class:`ScenarioError` for ``path`` (named by its option, or marked overridden)."""
        if path is not None:
            path = self.option_for(path) or (f"{path} (overridden)" if self._touched(path) else path)
        raise ScenarioError(reason, file=self.file, field=path)

    def expect(self, path: str, expected: str, found: Any = MISSING) -> NoReturn:
        """Raise ``expected ..., found ...`` for ``path``."""
        self.error(path, f"expected {expected}" + ("" if found is MISSING else f", found {describe_value(found)}"))

    # scalars
    def number(self, path: str, v: Any, what: str = "a number") -> float:
        """``v`` as a finite float (not a boolean), or an error saying ``what`` was expected."""
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.expect(path, what, v)
        x = float(v) if not isinstance(v, int) or abs(v) < 2**1000 else math.inf
        if not math.isfinite(x):
            self.expect(path, f"{what}, finite", v)
        return x

    def positive(self, path: str, v: Any, what: str = "a positive number") -> float:
        """``v`` as a finite float > 0."""
        x = self.number(path, v, what)
        if x <= 0:
            self.expect(path, what, v)
        return x

    def integer(self, path: str, v: Any, what: str = "an integer", lo: int | None = None, hi: int | None = None) -> int:
        """``v`` as an int (not a boolean or a float) in ``[lo, hi]``."""
        if isinstance(v, bool) or not isinstance(v, int):
            self.expect(path, what, v)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.expect(path, what, v)
        return int(v)

    def string(self, path: str, v: Any, choices: tuple[str, ...] | None = None, *, fold: bool = False) -> str:
        """``v`` as a string, one of ``choices`` if given (``fold``: case ignored, the choice returned)."""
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
        """``v`` as ``n`` finite numbers (a flat list)."""
        if not isinstance(v, list) or len(v) != n or any(isinstance(x, list) for x in v):
            self.expect(path, f"a list of {n} numbers ({what})", v)
        return np.array([self.number(f"{path}[{i}]", x) for i, x in enumerate(v)])

    def matrix(self, path: str, v: Any, rows: int, cols: int, what: str) -> np.ndarray:
        """``v`` as a ``rows`` x ``cols`` array of finite numbers (a list of lists)."""
        ok = isinstance(v, list) and len(v) == rows and all(isinstance(r, list) and len(r) == cols for r in v)
        if not ok:
            self.expect(path, f"a {rows}x{cols} array ({what})", v)
        return np.array([[self.number(f"{path}[{i}][{j}]", x) for j, x in enumerate(r)] for i, r in enumerate(v)])


class Table:
    """A TOML table checked against its allowed fields: unknown ones first, then missing ones."""

    def __init__(
        self,
        ctx: Ctx,
        data: Any,
        path: str,
        required: tuple[str, ...],
        optional: tuple[str, ...] = (),
        hints: Mapping[str, str] | None = None,
        describe: Mapping[str, str] | None = None,
    ):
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
                what = (describe or {}).get(key) or REQUIRED.get(key)
                ctx.error(self.sub(key), "missing: a required field" + (f", expected {what}" if what else ""))

    def sub(self, key: str) -> str:
        """The dotted path of field ``key`` of this table."""
        return f"{self.path}.{key}" if self.path else key

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, default: Any = None) -> Any:
        """The raw value of field ``key``, or ``default``."""
        return self.data.get(key, default)


multiple_of = is_multiple_of  # on the step grid, to the tolerance schedules.step_segments accepts
