"""The paper's three examples in Python, read as docs/paper.md says.

The shipped scenario files (``mjconsensus/scenarios/files/example*.toml``) hold the same data;
a test keeps the two equal. Agents are numbered 1..N in edge lists (paper numbering).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mjconsensus.scenarios.types import DiscreteScenario, LTIScenario, RobotScenario, Scenario, graphs_from_edges
from mjconsensus.theory.gains import ChainGains, DiscreteGains
from mjconsensus.theory.robot import RobotParams
from mjconsensus.theory.schedules import PeriodicSchedule

__all__ = [
    "example1",
    "example2",
    "example3",
    "FACTORIES",
    "EXAMPLE1_GRAPHS",
    "RING_GRAPHS",
    "AIRCRAFT_A",
    "AIRCRAFT_B",
    "AIRCRAFT_C",
    "AIRCRAFT_K3",
    "AIRCRAFT_T_INV_PRINTED",
]

# Example 1 (paper numbering, receiver <- sender).
EXAMPLE1_GRAPHS = (
    ((2, 1), (4, 1), (5, 3)),
    ((1, 5), (2, 3), (2, 4)),
    ((3, 2), (3, 4), (4, 5)),
)
# Examples 2 and 3: the paper's figure is missing; our choice (docs/paper.md), one edge each.
RING_GRAPHS = (((2, 1),), ((3, 2),), ((4, 3),), ((1, 4),))


def example1(*, duration: float = 60.0, dt: float = 1e-3) -> RobotScenario:
    """The paper's Example 1: five flexible-joint arms, state feedback via feedback linearisation.

    All numbers in SI radians (docs/paper.md), ``sigma(t) = mod(10 t, 3) + 1`` (dwell 0.1 s),
    gains ``a = (1, 3, 3)``. ``duration`` and ``dt`` in seconds.
    """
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
    """The paper's Example 2: four aircraft (general LTI agents), altitude measured, protocol tmp7.

    The four graphs are one edge each of a directed ring (the paper's figure is missing),
    ``sigma(t) = mod(10 t, 4) + 1``. ``duration`` and ``dt`` in seconds.
    """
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
        description=(
            "Four aircraft, altitude measured, sigma(t) = mod(10t, 4) + 1 over a ring split in four (paper Example 2)"
        ),
    )


def example3(*, duration: int = 160, seed: int = 2014) -> DiscreteScenario:
    """The paper's Example 3: four discrete-time 4th-order agents with observers.

    ``sigma[k] = mod(k, 4) + 1`` over Example 2's graphs; the initial states are drawn uniformly
    in [-10, 10) with ``numpy.random.default_rng(seed)``. ``duration`` in steps.
    """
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


FACTORIES: dict[str, Callable[..., Scenario]] = {"example1": example1, "example2": example2, "example3": example3}
