"""Single-link flexible-joint robot (Example 1): parameters, feedback linearisation.

Equations of motion (paper eq. robotic; docs/paper.md: ``I`` is the link's inertia about the
joint axis, ``J`` the rotor's)::

    I q1'' + M g L sin q1 + k (q1 - q2) = 0
    J q2'' - k (q1 - q2) = tau

State map (eq. robotdynamics): ``x = (q1, q1', q1'', q1''')`` written in joint variables::

    x3 = -(M g L sin q1 + k (q1 - q2)) / I
    x4 = -(M g L q1' cos q1 + k (q1' - q2')) / I

Differentiating ``x4`` and solving ``dx4/dt = u`` for ``tau`` gives (docs/paper.md: the printed
eq. robotcontrol has the sign of its last term wrong)::

    tau = (I J / k) (u - (MgL/I) sin q1 (q1'^2 + (MgL/I) cos q1 + k/I)
                       - (k/I) (q1 - q2) (k/I + k/J + (MgL/I) cos q1))
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, fields

import numpy as np

Values = np.ndarray | float  # a joint quantity: one per arm ``(N,)``, a batch ``(T, N)``, or a number

__all__ = [
    "RobotParams",
    "ArmParams",
    "Values",
    "state_from_joints",
    "joints_from_state",
    "linearising_torque",
    "joint_accelerations",
    "static_rotor_angle",
    "torque_limit_reason",
    "INERTIA_RTOL",
    "below_point_mass",
    "MIN_INERTIA",
]

# The smallest rotor or link inertia a scenario file may give [kg m^2]. MuJoCo's factorisation of
# the mass matrix (mj_factorI) warns INERTIA and clamps any pivot below mjMINVAL = 1e-15. For an
# arm the pivots are J and I, as MuJoCo computes them, with a rounding error of about 1e-16 times
# the arm's other inertia terms (J = 1e-15 comes out as 9.99e-16 and warns). A floor of
# 1000 mjMINVAL keeps the pivots well above the clamp (J = 1e-12 comes out within 1.3e-6 of J).
MIN_INERTIA = 1e-12

# I >= M L^2 is compared to this relative tolerance: M * L * L rounds (1.5 * 0.8 * 0.8 is
# 0.9600000000000002), and a point-mass link, I = M L^2 exactly, must not be refused for it.
INERTIA_RTOL = 1e-12


def below_point_mass(link_inertia: float, ml2: float) -> bool:
    """``I < M L^2`` beyond the rounding of ``M L^2`` (:data:`INERTIA_RTOL`): no rigid link has it."""
    return link_inertia < ml2 * (1 - INERTIA_RTOL)


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of one arm, SI units (angles in radians).

    Attributes:
      mass: link mass M [kg].
      gravity: g [m/s^2], magnitude (may be 0).
      rotor_inertia: J [kg m^2], rotor inertia about the joint axis.
      link_inertia: I [kg m^2], link inertia about the joint axis (includes M L^2).
      com_length: L [m], distance from the joint axis to the link's centre of mass.
      stiffness: k [N m/rad], torsional spring between rotor and link.
    """

    mass: float = 1.5
    gravity: float = 9.8
    rotor_inertia: float = 3.2
    link_inertia: float = 1.0
    com_length: float = 0.8
    stiffness: float = 2.5

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float, np.floating, np.integer)) or isinstance(v, bool):
                raise TypeError(f"{f.name} must be a number, got {type(v).__name__}")
            if not np.isfinite(v):
                raise ValueError(f"{f.name} must be finite, got {v}")
            if f.name == "gravity":
                if v < 0:
                    raise ValueError(f"gravity is a magnitude and must be >= 0, got {v}")
            elif v <= 0:
                raise ValueError(f"{f.name} must be positive, got {v}")
        ml2 = self.mass * self.com_length**2
        if below_point_mass(self.link_inertia, ml2):
            raise ValueError(
                f"link_inertia I = {self.link_inertia} must be at least M L^2 = {ml2:g} (to a relative "
                f"{INERTIA_RTOL:g}; it is the inertia about the joint axis)"
            )

    @property
    def mgl(self) -> float:
        return self.mass * self.gravity * self.com_length


@dataclass(frozen=True, eq=False)
class ArmParams:
    """The parameters of N arms side by side: each attribute of :class:`RobotParams` as an ``(N,)`` array.

    The formulas of this module take it wherever they take a :class:`RobotParams`: its arrays
    broadcast over the last (arm) axis of the joint arrays, so arm ``i`` uses its own values.
    Build it with :meth:`of` (one :class:`RobotParams` per arm, each validated) or :meth:`uniform`.
    """

    mass: np.ndarray
    gravity: np.ndarray
    rotor_inertia: np.ndarray
    link_inertia: np.ndarray
    com_length: np.ndarray
    stiffness: np.ndarray

    @classmethod
    def of(cls, arms: Iterable[RobotParams]) -> ArmParams:
        """One :class:`RobotParams` per arm, arm 1 first."""
        arms = tuple(arms)
        if not arms or not all(isinstance(a, RobotParams) for a in arms):
            raise TypeError("ArmParams.of needs one RobotParams per arm")
        values = {}
        for f in fields(RobotParams):
            a = np.array([getattr(p, f.name) for p in arms], dtype=float)
            a.setflags(write=False)
            values[f.name] = a
        return cls(**values)

    @classmethod
    def uniform(cls, params: RobotParams, n: int) -> ArmParams:
        """``n`` arms alike."""
        return cls.of((params,) * int(n))

    def __len__(self) -> int:
        return len(self.mass)

    def arm(self, i: int) -> RobotParams:
        """Arm ``i``'s parameters (0-based)."""
        return RobotParams(**{f.name: float(getattr(self, f.name)[i]) for f in fields(RobotParams)})

    @property
    def mgl(self) -> np.ndarray:
        return self.mass * self.gravity * self.com_length


def state_from_joints(q1: Values, dq1: Values, q2: Values, dq2: Values, p: RobotParams | ArmParams) -> np.ndarray:
    """``x = (x1, x2, x3, x4)`` of eq. robotdynamics. Inputs ``(N,)``; returns ``(N, 4)``."""
    I, k, mgl = p.link_inertia, p.stiffness, p.mgl
    x3 = -(mgl * np.sin(q1) + k * (q1 - q2)) / I
    x4 = -(mgl * dq1 * np.cos(q1) + k * (dq1 - dq2)) / I
    return np.stack([q1, dq1, x3, x4], axis=-1)


def joints_from_state(x: np.ndarray, p: RobotParams | ArmParams) -> np.ndarray:
    """Inverse of :func:`state_from_joints`: ``(..., 4)`` x to ``(..., 4)`` ``(q1, dq1, q2, dq2)``."""
    I, k, mgl = p.link_inertia, p.stiffness, p.mgl
    q1, dq1, x3, x4 = np.moveaxis(np.asarray(x, float), -1, 0)
    q2 = q1 + (I * x3 + mgl * np.sin(q1)) / k
    dq2 = dq1 + (I * x4 + mgl * dq1 * np.cos(q1)) / k
    return np.stack([q1, dq1, q2, dq2], axis=-1)


def linearising_torque(
    q1: Values, dq1: Values, q2: Values, dq2: Values, u: Values, p: RobotParams | ArmParams
) -> np.ndarray:
    """Torque ``tau`` that makes ``dx4/dt = u`` exactly (corrected eq. robotcontrol)."""
    I, J, k, mgl = p.link_inertia, p.rotor_inertia, p.stiffness, p.mgl
    g_i = mgl / I
    c = np.cos(q1)
    return (I * J / k) * (
        u - g_i * np.sin(q1) * (dq1**2 + g_i * c + k / I) - (k / I) * (q1 - q2) * (k / I + k / J + g_i * c)
    )


def joint_accelerations(
    q1: Values, dq1: Values, q2: Values, dq2: Values, tau: Values, p: RobotParams | ArmParams
) -> tuple[np.ndarray, np.ndarray]:
    """``(q1'', q2'')`` from the equations of motion (eq. robotic)."""
    spring = p.stiffness * (q1 - q2)
    ddq1 = -(p.mgl * np.sin(q1) + spring) / p.link_inertia
    ddq2 = (tau + spring) / p.rotor_inertia
    return np.asarray(ddq1), np.asarray(ddq2)


def torque_limit_reason(peak: float, limit: float) -> str:
    """Why a run stopped at a scenario's torque limit (the same words from both engines)."""
    return f"a torque of {peak:.4g} N m exceeded the limit of {limit:g} N m"


def static_rotor_angle(q1: Values, p: RobotParams | ArmParams) -> np.ndarray:
    """Rotor angle holding the link still at ``q1``: ``q2 = q1 + M g L sin(q1) / k``."""
    return q1 + p.mgl * np.sin(q1) / p.stiffness
