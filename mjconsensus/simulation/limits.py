"""The limits every request is checked against before anything large is built: one place for the
command line and the Python API alike.

- **A run** (:func:`check_run`): at most :data:`MAX_STEPS` steps (``duration / dt``), and the
  arrays it will allocate (:mod:`mjconsensus.simulation.memory`) within what this process may
  use. ``mjconsensus run`` and :func:`mjconsensus.run` call it with the run's own duration and
  dt, before the engine allocates anything; a sweep's workers call it for each case.
- **A recording** (:func:`check_recording`): at most :data:`MAX_RECORDED_ENTITIES` entities.
  rerun 0.47 writes one manifest (the file's footer) with tables for every chunk, and its reader
  refuses a manifest of more than a million flatbuffer tables (``rerun rrd verify``: "Corrupt RRD
  manifest ... TooManyTables"). Measured here with the entity layout of
  :mod:`mjconsensus.outputs.recording` (each quantity one entity for all N agents; an arm adds
  the 8 bodies and geoms of its 3D scene, an arm from a file its own, and nothing else grows
  with N), counted by ``rerun rrd stats`` (``num_entity_paths``, one chunk each) on
  ``arms_random.toml`` runs of 0.01 s: 2000, 2500, 2600 and 2675 arms (21 476 entities) verify,
  2750 (22 076) and 3000 do not; 50 arms have as many entities and chunks at 0.01 s, 5 s and
  60 s. The limit (2490 arms) keeps a margin.
- **A sweep** (:func:`check_axis_size`, :func:`check_case_count`): at most :data:`MAX_CASES`
  cases in all, so no axis longer than that either; both are checked from the counts alone,
  before any value is compared or any case built; and at most :data:`MAX_SCENARIO_LOADS`
  scenarios loaded to validate them (:func:`check_scenario_loads`: a sweep loads one per
  distinct value of each group of its axes, a millisecond or two each, and checks each case
  from its groups' loads in microseconds), counted from the axes' sizes before any is loaded.

Each check raises :class:`LimitExceeded` (a ``ValueError``) with one line naming the field or
option, the limit and what was found.
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Mapping
from dataclasses import replace

from mjconsensus._util.args import expect, expect_callable
from mjconsensus.scenarios.fields import MAX_STEPS
from mjconsensus.scenarios.types import RobotScenario, Scenario
from mjconsensus.simulation.memory import check_fits, estimate_run_memory

__all__ = [
    "LimitExceeded",
    "MAX_STEPS",
    "MAX_CASES",
    "check_run",
    "check_steps",
    "check_run_types",
    "check_option_types",
    "check_axis_size",
    "check_case_count",
    "MAX_SCENARIO_LOADS",
    "check_scenario_loads",
    "MAX_RECORDED_ENTITIES",
    "recorded_entities",
    "arm_file_entities",
    "check_recording",
]

MAX_CASES = 100_000  # cases in one sweep: run at seconds to minutes each
# Scenarios a sweep's validation loads: one per distinct value of each group of its axes (the model,
# the start, the labels; studies/sweep.py), each a millisecond or two (the loader's rules, the
# resolved scenario's text): 20 000 of them take 20-40 s. The cases themselves cost microseconds.
MAX_SCENARIO_LOADS = 20_000


class LimitExceeded(ValueError):
    """A request beyond one of this module's limits; ``field`` names what to change."""

    def __init__(self, field: str, reason: str, *, prefix: bool = True):
        super().__init__(f"{field}: {reason}" if prefix else reason)
        self.field, self.reason = field, reason


def check_run(
    scenario: Scenario,
    engine: str,
    *,
    duration: float | None = None,
    dt: float | None = None,
    extra_memory: Mapping[str, int] | None = None,
    available: int | None = None,
    names: tuple[str, str] = ("duration", "dt"),
) -> None:
    """Refuse a run beyond :data:`MAX_STEPS` steps or the memory this process may use.

    ``duration``, ``dt``: the run's (default: the scenario's); ``names``: what messages call
    them (``("--duration", "--dt")`` on the command line). ``extra_memory``: what the run's
    outputs need besides its arrays (the video's frames), by name. ``available``: bytes to fit in
    (default: the process's limit).
    """
    discrete = scenario.kind == "discrete"
    duration = scenario.duration if duration is None else duration
    dt = 1 if discrete else (scenario.dt if dt is None else dt)
    check_steps(scenario, duration=duration, dt=dt, name=names[0])
    estimate = estimate_run_memory(scenario, engine, duration=duration, dt=dt)
    if extra_memory:
        estimate = replace(estimate, other={**estimate.other, **extra_memory})
    try:
        check_fits(estimate, available=available, discrete=discrete)
    except ValueError as e:
        raise LimitExceeded("memory", str(e), prefix=False) from None


def check_steps(scenario: Scenario, *, duration: float, dt: float, name: str = "duration") -> None:
    """Refuse a run of more than :data:`MAX_STEPS` steps (before anything is allocated)."""
    steps = duration / dt
    if not math.isfinite(steps) or steps > MAX_STEPS:
        unit = "steps" if scenario.kind == "discrete" else f"steps of dt = {dt:g} s"
        raise LimitExceeded(name, f"expected at most {MAX_STEPS:.0e} {unit}, found {duration:g} ({steps:.3g} steps)")


def check_axis_size(field: str, n_values: int) -> None:
    """Refuse an axis of more than :data:`MAX_CASES` values (before its values are compared)."""
    if n_values > MAX_CASES:
        raise LimitExceeded(
            field, f"expected at most {MAX_CASES} values (the cases a sweep may have), found {n_values}"
        )


def check_case_count(field: str, total: int) -> None:
    """Refuse a sweep of more than :data:`MAX_CASES` cases (before any is built)."""
    if total > MAX_CASES:
        raise LimitExceeded(field, f"expected at most {MAX_CASES} cases, found {total}")


def check_scenario_loads(field: str, loads: int, what: str) -> None:
    """Refuse a sweep whose validation would load more than :data:`MAX_SCENARIO_LOADS` scenarios
    (before any is loaded). ``what``: the axes that make them, for the message."""
    if loads > MAX_SCENARIO_LOADS:
        raise LimitExceeded(
            field,
            f"expected at most {MAX_SCENARIO_LOADS} distinct scenarios to validate (MAX_SCENARIO_LOADS: each "
            f"is loaded and judged on its own, a millisecond or two), found {loads} ({what}); split the sweep "
            "into several files (the gains, the start and the labels are loaded once per value each, the rest "
            "of the model once per combination: docs/sweeps.md)",
        )


def check_run_types(*, engine: object, duration: object, dt: object, allow_unproven: object, progress: object) -> None:
    """``TypeError`` naming the parameter of :func:`mjconsensus.run` whose value has the wrong type."""
    if engine is not None:
        expect("run", "engine", engine, str, "'reference', 'mujoco' or None")
    for name, value in (("duration", duration), ("dt", dt)):
        if value is not None:
            expect("run", name, value, numbers.Real, "a number of seconds (steps in discrete time) or None")
    expect("run", "allow_unproven", allow_unproven, bool, "True or False")
    expect_callable("run", "progress", progress, "a function progress(done_steps, total_steps) or None")


def check_option_types(options: dict) -> None:
    """``TypeError`` for a MuJoCo option of :func:`mjconsensus.run` of the wrong type."""
    # controller: a name or an mc.Controller, which request.check_mujoco_options checks with the scenario
    if "integrator" in options and options["integrator"] is not None:
        expect(
            "run", "integrator", options["integrator"], str, "an integrator name ('RK4', 'implicitfast', ...) or None"
        )
    if "on_chunk" in options:
        expect_callable("run", "on_chunk", options["on_chunk"], "a function on_chunk(done, samples) or None")
    world = options.get("world")
    if world is not None and type(world).__name__ != "ArmsWorld":  # not imported here: it brings MuJoCo
        raise TypeError(
            f"run(): world must be an ArmsWorld (mjconsensus.simulation.arms_world) or None; got {type(world).__name__}"
        )


# Largest recording (entities) that `rerun rrd verify` accepts, with a margin (rerun 0.47; see the module docstring).
# A change of outputs/recording.py's entity layout moves it: measure again (docs/promises.md says how).
MAX_RECORDED_ENTITIES = 20_000
_ARM_ENTITIES = 8  # the 3D scene's moving bodies and geoms of one arm (world/arm_<i>/...): all that grows with N
_FIXED_ENTITIES = (
    80  # the rest of a robot recording: 76 measured (series, spreads, topology, world, blueprint) + extras
)


# The geom types the 3D scene draws: outputs.scene3d.GEOM_KINDS, in MuJoCo's names (this layer may
# not import that one; tests/simulation/test_user_arm.py checks that the two agree).
_PRIMITIVE_GEOMS = ("PLANE", "SPHERE", "CAPSULE", "ELLIPSOID", "CYLINDER", "BOX")


@functools.cache
def arm_file_entities(path: str, digest: str) -> int:
    """The 3D scene's entities of one arm from the MJCF file ``path`` (``digest``: its contents, so
    that an edited file is counted again): each of its primitive geoms and each body carrying one
    (outputs/video.py's ``scene_from_qpos`` draws no more: it also leaves out hidden groups and
    transparent geoms), the file's world body aside (only the arm's own body is attached)."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(path)
    kinds = {int(getattr(mujoco.mjtGeom, f"mjGEOM_{k}")) for k in _PRIMITIVE_GEOMS}
    drawn = [g for g in range(model.ngeom) if int(model.geom_type[g]) in kinds and model.geom_bodyid[g] != 0]
    return len(drawn) + len({int(model.geom_bodyid[g]) for g in drawn})


def recorded_entities(scenario: Scenario) -> int:
    """The entities a recording of ``scenario`` holds (outputs/recording.py's layout), an upper bound.

    Each quantity is one entity holding all N agents (``arms/q_link``, ``agents/state/x1``); only
    the arms' 3D bodies and geoms are entities of their own: :data:`_ARM_ENTITIES` a shipped arm,
    :func:`arm_file_entities` an arm from a model file (MuJoCo runs).
    """
    if isinstance(scenario, RobotScenario):
        if scenario.models is None:
            arms = scenario.n_agents * _ARM_ENTITIES
        else:
            arms = sum(arm_file_entities(m.path, m.digest) for m in scenario.models)
        return arms + _FIXED_ENTITIES  # + measured and estimated angles, a camera
    m = len(scenario.x0[0])
    return 3 * (2 * m + 2) + _FIXED_ENTITIES  # states, estimates, y, u; their spreads and logs; 67 measured at m = 4


def check_recording(scenario: Scenario, *, option: str = "rrd") -> None:
    """Refuse a recording with more entities than rerun can index in one file (before the run)."""
    entities = recorded_entities(scenario)
    if entities > MAX_RECORDED_ENTITIES:
        raise LimitExceeded(
            option,
            f"a recording of {scenario.n_agents} agents has about {entities} entities, more than the "
            f"{MAX_RECORDED_ENTITIES} a rerun file can index (rerun rrd verify refuses larger ones); "
            "record fewer agents",
        )
