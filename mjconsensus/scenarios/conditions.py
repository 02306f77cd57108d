"""Which of the paper's sufficient conditions a scenario meets: the one place they are judged.

:func:`check_conditions` applies every condition of :mod:`mjconsensus.theory.conditions` that
fits the scenario's protocol. The file loader calls it on every scenario it builds, so a
scenario built in Python is judged exactly as one loaded from a file.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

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

__all__ = ["ConditionFailure", "check_conditions", "theorem_for"]


class ConditionFailure(NamedTuple):
    """A condition that does not hold.

    Attributes:
      field: the scenario-file field it concerns (``"gains"``, ``"schedule"``, ``"observer.K3"``, ...).
      reason: one sentence: what the theorem needs and what was found.
      required: the protocol cannot even be built without it (``(A, B)`` controllable for
        protocol tmp7); such a scenario cannot run, with or without ``allow_unproven``.
    """

    field: str
    reason: str
    required: bool = False


def theorem_for(scenario: Scenario) -> str:
    """The result of the paper that covers this scenario's protocol."""
    if isinstance(scenario, DiscreteScenario):
        return "Theorem 3 (discrete time)"
    if isinstance(scenario, LTIScenario):
        return "Theorem 2 as extended to general LTI agents (protocol tmp7)"
    if isinstance(scenario, ChainScenario) and scenario.observer:
        return "Theorem 2"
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
    return None


def check_conditions(scenario: Scenario) -> list[ConditionFailure]:
    """Every theorem condition that does not hold for ``scenario`` (empty: all hold).

    In this order: controllability of ``(A, B)`` (general LTI agents, required), detectability
    of ``(A, C)`` and the observer matrix ``A + K C`` (observer protocols; a scenario that is not
    detectable reports that alone), the gain polynomial (Hurwitz, or Schur in discrete time),
    and UJQSC of the switching graphs (over the scenario's duration for an explicit schedule).
    """
    if not isinstance(scenario, (RobotScenario, ChainScenario, LTIScenario, DiscreteScenario)):
        raise TypeError(f"expected a scenario, got {type(scenario).__name__}")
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
            why = schur_gain_failure(scenario.gains.b, theorem)
        else:
            why = hurwitz_gain_failure(scenario.gains.a, theorem)
        if why:
            out.append(ConditionFailure("gains", why))
        why = ujqsc_failure(scenario.schedule, scenario.duration, theorem, unit="steps" if discrete else "s")
        if why:
            out.append(ConditionFailure("schedule", why))
    return out
