"""The MuJoCo world of Example 1: N flexible-joint arms composed with dm_control's PyMJCF.

One arm is one MJCF file (``models/flexible_joint_arm.xml``); the world is
``models/scene.xml`` with one mount site per arm, and each arm is attached to its site, so
its names are prefixed ``arm_<i>/`` with ``i = 1..N`` (the paper's numbering).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from mjconsensus.scenarios.robot_effects import Plant
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.theory.robot import RobotParams

__all__ = ["model_path", "arm_model", "build_world", "ArmsWorld", "ARM_SPACING_M", "MOUNT_HEIGHT_M"]

ARM_SPACING_M = 2.4  # arms in a row along x; each link sweeps a circle of radius 1 m
MOUNT_HEIGHT_M = 1.3


def model_path(name: str) -> Path:
    """Path of an MJCF file in ``models/`` (installed as package data ``mjconsensus.models``)."""
    try:
        p = resources.files("mjconsensus.models") / name
        if p.is_file():
            return Path(str(p))
    except ModuleNotFoundError:
        pass
    p = Path(__file__).resolve().parents[2] / "models" / name
    if not p.is_file():
        raise FileNotFoundError(f"model file {name!r} not found (looked in the package and in {p.parent})")
    return p


OBSERVER_STATES = 4  # observer_1..observer_4 in the arm's MJCF: one activation per component of s


def arm_model(
    params: RobotParams, *, plant: Plant | None = None, observer: bool = False, name: str = "arm"
) -> mjcf.RootElement:
    """One arm with the scenario's physical parameters written into it.

    Link: mass M with its centre at distance L below the axis, inertia I about the axis
    (so ``I - M L^2`` about the centre of mass). Rotor: inertia J about the axis, centre
    of mass on the axis (gravity exerts no torque on it). Spring: tendon stiffness k.
    ``plant`` (the ``[plant]`` section): joint damping and dry friction on link and rotor,
    rotor armature, and the motor's control range (``ctrllimited``) for a saturating motor.
    ``observer``: keep the four zero-force observer actuators (removed otherwise).
    """
    arm = mjcf.from_path(str(model_path("flexible_joint_arm.xml")))
    arm.model = name
    I_com = params.link_inertia - params.mass * params.com_length**2
    link = arm.find("body", "link")
    link.inertial.mass = params.mass
    link.inertial.pos = (0.0, 0.0, -params.com_length)
    # Only the axis (y) inertia matters for a hinge; keep the others equal. A point mass
    # (I = M L^2) gets a negligible positive inertia about its centre, which MuJoCo requires.
    link.inertial.diaginertia = (max(I_com, 1e-9),) * 3
    arm.find("geom", "bob").pos = (0.0, 0.0, -params.com_length)
    rotor = arm.find("body", "rotor")
    rotor.inertial.diaginertia = (params.rotor_inertia,) * 3
    arm.find("tendon", "spring").stiffness = params.stiffness
    plant = Plant() if plant is None else plant
    for joint in ("link", "rotor"):
        j = arm.find("joint", joint)
        j.damping = plant.damping
        j.frictionloss = plant.frictionloss
    arm.find("joint", "rotor").armature = plant.armature
    if plant.saturates:
        motor = arm.find("actuator", "motor")
        motor.ctrllimited = True
        motor.ctrlrange = (-plant.torque_saturation, plant.torque_saturation)
    if not observer:
        for k in range(1, OBSERVER_STATES + 1):
            arm.find("actuator", f"observer_{k}").remove()
    return arm


def _per_arm(params: RobotParams | Sequence[RobotParams], n_arms: int) -> tuple[RobotParams, ...]:
    if isinstance(params, RobotParams):
        return (params,) * int(n_arms)
    arms = tuple(params)
    if len(arms) != n_arms:
        raise ValueError(f"expected one RobotParams per arm ({n_arms}), got {len(arms)}")
    if len({a.gravity for a in arms}) > 1:
        raise ValueError("the arms share one world, so they must have one gravity")
    return arms


def build_world(
    params: RobotParams | Sequence[RobotParams],
    n_arms: int,
    *,
    dt: float = 1e-3,
    integrator: str = "RK4",
    plant: Plant | None = None,
    observer: bool = False,
) -> mjcf.RootElement:
    """The scene with ``n_arms`` arms attached to mount sites in a row along x.

    ``params``: one :class:`RobotParams` for all arms or one per arm (arm 1 first); ``plant``
    and ``observer`` as in :func:`arm_model`.
    """
    if int(n_arms) != n_arms or n_arms < 1:
        raise ValueError(f"n_arms must be a positive integer, got {n_arms!r}")
    arms = _per_arm(params, int(n_arms))
    scene = mjcf.from_path(str(model_path("scene.xml")))
    scene.option.timestep = dt
    scene.option.integrator = integrator
    scene.option.gravity = (0.0, 0.0, -arms[0].gravity)
    x0 = -(n_arms - 1) * ARM_SPACING_M / 2
    for i in range(1, int(n_arms) + 1):
        site = scene.worldbody.add(
            "site", name=f"mount_{i}", pos=(x0 + (i - 1) * ARM_SPACING_M, 0, MOUNT_HEIGHT_M), size=(0.01,)
        )
        site.attach(arm_model(arms[i - 1], plant=plant, observer=observer, name=f"arm_{i}"))
    if n_arms > 5:  # pull the camera back so a long row stays in view
        cam = scene.find("camera", "front")
        cam.pos = (0.0, -8.6 * n_arms / 5, 1.5)
    return scene


@dataclass(frozen=True, eq=False)
class ArmsWorld:
    """A compiled world with name-bound index arrays (one entry per arm, arm 1 first).

    Attributes:
      model, data: the compiled ``mujoco.MjModel`` / ``mujoco.MjData``.
      physics: the dm_control ``mjcf.Physics`` they belong to.
      link_qpos, rotor_qpos, link_dof, rotor_dof, actuator: ``(N,)`` int index arrays.
      link_sensor: ``(N,)`` address in ``sensordata`` of each arm's link-angle sensor.
      observer_act, observer_ctrl: ``(N,)`` the address in ``act`` and the actuator (``ctrl``)
        index of each arm's ``observer_1``, its four states being consecutive; None without observers.
    """

    mjcf_model: mjcf.RootElement
    physics: object
    model: mujoco.MjModel
    data: mujoco.MjData
    link_qpos: np.ndarray
    rotor_qpos: np.ndarray
    link_dof: np.ndarray
    rotor_dof: np.ndarray
    actuator: np.ndarray
    link_sensor: np.ndarray
    observer_act: np.ndarray | None = None
    observer_ctrl: np.ndarray | None = None

    @classmethod
    def create(
        cls,
        params: RobotParams | Sequence[RobotParams],
        n_arms: int,
        *,
        dt: float = 1e-3,
        integrator: str = "RK4",
        plant: Plant | None = None,
        observer: bool = False,
    ) -> ArmsWorld:
        """Build and compile the world (arguments as in :func:`build_world`)."""
        scene = build_world(params, n_arms, dt=dt, integrator=integrator, plant=plant, observer=observer)
        physics = mjcf.Physics.from_mjcf_model(scene)
        m, d = physics.model.ptr, physics.data.ptr
        # A diverging run must stop with a message, not be reset silently.
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET

        def ids(kind, suffix):
            return np.array([mujoco.mj_name2id(m, kind, f"arm_{i}/{suffix}") for i in range(1, n_arms + 1)])

        jl, jr = ids(mujoco.mjtObj.mjOBJ_JOINT, "link"), ids(mujoco.mjtObj.mjOBJ_JOINT, "rotor")
        obs_act = obs_ctrl = None
        if observer:
            first = [ids(mujoco.mjtObj.mjOBJ_ACTUATOR, f"observer_{k}") for k in range(1, OBSERVER_STATES + 1)]
            act = np.stack([m.actuator_actadr[a] for a in first], axis=1)
            if not (np.all(np.diff(act, axis=1) == 1) and np.all(np.diff(np.stack(first, axis=1), axis=1) == 1)):
                raise RuntimeError("the observer actuators of an arm did not compile to consecutive states")
            obs_act, obs_ctrl = act[:, 0].copy(), first[0].copy()
        return cls(
            scene,
            physics,
            m,
            d,
            link_qpos=m.jnt_qposadr[jl].copy(),
            rotor_qpos=m.jnt_qposadr[jr].copy(),
            link_dof=m.jnt_dofadr[jl].copy(),
            rotor_dof=m.jnt_dofadr[jr].copy(),
            actuator=ids(mujoco.mjtObj.mjOBJ_ACTUATOR, "motor"),
            link_sensor=m.sensor_adr[ids(mujoco.mjtObj.mjOBJ_SENSOR, "link_angle")].copy(),
            observer_act=obs_act,
            observer_ctrl=obs_ctrl,
        )

    @classmethod
    def for_scenario(
        cls, scenario: RobotScenario, *, dt: float | None = None, integrator: str | None = None
    ) -> ArmsWorld:
        """The world a robot scenario runs in: its simulated arms, ``[plant]``, and observers if any."""
        return cls.create(
            scenario.simulated_arms,
            scenario.n_agents,
            dt=scenario.dt if dt is None else dt,
            integrator=scenario.integrator if integrator is None else integrator,
            plant=scenario.plant,
            observer=scenario.observer,
        )

    @property
    def has_observers(self) -> bool:
        return self.observer_act is not None

    @property
    def n_arms(self) -> int:
        return len(self.link_qpos)

    # Named readouts (rad, rad/s).
    def link_angles(self) -> np.ndarray:
        """``(N,)`` link angles [rad]."""
        return self.data.qpos[self.link_qpos].copy()

    def rotor_angles(self) -> np.ndarray:
        """``(N,)`` rotor angles [rad]."""
        return self.data.qpos[self.rotor_qpos].copy()

    def link_velocities(self) -> np.ndarray:
        """``(N,)`` link velocities [rad/s]."""
        return self.data.qvel[self.link_dof].copy()

    def rotor_velocities(self) -> np.ndarray:
        """``(N,)`` rotor velocities [rad/s]."""
        return self.data.qvel[self.rotor_dof].copy()

    def base_positions(self) -> np.ndarray:
        """``(N, 3)`` world positions of the arms' bases (their joint axes) [m]; the bases never move."""
        ids = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"arm_{i}/base") for i in range(1, self.n_arms + 1)
        ]
        d = mujoco.MjData(self.model)  # not self.data: a run may be stepping it (the bases do not depend on qpos)
        mujoco.mj_kinematics(self.model, d)
        return d.xpos[ids].copy()

    def link_reach(self) -> float:
        """How far the link's geometry reaches from the joint axis [m] (the radius it sweeps)."""
        b = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "arm_1/link")
        geoms = np.flatnonzero(self.model.geom_bodyid == b)
        return float(max(np.linalg.norm(self.model.geom_pos[g]) + self.model.geom_rbound[g] for g in geoms))

    def set_joints(self, q: np.ndarray) -> None:
        """Set ``(N, 4)`` ``(q_link, dq_link, q_rotor, dq_rotor)`` and recompute derived quantities."""
        q = np.asarray(q, float)
        if q.shape != (self.n_arms, 4):
            raise ValueError(f"joint state must have shape ({self.n_arms}, 4), got {q.shape}")
        d = self.data
        d.qpos[self.link_qpos], d.qvel[self.link_dof] = q[:, 0], q[:, 1]
        d.qpos[self.rotor_qpos], d.qvel[self.rotor_dof] = q[:, 2], q[:, 3]
        mujoco.mj_forward(self.model, d)

    def joints(self) -> np.ndarray:
        """``(N, 4)`` ``(q_link, dq_link, q_rotor, dq_rotor)``."""
        return np.stack(
            [self.link_angles(), self.link_velocities(), self.rotor_angles(), self.rotor_velocities()], axis=1
        )
