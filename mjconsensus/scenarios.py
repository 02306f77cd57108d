"""The paper's three examples as named scenarios, read as SPEC.md says.

Agents are numbered 1..N in edge lists (paper numbering) and 0..N-1 in arrays.

The named scenarios are loaded from the TOML files in ``mjconsensus/scenario_files``
(see :mod:`mjconsensus.config` and the README (section "Scenario files")); the factories
``example1/2/3`` below hold the same data in Python and a test keeps the two equal.

Fields every scenario has besides its model (all optional):
  seed: seed of the random initial state, if it was drawn (recorded in every output).
  engine: preferred engine ("reference" or "mujoco"); None means the runner's default.
  outputs: output paths from the scenario file, keys among "summary", "rrd", "plot", "video".
  unproven: the theorem conditions that do not hold, as sentences; ``()`` if all were
    checked and hold, None if never checked (built in Python, not loaded from a file).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .gains import ChainGains, DiscreteGains, canonical_transform, chain_matrices
from .graphs import Digraph
from .robot import RobotParams
from .schedules import PeriodicSchedule, Schedule

__all__ = [
    "RobotScenario",
    "ChainScenario",
    "LTIScenario",
    "DiscreteScenario",
    "Scenario",
    "example1",
    "example2",
    "example3",
    "NAMED",
    "FACTORIES",
    "get_named",
    "EXAMPLE1_GRAPHS",
    "RING_GRAPHS",
    "ENGINES",
    "INTEGRATORS",
]

ENGINES = ("reference", "mujoco")
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")  # MuJoCo's, for robot scenarios

# Example 1 (paper numbering, receiver <- sender).
EXAMPLE1_GRAPHS = (
    ((2, 1), (4, 1), (5, 3)),
    ((1, 5), (2, 3), (2, 4)),
    ((3, 2), (3, 4), (4, 5)),
)
# Examples 2 and 3: the figure is missing; SPEC.md's choice, one edge each.
RING_GRAPHS = (((2, 1),), ((3, 2),), ((4, 3),), ((1, 4),))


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
        raise ValueError(f"{type(sc).__name__} {sc.name!r}: the graphs have {sc.schedule.n_agents} agents, "
                         f"the initial state {n}")
    if sc.gains.m != m:
        raise ValueError(f"{type(sc).__name__} {sc.name!r}: the gains are for order m = {sc.gains.m}, the agents have m = {m}")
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


def graphs_from_edges(n: int, edge_lists) -> tuple[Digraph, ...]:
    return tuple(Digraph.from_edges(n, e, name=f"G{k + 1}") for k, e in enumerate(edge_lists))


@dataclass(frozen=True, eq=False)
class RobotScenario:
    """N flexible-joint arms under the state-feedback protocol via feedback linearisation.

    ``q0`` is ``(N, 4)``: ``(q_link, dq_link, q_rotor, dq_rotor)`` in rad and rad/s.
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
    kind: str = field(default="robot", init=False)

    def __post_init__(self) -> None:
        n, _ = _leading(self, "q0", 4)
        _array(self, "q0", (n, 4))
        _check_common(self, n, 4)
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"RobotScenario {self.name!r}: integrator must be one of {', '.join(INTEGRATORS)}, "
                             f"got {self.integrator!r}")
        if self.torque_limit is not None and not self.torque_limit > 0:
            raise ValueError(f"RobotScenario {self.name!r}: torque_limit must be positive, got {self.torque_limit}")

    @property
    def n_agents(self) -> int:
        return self.q0.shape[0]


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


def example1(*, duration: float = 60.0, dt: float = 1e-3) -> RobotScenario:
    q_link = np.array([2.5, 1.9, -2.4, 1.57, -3.14])
    q_rotor = np.array([1.5, 3.14, -2.6, -1.5, 0.0])
    q0 = np.stack([q_link, np.zeros(5), q_rotor, np.zeros(5)], axis=1)
    return RobotScenario(
        name="example1",
        params=RobotParams(),
        gains=ChainGains([1.0, 3.0, 3.0]),
        schedule=PeriodicSchedule(graphs_from_edges(5, EXAMPLE1_GRAPHS), 0.1),
        q0=q0,
        duration=duration,
        dt=dt,
        description="Five single-link flexible-joint robots, sigma(t) = mod(10t, 3) + 1 (paper Example 1)",
    )


AIRCRAFT_A = np.array([[0.0, 1, 0, 0], [-4, -4, 0, 0], [0, 0, 0, 1], [6, 0, 0, 0]])
AIRCRAFT_B = np.array([0.0, 3, 0, -1])
AIRCRAFT_C = np.array([0.0, 0, 1, 0])
AIRCRAFT_K3 = np.array([1 / 3, -2 / 3, -6, -7])
# What the paper prints as T_g^{-1} (the inverse of the canonical transform).
AIRCRAFT_T_INV_PRINTED = np.array([[0.0, 0, 3, 0], [0, 0, 0, 3], [14, -4, -1, 0], [0, 14, -4, -1]])


def example2(*, duration: float = 120.0, dt: float = 1e-2) -> LTIScenario:
    h = np.array([8000.0, 6500, 7000, 5000])
    h_est = np.array([10000.0, 7000, 6000, 4000])
    x0 = np.zeros((4, 4))
    x0[:, 2] = h
    s0 = np.zeros((4, 4))
    s0[:, 2] = h_est
    return LTIScenario(
        name="example2",
        A=AIRCRAFT_A,
        B=AIRCRAFT_B,
        C=AIRCRAFT_C,
        gains=ChainGains([1.0, 3.0, 3.0]),
        K3=AIRCRAFT_K3,
        schedule=PeriodicSchedule(graphs_from_edges(4, RING_GRAPHS), 0.1),
        x0=x0,
        s0=s0,
        duration=duration,
        dt=dt,
        description="Four aircraft, altitude measured, sigma(t) = mod(10t, 4) + 1 over a ring split in four (paper Example 2)",
    )


def example3(*, duration: int = 160, seed: int = 2014) -> DiscreteScenario:
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-10.0, 10.0, size=(4, 4))
    gains = DiscreteGains([1 / 8, 3 / 4, 3 / 2])
    return DiscreteScenario(
        name="example3",
        gains=gains,
        K6=np.array([-2.0, -3 / 2, -1 / 2, -1 / 16]),
        C=np.array([1.0, 0, 0, 0]),
        schedule=PeriodicSchedule(graphs_from_edges(4, RING_GRAPHS), 1),
        x0=x0,
        z0=np.zeros((4, 4)),
        duration=duration,
        seed=seed,
        description="Four discrete-time 4th-order agents, sigma[k] = mod(k, 4) + 1 (paper Example 3)",
    )


FACTORIES = {"example1": example1, "example2": example2, "example3": example3}


def get_named(name: str, *, allow_unproven: bool = False, **overrides) -> Scenario:
    """Load the shipped scenario file ``scenario_files/<name>.toml``, validated.

    ``overrides`` (``duration``, ``dt``, ``seed``; None values are ignored) replace the
    file's ``duration``, ``dt`` and ``[initial].seed`` before validation. An unknown name
    raises :class:`~mjconsensus.config.UnknownScenarioError` (a ScenarioError and a KeyError).
    """
    from .config import load_named

    return load_named(name, allow_unproven=allow_unproven, overrides=overrides)


def _shipped_names() -> list[str]:
    from importlib import resources

    folder = resources.files("mjconsensus.scenario_files")
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


# name -> loader with the factories' keyword overrides; every entry reads its file.
NAMED = {name: partial(get_named, name) for name in _shipped_names()}
