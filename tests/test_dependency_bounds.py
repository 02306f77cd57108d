"""The dependency ranges of pyproject.toml and the oldest versions .ci/run tests them with.

constraints/oldest.txt pins every direct dependency (runtime and the ``test`` extra) at its
declared lower bound, so that the suite run there (.ci/run's second run) tests the lower bounds
that pyproject.toml promises; the policy for the upper bounds is docs/testing.md's.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# A requirement as pyproject.toml writes them: name[extras] followed by comma-separated clauses.
REQUIREMENT = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(?:\[[^\]]*\])?\s*(.*)$")
# Upstream that breaks in minor releases: capped at the newest minor tested (docs/testing.md).
MINOR_CAPPED = {"rerun-sdk"}
# Semantic versioning: capped at the next major.
MAJOR_CAPPED = {"numpy", "scipy", "mujoco", "matplotlib"}


def _name(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _release(version: str) -> tuple[int, ...]:
    numbers = [int(n) for n in version.split(".")]
    while len(numbers) > 1 and numbers[-1] == 0:
        numbers.pop()
    return tuple(numbers)


def _declared() -> dict[str, dict[str, str]]:
    """name -> {operator: version} for every runtime, ``env`` and ``test`` dependency (``test``
    includes ``env`` by naming the project itself, which is no dependency of its own)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    found = {}
    for line in project["dependencies"] + extras["env"] + extras["test"]:
        m = REQUIREMENT.match(line)
        assert m, line
        if _name(m.group(1)) == project["name"]:
            continue
        clauses = {}
        for clause in filter(None, (c.strip() for c in m.group(2).split(";")[0].split(","))):
            op, version = re.fullmatch(r"(>=|<|==|!=|~=|<=|>)\s*([0-9][0-9.]*)", clause).groups()
            clauses[op] = version
        found[_name(m.group(1))] = clauses
    return found


def _pinned() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints" / "oldest.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([0-9][0-9.]*)", line).groups()
            pins[_name(name)] = version
    return pins


def test_the_oldest_constraints_pin_every_dependency_at_its_lower_bound():
    declared, pinned = _declared(), _pinned()
    assert set(pinned) == set(declared), "constraints/oldest.txt and pyproject.toml list other dependencies"
    for name, clauses in declared.items():
        assert ">=" in clauses, f"{name}: no lower bound in pyproject.toml"
        assert _release(pinned[name]) == _release(clauses[">="]), f"{name}: oldest.txt pins {pinned[name]}"


def test_upstream_that_breaks_in_minors_is_capped_at_the_tested_minor_and_semver_at_the_next_major():
    declared = _declared()
    for name in MINOR_CAPPED:
        low, cap = _release(declared[name][">="]), _release(declared[name]["<"])
        assert len(cap) == 2 and cap[0] == low[0] and cap[1] > low[1], f"{name}: <{declared[name]['<']}"
    for name in MAJOR_CAPPED:
        low, cap = _release(declared[name][">="]), _release(declared[name]["<"])
        assert cap == (low[0] + 1,), f"{name}: capped at <{declared[name]['<']}, not at the next major"
