"""The readable reference build of the shipped arms' world, through dm_control's PyMJCF.

:func:`arm_model` writes a :class:`RobotParams` and a ``[plant]`` into ``models/flexible_joint_arm.xml``
element by element, and :func:`build_world` attaches one per mount site. It is slow (about 18 ms an
arm) and is not how a run builds its world (:func:`mjconsensus.simulation.world_spec.build_spec`,
MjSpec): it is kept as an independent second composition, which tests/simulation/test_arms_world.py
checks compiles to the same model, bit for bit, as the fast one. This is where the simulation
layer still uses dm_control.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
from dm_control import mjcf

from mjconsensus.scenarios.robot_effects import Plant
from mjconsensus.simulation.arm_files import OBSERVER_STATES, SHIPPED_ARM, model_path
from mjconsensus.simulation.world_spec import camera_pos, check_count, mount, per_arm, scene_options
from mjconsensus.theory.robot import RobotParams

__all__ = ["arm_model", "build_world", "pymjcf_model"]


def arm_model(
    params: RobotParams, *, plant: Plant | None = None, observer: bool = False, name: str = "arm"
) -> mjcf.RootElement:
    """The shipped arm with ``params`` written into it.

    Link: mass M with its centre at distance L below the axis, inertia I about the axis (so
    ``I - M L^2`` about the centre of mass, at least 1e-9, which MuJoCo requires). Rotor: inertia
    J about the axis. Spring: tendon stiffness k. ``plant``: joint damping and dry friction on
    link and rotor, rotor armature, the motor's control range for a saturating motor.
    ``observer``: the four zero-force observer actuators on the link joint.
    """
    arm = mjcf.from_path(str(model_path(SHIPPED_ARM)))
    arm.model = name
    link = arm.find("body", "link")
    link.inertial.mass = params.mass
    link.inertial.pos = (0.0, 0.0, -params.com_length)
    link.inertial.diaginertia = (max(params.link_inertia - params.mass * params.com_length**2, 1e-9),) * 3
    arm.find("geom", "bob").pos = (0.0, 0.0, -params.com_length)
    arm.find("body", "rotor").inertial.diaginertia = (params.rotor_inertia,) * 3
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
    if observer:
        for k in range(1, OBSERVER_STATES + 1):
            arm.actuator.add(
                "general",
                name=f"observer_{k}",
                joint="link",
                dyntype="integrator",
                gaintype="fixed",
                gainprm=[0],
                biastype="none",
                ctrllimited=False,
                actlimited=False,
            )
    return arm


def build_world(
    params: RobotParams | Sequence[RobotParams],
    n_arms: int,
    *,
    dt: float = 1e-3,
    integrator: str = "RK4",
    plant: Plant | None = None,
    observer: bool = False,
) -> mjcf.RootElement:
    """The scene with ``n_arms`` shipped arms attached to mount sites in a row along x (PyMJCF)."""
    n_arms = check_count(n_arms)
    arms = per_arm(params, n_arms)
    scene = mjcf.from_path(str(model_path("scene.xml")))
    for key, value in scene_options(arms[0].gravity, dt=dt, integrator=integrator).items():
        setattr(scene.option, key, value)
    for i in range(1, n_arms + 1):
        site = scene.worldbody.add("site", name=f"mount_{i}", pos=mount(i, n_arms), size=(0.01,))
        site.attach(arm_model(arms[i - 1], plant=plant, observer=observer, name=f"arm_{i}"))
    camera = camera_pos(n_arms)
    if camera is not None:
        scene.find("camera", "front").pos = camera
    return scene


def pymjcf_model(
    params: RobotParams | Sequence[RobotParams],
    n_arms: int,
    *,
    dt: float = 1e-3,
    integrator: str = "RK4",
    plant: Plant | None = None,
    observer: bool = False,
) -> mujoco.MjModel:
    """:func:`build_world` compiled (by dm_control's ``mjcf.Physics``): the reference for the MjSpec builder."""
    scene = build_world(params, n_arms, dt=dt, integrator=integrator, plant=plant, observer=observer)
    return mjcf.Physics.from_mjcf_model(scene).model.ptr
