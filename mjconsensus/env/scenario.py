"""The robot scenario an environment runs: a name, a file or a scenario object, with fields set."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mjconsensus.scenarios.loader import load
from mjconsensus.scenarios.types import RobotScenario

__all__ = ["scenario_for"]

_NAMED = ("duration", "dt", "seed")  # what mc.load takes by name; the rest by dotted name


def scenario_for(scenario: Any, fields: dict[str, Any]) -> RobotScenario:
    """``scenario`` loaded with ``fields`` (``mc.load``'s named overrides and dotted fields); a robot scenario."""
    if isinstance(scenario, RobotScenario):
        if fields:
            raise TypeError(
                f"fields ({', '.join(fields)}) can be given with a scenario name or file only; "
                "change a scenario object with dataclasses.replace"
            )
        return scenario
    if not isinstance(scenario, (str, Path)):
        raise TypeError(
            f"scenario must be a shipped name, a scenario file or a RobotScenario, got {type(scenario).__name__}"
        )
    named = {k: v for k, v in fields.items() if k in _NAMED}
    dotted = {k: v for k, v in fields.items() if k not in _NAMED}
    sc = load(scenario, fields=dotted, **named)
    if not isinstance(sc, RobotScenario):
        raise ValueError(f"scenario {sc.name!r} is of kind {sc.kind!r}; the environments need robot arms")
    return sc
