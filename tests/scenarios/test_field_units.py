"""The units the figures put on a sweep's axes are those of the field reference in docs/scenario-files.md."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mjconsensus.scenarios.fields import ROBOT_PARAMS, UNITS, field_unit

REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "scenario-files.md"
ROW = re.compile(r"^\| `([a-z_]+\.[a-z_]+)` \|.*\| ([^|]*) \|$", re.M)


def _documented() -> dict[str, str | None]:
    """Each field of the robot-sections table and the unit its meaning ends with (``[N m]``), or None."""
    out = {}
    for field, meaning in ROW.findall(REFERENCE.read_text()):
        unit = re.search(r"\[([^\]]+)\]\s*$", meaning.strip())
        out[field] = unit.group(1) if unit else None
    return out


def test_the_documented_fields_have_the_documented_units():
    documented = _documented()
    assert len(documented) >= 15 and "plant.damping" in documented
    assert {f: field_unit(f) for f in documented} == documented


@pytest.mark.parametrize("path, unit", [("schedule.dwell", "s"), ("graphs[0].edges_per_agent", None), ("dt", "s")])
def test_a_field_s_unit(path, unit):
    assert field_unit(path) == unit


def test_the_arm_parameters_units_are_those_their_messages_give():
    for name, what in ROBOT_PARAMS.items():
        assert what.endswith(f"[{UNITS[f'agent.{name}']}]")
