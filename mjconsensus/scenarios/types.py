"""The scenario dataclasses: what a run simulates, validated on construction.

Agents are numbered 1..N in edge lists (paper numbering) and 0..N-1 in arrays.

A scenario is built in Python (the constructors below, or the paper's examples in
:mod:`mjconsensus.scenarios.examples`) or loaded from a TOML scenario file
(:mod:`mjconsensus.scenarios.loader`). This module does not import the loader.

Fields every scenario has besides its model (all optional):
  seed: seed of the random initial state, if it was drawn (recorded in every output).
  engine: preferred engine ("reference" or "mujoco"); None means the runner's default.
  outputs: output paths from the scenario file, keys among ``scenarios.fields.OUTPUT_KEYS``.
  unproven: the theorem conditions that do not hold, as sentences; ``()`` if all were
    checked and hold, None if never checked (see :func:`mjconsensus.scenarios.conditions.check_conditions`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjconsensus.scenarios.arm_models import ArmModel
from mjconsensus.scenarios.robot_effects import (
    ControllerTiming,
    EffectError,
    Network,
    Plant,
    Sensing,
    plant_arms,
    timing_problem,
)
from mjconsensus.theory.gains import ChainGains, DiscreteGains, canonical_transform
from mjconsensus.theory.graphs import Digraph
from mjconsensus.theory.robot import ArmParams, RobotParams
from mjconsensus.theory.schedules import Schedule

__all__ = [
    "RobotScenario",
    "ChainScenario",
    "LTIScenario",
    "DiscreteScenario",
    "Scenario",
    "graphs_from_edges",
    "ENGINES",
    "INTEGRATORS",
]

ENGINES = ("reference", "mujoco")
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")  # MuJoCo's, for robot scenarios


def _array(sc, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Field ``name`` of ``sc`` as a read-only float array of ``shape``, or a ValueError."""
    a = np.array(getattr(sc, name), dtype=float)
    if name in ("B", "C", "K3", "K6") and a.size == shape[0]:
        a = a.reshape(shape)  # row or column vectors are both fine
    if a.shape != shape:
        raise ValueError(f"{type(sc).__name__} {sc.name!r}: {name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{type(sc).__name__} {sc.name!r}: {name} must be finite")
    a.setflags(write=False)
    object.__setattr__(sc, name, a)
    return a


def _check_common(sc, n: int, m: int) -> None:
    """Agent count matches the graphs, the gains' order matches m, time is positive."""
    if sc.schedule.n_agents != n:
        raise ValueError(
            f"{type(sc).__name__} {sc.name!r}: the graphs have {sc.schedule.n_agents} agents, the initial state {n}"
        )
    if sc.gains.m != m:
        raise ValueError(
            f"{type(sc).__name__} {sc.name!r}: the gains are for order m = {sc.gains.m}, the agents have m = {m}"
        )
    for name in ("duration", "dt"):
        v = getattr(sc, name)
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{type(sc).__name__} {sc.name!r}: {name} must be positive, got {v}")


def _leading(sc, name: str, cols: int | None = None) -> tuple[int, int]:
    a = np.asarray(getattr(sc, name), dtype=float)
    if a.ndim != 2 or a.shape[0] < 1 or (cols is not None and a.shape[1] != cols):
        want = f"(N, {cols})" if cols is not None else "(N, m)"
        raise ValueError(f"{type(sc).__name__} {sc.name!r}: {name} must have shape {want}, got {a.shape}")
    return a.shape


def graphs_from_edges(n: int, edge_lists: Iterable[Iterable[tuple]]) -> tuple[Digraph, ...]:
    """One :class:`Digraph` per edge list, named G1, G2, ...; edges ``(receiver, sender[, weight])``, 1-based."""
    return tuple(Digraph.from_edges(n, e, name=f"G{k + 1}") for k, e in enumerate(edge_lists))


@dataclass(frozen=True, eq=False)
class RobotScenario:
    """N flexible-joint arms under the consensus protocol via feedback linearisation.

    ``q0`` is ``(N, 4)``: ``(q_link, dq_link, q_rotor, dq_rotor)`` in rad and rad/s.

    The ideal run of the paper (state feedback, Theorem 1) unless these say otherwise
    (:mod:`mjconsensus.scenarios.robot_effects`, docs/robots.md):
      sensing: what each controller measures; ``measure = "link_angle"`` runs an observer.
      K3: ``(4,)`` the observer gain (``ds/dt = (A + K3 C) s + B u - K3 y``, ``C = e1``), given
        exactly when ``sensing.measure == "link_angle"``.
      s0: ``(N, 4)`` initial estimates, or None: each arm's first measured link angle, then zeros.
      controller, network, plant: sampling and actuation delay; message delay and loss; the
        simulated arms' damping, friction, armature, motor saturation and parameter mismatch.
      arms: one :class:`RobotParams` per arm when the arms are not alike (``params`` is then
        arm 1's, and all share its gravity); None: every arm is ``params``. Each arm's
        controller uses its own arm's nominal values.
      models: one :class:`~mjconsensus.scenarios.arm_models.ArmModel` per arm when the arms are
        read from MJCF files (``[agent] model``; ``params`` and ``arms`` are then what was read);
        None: the shipped arm, with ``params`` written into it.
    """

    name: str
    params: RobotParams
    gains: ChainGains
    schedule: Schedule
    q0: np.ndarray
    duration: float
    dt: float = 1e-3
    integrator: str = "RK4"
    torque_limit: float | None = None
    description: str = ""
    seed: int | None = None
    engine: str | None = None
    outputs: dict = field(default_factory=dict)
    unproven: tuple[str, ...] | None = None
    sensing: Sensing = field(default_factory=Sensing)
    K3: np.ndarray | None = None
    s0: np.ndarray | None = None
    controller: ControllerTiming = field(default_factory=ControllerTiming)
    network: Network = field(default_factory=Network)
    plant: Plant = field(default_factory=Plant)
    arms: tuple[RobotParams, ...] | None = None
    models: tuple[ArmModel, ...] | None = None
    kind: str = field(default="robot", init=False)
    simulated_arms: tuple[RobotParams, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n, _ = _leading(self, "q0", 4)
        _array(self, "q0", (n, 4))
        _check_common(self, n, 4)
        if self.integrator not in INTEGRATORS:
            raise ValueError(
                f"RobotScenario {self.name!r}: integrator must be one of {', '.join(INTEGRATORS)}, "
                f"got {self.integrator!r}"
            )
        if self.torque_limit is not None and not self.torque_limit > 0:
            raise ValueError(f"RobotScenario {self.name!r}: torque_limit must be positive, got {self.torque_limit}")
        for name, cls in (
            ("sensing", Sensing),
            ("controller", ControllerTiming),
            ("network", Network),
            ("plant", Plant),
        ):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"RobotScenario {self.name!r}: {name} must be a {cls.__name__}")
        if self.sensing.observer and self.K3 is None:
            raise EffectError("observer", 'missing: sensing.measure = "link_angle" needs an observer gain K3')
        if self.K3 is not None:
            if not self.sensing.observer:
                raise EffectError(
                    "observer", 'expected no observer: the arms measure their joints (sensing.measure = "joints")'
                )
            _array(self, "K3", (4,))
        if self.s0 is not None:
            if self.K3 is None:
                raise EffectError("initial.estimate", "expected no initial estimate: no observer runs")
            _array(self, "s0", (n, 4))
        if self.arms is not None:
            arms = tuple(self.arms)
            if len(arms) != n or not all(isinstance(a, RobotParams) for a in arms):
                raise ValueError(f"RobotScenario {self.name!r}: arms must be {n} RobotParams, one per arm")
            if arms[0] != self.params:
                raise ValueError(f"RobotScenario {self.name!r}: params must be arm 1's, arms[0]")
            if any(a.gravity != self.params.gravity for a in arms):
                raise EffectError("agent.gravity", "expected one gravity for all arms (they share one world)")
            object.__setattr__(self, "arms", arms)
        if self.models is not None:
            models = tuple(self.models)
            if len(models) != n or not all(isinstance(a, ArmModel) for a in models):
                raise ValueError(f"RobotScenario {self.name!r}: models must be {n} ArmModel, one per arm")
            if any(a.params != p for a, p in zip(models, self.nominal_arms)):
                raise ValueError(f"RobotScenario {self.name!r}: the arms' params must be those read from their models")
            object.__setattr__(self, "models", models)
        problem = timing_problem(self.controller, self.network, self.dt, self.schedule)
        if problem is not None:
            raise problem
        object.__setattr__(self, "simulated_arms", plant_arms(self.nominal_arms, self.plant))

    @property
    def n_agents(self) -> int:
        return self.q0.shape[0]

    @property
    def observer(self) -> bool:
        """An observer runs: the arms measure their link angle only."""
        return self.K3 is not None

    @property
    def nominal_arms(self) -> tuple[RobotParams, ...]:
        """Each arm's ``[agent]`` values: what its controller assumes."""
        return self.arms if self.arms is not None else (self.params,) * self.n_agents

    @property
    def model_files(self) -> tuple[Path, ...] | None:
        """Each arm's model file (None: the shipped arm, for every arm)."""
        return None if self.models is None else tuple(Path(a.path) for a in self.models)

    @property
    def arm_params(self) -> ArmParams:
        """The nominal values side by side (``(N,)`` arrays), for the robot formulas."""
        return ArmParams.of(self.nominal_arms)

    @property
    def plant_params(self) -> ArmParams:
        """The simulated arms' values (the nominal ones unless ``plant.mismatch``)."""
        return ArmParams.of(self.simulated_arms)


@dataclass(frozen=True, eq=False)
class ChainScenario:
    """High-order integrator chain; state feedback, or observer-based if ``K3`` is given."""

    name: str
    gains: ChainGains
    schedule: Schedule
    x0: np.ndarray
    duration: float
    dt: float = 1e-3
    C: np.ndarray | None = None
    K3: np.ndarray | None = None
    s0: np.ndarray | None = None
    description: str = ""
    seed: int | None = None
    engine: str | None = None
    outputs: dict = field(default_factory=dict)
    unproven: tuple[str, ...] | None = None
    kind: str = field(default="chain", init=False)

    def __post_init__(self) -> None:
        n, m = _leading(self, "x0")
        _array(self, "x0", (n, m))
        _check_common(self, n, m)
        if self.K3 is not None:
            if self.C is None:
                raise ValueError(f"ChainScenario {self.name!r}: an observer (K3) needs the output matrix C")
            _array(self, "C", (m,))
            _array(self, "K3", (m,))
            if self.s0 is None:
                object.__setattr__(self, "s0", np.zeros((n, m)))
            _array(self, "s0", (n, m))

    @property
    def n_agents(self) -> int:
        return self.x0.shape[0]

    @property
    def observer(self) -> bool:
        return self.K3 is not None


@dataclass(frozen=True, eq=False)
class LTIScenario:
    """General single-input LTI agents with the observer-based protocol (eq. tmp7)."""

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    gains: ChainGains
    K3: np.ndarray
    schedule: Schedule
    x0: np.ndarray
    s0: np.ndarray
    duration: float
    dt: float = 1e-3
    description: str = ""
    seed: int | None = None
    engine: str | None = None
    outputs: dict = field(default_factory=dict)
    unproven: tuple[str, ...] | None = None
    kind: str = field(default="lti", init=False)

    def __post_init__(self) -> None:
        n, m = _leading(self, "x0")
        for name, shape in (("x0", (n, m)), ("s0", (n, m)), ("A", (m, m)), ("B", (m,)), ("C", (m,)), ("K3", (m,))):
            _array(self, name, shape)
        _check_common(self, n, m)

    @property
    def n_agents(self) -> int:
        return self.x0.shape[0]

    @property
    def canonical(self):
        return canonical_transform(self.A, self.B)


@dataclass(frozen=True, eq=False)
class DiscreteScenario:
    """Discrete-time chain with the observer-based protocol (eq. discreteobserverprotocol).

    ``duration`` and ``dt`` are in steps (``dt`` = 1).
    """

    name: str
    gains: DiscreteGains
    K6: np.ndarray
    C: np.ndarray
    schedule: Schedule
    x0: np.ndarray
    z0: np.ndarray
    duration: int
    seed: int | None = None
    description: str = ""
    engine: str | None = None
    outputs: dict = field(default_factory=dict)
    unproven: tuple[str, ...] | None = None
    dt: int = field(default=1, init=False)
    kind: str = field(default="discrete", init=False)

    def __post_init__(self) -> None:
        n, m = _leading(self, "x0")
        for name, shape in (("x0", (n, m)), ("z0", (n, m)), ("C", (m,)), ("K6", (m,))):
            _array(self, name, shape)
        _check_common(self, n, m)
        if int(self.duration) != self.duration:
            raise ValueError(f"DiscreteScenario {self.name!r}: duration is a number of steps, got {self.duration}")

    @property
    def n_agents(self) -> int:
        return self.x0.shape[0]


Scenario = RobotScenario | ChainScenario | LTIScenario | DiscreteScenario
