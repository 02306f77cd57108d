"""Which of the paper's sufficient conditions a scenario meets: the one place they are judged.

:func:`check_conditions` applies every condition of :mod:`mjconsensus.theory.conditions` that
fits the scenario's protocol. The file loader calls it on every scenario it builds, so a
scenario built in Python is judged exactly as one loaded from a file.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import fields, replace
from typing import NamedTuple

import numpy as np

from mjconsensus.scenarios.robot_effects import active_effects
from mjconsensus.scenarios.types import ChainScenario, DiscreteScenario, LTIScenario, RobotScenario, Scenario
from mjconsensus.theory.conditions import (
    controllability_failure,
    detectability_failure,
    hurwitz_gain_failure,
    observer_failure,
    schur_gain_failure,
    ujqsc_failure,
)
from mjconsensus.theory.gains import chain_matrices
from mjconsensus.theory.graphs import Digraph
from mjconsensus.theory.schedules import ExplicitSchedule, PeriodicSchedule

__all__ = ["ConditionFailure", "check_conditions", "with_unproven", "theorem_for"]


class ConditionFailure(NamedTuple):
    """A condition that does not hold.

    Attributes:
      field: the scenario-file field it concerns (``"gains"``, ``"schedule"``, ``"observer.K3"``, ...).
      reason: one sentence: what the theorem needs and what was found.
      required: the protocol cannot even be built without it (``(A, B)`` controllable for
        protocol tmp7); such a scenario cannot run, with or without ``allow_unproven``.
      advisory: not a failed condition but a setting beyond what the paper proves (an observer
        on the nonlinear arms, sampling, delays, noise, unmodelled physics): listed in
        ``unproven``, never refused.
    """

    field: str
    reason: str
    required: bool = False
    advisory: bool = False


def theorem_for(scenario: Scenario) -> str:
    """The result of the paper that covers this scenario's protocol."""
    if isinstance(scenario, DiscreteScenario):
        return "Theorem 3 (discrete time)"
    if isinstance(scenario, LTIScenario):
        return "Theorem 2 as extended to general LTI agents (protocol tmp7)"
    if isinstance(scenario, ChainScenario) and scenario.observer:
        return "Theorem 2"
    if isinstance(scenario, RobotScenario) and scenario.observer:
        return "Theorem 2 (on the arms' linearised chains)"
    return "Theorem 1"


def _observer(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, str] | None:
    """``(A, K, C, gain name)`` of the scenario's observer, or None."""
    if isinstance(scenario, DiscreteScenario):
        return chain_matrices(scenario.gains.m)[0], np.ravel(scenario.K6), np.ravel(scenario.C), "K6"
    if isinstance(scenario, LTIScenario):
        return np.asarray(scenario.A, float), np.ravel(scenario.K3), np.ravel(scenario.C), "K3"
    if isinstance(scenario, ChainScenario) and scenario.observer:
        assert scenario.K3 is not None and scenario.C is not None  # an observer chain has both
        return chain_matrices(scenario.gains.m)[0], np.ravel(scenario.K3), np.ravel(scenario.C), "K3"
    if isinstance(scenario, RobotScenario) and scenario.K3 is not None:  # an observer of the link angle: C = e1
        return chain_matrices(4)[0], np.ravel(scenario.K3), np.eye(4)[0], "K3"
    return None


ARM_OBSERVER_NOTE = (
    "the torque is computed from the joints recovered from each arm's estimate (certainty equivalence): "
    "Theorem 2 covers the linear chain, not the feedback-linearised arms, so consensus of the arms is not proven"
)


def _beyond_the_paper(scenario: RobotScenario) -> list[ConditionFailure]:
    """What a robot scenario adds to the paper's model: listed in ``unproven``, not refused."""
    out = []
    if scenario.observer:
        out.append(ConditionFailure("observer", ARM_OBSERVER_NOTE, advisory=True))
    effects = active_effects(scenario)
    if effects:
        settings = ", ".join(text for _, text in effects)
        out.append(
            ConditionFailure(
                effects[0][0],
                f"{settings}: beyond the paper's model (ideal arms, exact measurements, continuous-time control, "
                "instant messages), so consensus is not proven",
                advisory=True,
            )
        )
    return out


_VERDICTS: OrderedDict[tuple, tuple[tuple, list[ConditionFailure]]] = OrderedDict()
_VERDICTS_KEPT = 16


def _inputs(scenario: Scenario) -> tuple:
    """The scenario's given field values but ``unproven`` (which the verdict sets, never reads);
    arrays (which a scenario copies when it is made) as copies, compared by value."""
    values = (getattr(scenario, f.name) for f in fields(scenario) if f.init and f.name != "unproven")
    return tuple(np.array(v) if isinstance(v, np.ndarray) else v for v in values)


def _key_part(v) -> object:
    return ("array", v.shape, v.dtype.str, hash(v.tobytes())) if isinstance(v, np.ndarray) else id(v)


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
    return a is b


def check_conditions(scenario: Scenario) -> list[ConditionFailure]:
    """Every theorem condition that does not hold for ``scenario`` (empty: all hold).

    Judged once per scenario: the verdict is kept (for the last few scenarios) and given again
    for the same scenario, or one that differs only in ``unproven`` (what loading it and
    running it set), as long as every other field holds the very same objects (arrays: equal
    values). A scenario
    changed with ``dataclasses.replace`` holds a new object where it changed, and is judged
    afresh (scenarios are frozen; their arrays are not changed in place).

    In this order: controllability of ``(A, B)`` (general LTI agents, required), detectability
    of ``(A, C)`` and the observer matrix ``A + K C`` (observer protocols; a scenario that is not
    detectable reports that alone), the gain polynomial (Hurwitz, or Schur in discrete time),
    and UJQSC of the switching graphs (over the scenario's duration for an explicit schedule);
    last, for robot arms, what goes beyond the paper (``advisory``: never refused).
    """
    if not isinstance(scenario, (RobotScenario, ChainScenario, LTIScenario, DiscreteScenario)):
        raise TypeError(f"expected a scenario, got {type(scenario).__name__}")
    inputs = _inputs(scenario)
    key = (type(scenario), *map(_key_part, inputs))
    kept = _VERDICTS.get(key)
    if kept is not None and all(map(_same, kept[0], inputs)):  # the very objects (not reused ids), equal arrays
        _VERDICTS.move_to_end(key)
        return list(kept[1])
    out = _judge(scenario)
    _VERDICTS[key] = (inputs, out)  # the inputs are kept alive with it, so their ids cannot be reused
    while len(_VERDICTS) > _VERDICTS_KEPT:
        _VERDICTS.popitem(last=False)
    return list(out)


def with_unproven(scenario: Scenario, failures: Iterable[ConditionFailure]) -> Scenario:
    """``scenario`` with ``unproven`` listing ``failures`` (its :func:`check_conditions`). The new
    scenario holds the same field objects but ``unproven``, which is not a condition, so
    :func:`check_conditions` gives the kept verdict for it without judging again."""
    return replace(scenario, unproven=tuple(f.reason for f in failures))


def _judge(scenario: Scenario) -> list[ConditionFailure]:
    theorem = theorem_for(scenario)
    discrete = isinstance(scenario, DiscreteScenario)
    out: list[ConditionFailure] = []
    with np.errstate(all="ignore"):
        if isinstance(scenario, LTIScenario):
            why = controllability_failure(scenario.A, scenario.B)
            if why:
                out.append(ConditionFailure("agent.B", why, required=True))
        obs = _observer(scenario)
        if obs is not None:
            A, K, C, gain = obs
            why = detectability_failure(A, C, discrete=discrete, gain=gain)
            if why:
                out.append(ConditionFailure("observer.C", why))
            else:
                why = observer_failure(A, K, C, discrete=discrete)
                if why:
                    out.append(ConditionFailure(f"observer.{gain}", why))
        if isinstance(scenario, DiscreteScenario):
            b = np.array(scenario.gains.b, dtype=float)
            why = _once(("schur", theorem, b.shape, b.tobytes()), lambda: schur_gain_failure(b, theorem))
        else:
            a = np.array(scenario.gains.a, dtype=float)
            why = _once(("hurwitz", theorem, a.shape, a.tobytes()), lambda: hurwitz_gain_failure(a, theorem))
        if why:
            out.append(ConditionFailure("gains", why))
        unit = "steps" if discrete else "s"
        why = _once(
            _ujqsc_key(scenario.schedule, scenario.duration, theorem, unit),
            lambda: ujqsc_failure(scenario.schedule, scenario.duration, theorem, unit=unit),
        )
        if why:
            out.append(ConditionFailure("schedule", why))
    if isinstance(scenario, RobotScenario):
        out += _beyond_the_paper(scenario)
    return out


# The gain polynomial's and the graphs' judgements, kept by the values they read (a sweep of many
# models judges each distinct gains once, each distinct schedule once): the last few thousand.
_PARTS: OrderedDict[tuple, str | None] = OrderedDict()
_PARTS_KEPT = 4096


def _once(key: tuple | None, judge: Callable[[], str | None]) -> str | None:
    """``judge()``, or what it gave for the same ``key`` (None: not kept)."""
    if key is None:
        return judge()
    try:  # (another thread may drop the key meanwhile: then it is judged again)
        why = _PARTS[key]
        _PARTS.move_to_end(key)
        return why
    except KeyError:
        pass
    why = _PARTS[key] = judge()
    while len(_PARTS) > _PARTS_KEPT:
        try:
            _PARTS.popitem(last=False)
        except KeyError:
            break
    return why


def _graph_key(g: Digraph) -> tuple:
    """A graph by value: its name and a digest of its weights (a key holds no copy of them)."""
    digest = hashlib.blake2b(np.ascontiguousarray(g.weights).data, digest_size=20).digest()
    return (g.name, g.weights.shape, g.weights.dtype.str, digest)


def _ujqsc_key(schedule: object, duration: float, theorem: str, unit: str) -> tuple | None:
    """What :func:`~mjconsensus.theory.conditions.ujqsc_failure` reads: a periodic schedule's graphs
    and order (one period decides; neither the dwell nor the duration enters its verdict or
    message), an explicit one's graphs, switches and the duration; None for any other (a random
    schedule is judged without work)."""
    if type(schedule) is PeriodicSchedule:
        return ("periodic", theorem, unit, tuple(map(_graph_key, schedule.graphs)), schedule.order)
    if type(schedule) is ExplicitSchedule:
        times = tuple(repr(float(t)) for t in schedule.switch_times)
        graphs = tuple(map(_graph_key, schedule.graphs))
        return ("explicit", theorem, unit, graphs, times, schedule.indices, repr(schedule.min_dwell), repr(duration))
    return None
