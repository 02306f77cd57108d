"""A run request: what one run is to do (scenario, engine, engine options, outputs), checked once.

:func:`make_request` is the one place where the rules of a run are checked before it starts;
both :func:`mjconsensus.run` and ``mjconsensus run`` build a request with it, so a rule is written
once and says the same thing to both (naming the command-line option, or the keyword, that broke
it: ``names``). It raises ``TypeError`` for a call of the wrong shape and ``ValueError`` for a
value this run cannot take; the command line maps the second to its one-line error, exit 2.

The rules, in the order they are checked:

1. the scenario (loaded if it is a name or a path) and its theorem conditions, judged once;
2. the engine: known, mujoco for robot arms only, the reference only for what it models;
3. duration and dt: positive, at least one step (dt = 1 in discrete time);
4. the engine's options: known, valid, and given to the mujoco engine only;
5. the outputs, if any (``outputs``: the output layer's plan, checked against this request);
6. the limits of the machine (:func:`check_limits`): memory now; step count etc. go there too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from mjconsensus.scenarios.conditions import ConditionFailure, check_conditions, with_unproven
from mjconsensus.scenarios.robot_effects import reference_refusal
from mjconsensus.scenarios.types import (
    ENGINES,
    INTEGRATORS,
    ChainScenario,
    DiscreteScenario,
    LTIScenario,
    RobotScenario,
    Scenario,
)
from mjconsensus.simulation.limits import check_option_types, check_run
from mjconsensus.theory.schedules import STEP_TOL, n_steps

__all__ = [
    "RunRequest",
    "OutputCheck",
    "make_request",
    "judged",
    "default_engine",
    "check_limits",
    "ConditionsNotMet",
    "MUJOCO_OPTIONS",
    "RUN_KEYWORDS",
    "CONTROLLERS",
    "check_mujoco_options",
]

# simulate_mujoco's keywords that run() passes on (tests/test_public_api.py checks them against it)
MUJOCO_OPTIONS = ("controller", "world", "integrator", "on_chunk", "keep_samples")
RUN_KEYWORDS = ("engine", "duration", "dt", "allow_unproven", "progress")
CONTROLLERS = ("auto", "native", "python")  # the named controllers; the engine takes these by name


class ConditionsNotMet(ValueError):
    """A scenario built in Python fails a theorem condition and ``allow_unproven`` was not given."""


class OutputCheck(Protocol):
    """What a request needs of the outputs it is to write (the output layer's plan implements it)."""

    def check(self, request: RunRequest) -> None:
        """``ValueError`` for an output this run cannot write (before the run starts)."""

    def memory(self, request: RunRequest) -> dict[str, int]:
        """Bytes the outputs need in memory besides the run's arrays, by part name."""


@dataclass(frozen=True, eq=False)
class RunRequest:
    """One run, checked (:func:`make_request`): everything the engines and the outputs need to know.

    Attributes:
      scenario: the scenario, judged (``unproven`` lists the conditions in ``conditions``).
      engine: ``"reference"`` or ``"mujoco"``.
      duration, dt: the simulated span and the sample time [s] (steps, and dt = 1, in discrete time).
      conditions: the theorem conditions that do not hold (judged once, here).
      options: the mujoco engine's keywords (:data:`MUJOCO_OPTIONS`) the run was given.
    """

    scenario: Scenario
    engine: str
    duration: float
    dt: float
    conditions: tuple[ConditionFailure, ...] = ()
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def discrete(self) -> bool:
        return isinstance(self.scenario, DiscreteScenario)

    @property
    def steps(self) -> int:
        """Steps the run takes if it completes."""
        return n_steps(self.duration, self.dt)

    @property
    def beyond_paper(self) -> frozenset[str]:
        """The ``unproven`` entries that are settings beyond the paper, not failed conditions."""
        return frozenset(f.reason for f in self.conditions if f.advisory)


def default_engine(scenario: Scenario) -> str:
    """The scenario's own ``engine`` if set, else mujoco for robot arms and reference otherwise."""
    if scenario.engine:
        return scenario.engine
    return "mujoco" if isinstance(scenario, RobotScenario) else "reference"


def judged(scenario: Scenario, *, allow_unproven: bool = False) -> Scenario:
    """``scenario`` with ``unproven`` set from :func:`~mjconsensus.scenarios.conditions.check_conditions`.

    The conditions are judged for the scenario as it is (one changed after loading with
    ``dataclasses.replace`` is judged again; an unchanged one is not: the loader's verdict is
    kept with it). A failure already listed in the scenario's ``unproven`` was accepted when it
    was loaded with ``allow_unproven``; any other raises :class:`ConditionsNotMet` unless
    ``allow_unproven``, and one the protocol cannot do without (``required``) always does.
    """
    accepted = set(scenario.unproven or ())
    failures = check_conditions(scenario)
    for f in failures:
        if f.required or not (allow_unproven or f.advisory or f.reason in accepted):
            hint = "" if f.required else "; pass allow_unproven=True to run it anyway"
            raise ConditionsNotMet(f"scenario {scenario.name!r}: {f.field}: {f.reason}{hint}")
    return with_unproven(scenario, failures)


def _check_arguments(scenario: object, engine_options: Mapping[str, Any]) -> None:
    """``TypeError`` for a ``scenario`` that is none of what :func:`make_request` takes, or an unknown keyword."""
    if not isinstance(scenario, (str, Path, RobotScenario, ChainScenario, LTIScenario, DiscreteScenario)):
        raise TypeError(
            f"run(): scenario must be a scenario object (mc.load, mc.example1, ...), a shipped name or the path "
            f"of a scenario file; got {type(scenario).__name__}"
        )
    check_option_types(dict(engine_options))
    unknown = [k for k in engine_options if k not in MUJOCO_OPTIONS]
    if unknown:
        raise TypeError(
            f"run() got an unexpected keyword argument {unknown[0]!r}; its keywords are "
            f"{', '.join(RUN_KEYWORDS)} and, for the mujoco engine, {', '.join(MUJOCO_OPTIONS)}"
        )


def make_request(
    scenario: Scenario | str | Path,
    *,
    engine: str | None = None,
    duration: float | None = None,
    dt: float | None = None,
    allow_unproven: bool = False,
    outputs: OutputCheck | None = None,
    names: Mapping[str, str] | None = None,
    label: str | None = None,
    available: int | None = None,
    **engine_options: Any,
) -> RunRequest:
    """The checked request for a run of ``scenario`` (the rules: this module's docstring).

    ``scenario``: a scenario object, a shipped name or the path of a scenario file (loaded with
    ``duration`` and ``dt`` as overrides, so they are validated like the file's own values).
    ``engine_options``: the mujoco engine's keywords (:data:`MUJOCO_OPTIONS`); one given as None
    is not given. ``names``: how the caller spells each option in a message (the command line:
    ``{"engine": "--engine", "controller": "--controller"}``; default: the keyword, ``controller=``);
    ``label``: what the scenario is called in a message (default ``scenario 'NAME'``);
    ``available``: the bytes the run must fit in (default: what this process may use; a sweep's
    case: its Dask worker's memory limit).
    """
    engine_options = {k: v for k, v in engine_options.items() if v is not None}
    _check_arguments(scenario, engine_options)
    spelled = dict(names or {})

    def given(key: str, value: object) -> str:
        return _given(spelled, key, value)

    if isinstance(scenario, (str, Path)):
        from mjconsensus.scenarios.loader import load

        scenario = load(scenario, allow_unproven=allow_unproven, duration=duration, dt=dt)
        duration = dt = None
    else:
        scenario = judged(scenario, allow_unproven=allow_unproven)
    label = label or f"scenario {scenario.name!r}"
    chosen = engine
    engine = default_engine(scenario) if engine is None else engine
    if engine not in ENGINES:
        raise ValueError(f"{given('engine', engine)}: unknown engine; expected one of {', '.join(ENGINES)}")
    if engine == "mujoco" and not isinstance(scenario, RobotScenario):
        raise ValueError(f"the mujoco engine simulates robot arms only; {label} is {scenario.kind}")
    if engine == "reference" and isinstance(scenario, RobotScenario):
        refusal = reference_refusal(scenario)  # the reference models the ideal arms (and observers) only
        if refusal is not None:
            how = given("engine", engine) if chosen is not None else "its engine 'reference'"
            raise ValueError(f"{label}: {how}: {refusal.field}: {refusal.reason}")

    duration = float(scenario.duration if duration is None else duration)
    dt_given = dt
    if isinstance(scenario, DiscreteScenario):
        if dt not in (None, 1):
            raise ValueError(f"{given('dt', dt_given)}: a discrete-time scenario has dt = 1 step; dt does not apply")
        dt = 1
    else:
        dt = scenario.dt if dt is None else dt
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive, got {dt}")
    if duration < dt * (1 - STEP_TOL):
        raise ValueError(f"duration {duration:g} is shorter than one step of dt = {dt:g}; expected at least one step")

    if engine != "mujoco" and engine_options:
        raise ValueError(
            f"{', '.join(spelled.get(k, f'{k}=') for k in engine_options)} applies to the mujoco engine only; "
            f"this run is on the {engine} engine"
        )
    if engine == "mujoco":
        assert isinstance(scenario, RobotScenario)  # checked above
        check_mujoco_options(
            scenario,
            controller=engine_options.get("controller"),
            integrator=engine_options.get("integrator"),
            names=spelled,
        )

    request = RunRequest(scenario, engine, duration, dt, tuple(check_conditions(scenario)), engine_options)
    if outputs is not None:
        outputs.check(request)
    check_limits(request, extra_memory=outputs.memory(request) if outputs is not None else None, available=available)
    return request


def _given(names: Mapping[str, str], key: str, value: object) -> str:
    """An option as the caller gave it: ``--controller fast`` on the command line, else ``controller='fast'``."""
    return f"{names[key]} {value}" if key in names else f"{key}={value!r}"


def check_mujoco_options(
    scenario: RobotScenario,
    *,
    controller: object = None,
    integrator: str | None = None,
    names: Mapping[str, str] | None = None,
) -> None:
    """``ValueError`` for a controller or an integrator the mujoco engine cannot run ``scenario`` with.

    The one place these rules are written: :func:`make_request` checks them for ``mc.run`` and
    the command line, and :func:`~mjconsensus.simulation.mujoco_engine.simulate_mujoco` for a
    direct call. ``controller``: one of :data:`CONTROLLERS`, or an instance of
    :class:`~mjconsensus.simulation.interface.Controller` (``mc.Controller``) that defines ``act``
    and a valid ``level``; a scenario that names its own (``[controller] python``) takes
    ``"auto"`` only. None is not given. ``names``: as in :func:`make_request`.
    """
    from mjconsensus.simulation.interface import Controller, check_controller

    spelled = dict(names or {})
    if controller is None or isinstance(controller, str):
        if controller is not None and controller not in CONTROLLERS:
            raise ValueError(
                f"{_given(spelled, 'controller', controller)}: unknown controller; "
                f"expected one of {', '.join(CONTROLLERS)} or an mc.Controller instance"
            )
        own = scenario.controller.python
        if own and controller not in (None, "auto"):
            raise ValueError(
                f"{_given(spelled, 'controller', controller)} runs the built-in protocol, but scenario "
                f"{scenario.name!r} names its own (controller.python = {own!r}); leave the controller to auto"
            )
    elif isinstance(controller, Controller):
        check_controller(controller)  # act defined, a known level: a one-line ControllerError (a ValueError)
    else:
        what = f"the class {controller.__name__}" if isinstance(controller, type) else type(controller).__name__
        hint = f" (an instance: {controller.__name__}())" if isinstance(controller, type) else ""
        raise ValueError(
            f"controller: expected one of {', '.join(CONTROLLERS)} or an mc.Controller instance{hint}; got {what}"
        )
    if integrator is not None and integrator not in INTEGRATORS:
        raise ValueError(
            f"{_given(spelled, 'integrator', integrator)}: unknown integrator; expected one of {', '.join(INTEGRATORS)}"
        )


def check_limits(
    request: RunRequest, *, extra_memory: Mapping[str, int] | None = None, available: int | None = None
) -> None:
    """``ValueError`` for a run this machine cannot do: the one place where limits are checked.

    Steps: at most :data:`~mjconsensus.simulation.limits.MAX_STEPS`, before anything is allocated.
    Memory: the run's arrays (:func:`~mjconsensus.simulation.memory.estimate_run_memory`) and
    ``extra_memory``, what its outputs need besides (the video's frames), must fit in ``available``
    bytes (default: what this process may use).
    """
    check_run(
        request.scenario,
        request.engine,
        duration=request.duration,
        dt=request.dt,
        extra_memory=extra_memory,
        available=available,
    )


def with_options(request: RunRequest, **options: Callable[..., Any] | None) -> RunRequest:
    """``request`` with hooks the caller has only once it is checked (``on_chunk`` of a live view)."""
    given = {k: v for k, v in options.items() if v is not None}
    if given and request.engine != "mujoco":
        raise ValueError(f"{', '.join(f'{k}=' for k in given)} applies to the mujoco engine only")
    unknown = [k for k in given if k not in MUJOCO_OPTIONS]
    if unknown:
        raise TypeError(f"unknown engine option {unknown[0]!r}; expected one of {', '.join(MUJOCO_OPTIONS)}")
    return replace(request, options={**request.options, **given})
