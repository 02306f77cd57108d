"""The MuJoCo world of N flexible-joint arms in a row, bound by name to index arrays.

The world is built in three concerns, one module each:

- :mod:`~mjconsensus.simulation.arm_files`: one arm's MJCF file (the shipped arm or a user's,
  ``[agent] model``): its roles checked, its parameters read from the compiled model, and the
  values written into it per arm (:class:`RobotParams`, ``[plant]`` by one table, observers).
- :mod:`~mjconsensus.simulation.world_spec`: the world composed as a ``mujoco.MjSpec`` (fast,
  distinct arms included); :mod:`~mjconsensus.simulation.pymjcf_reference` is the same world
  through dm_control's PyMJCF, kept as the readable reference that tests compare with.
- :mod:`~mjconsensus.simulation.world_rewrite`: a compiled world rewritten for other arms.

:class:`ArmsWorld` (here) binds a compiled world by element names (``arm_<i>/link``, ...) and
is what the engines step. The names below are re-exported so that callers import them from here;
the PyMJCF ones (``arm_model``, ``build_world``, ``pymjcf_model``) on first use, so that a run,
which never builds the reference, does not import dm_control (about 0.15 s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mjconsensus.scenarios.robot_effects import Plant
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.simulation.arm_files import (
    OBSERVER_STATES,
    PLANT_MJCF,
    arm_base,
    model_path,
    plant_values,
    read_params,
)
from mjconsensus.simulation.world_rewrite import arm_rows, arm_template, int_signature, mean_statistics, write_arms
from mjconsensus.simulation.world_spec import (
    ARM_SPACING_M,
    BLOCK,
    GROUP,
    MOUNT_HEIGHT_M,
    ModelFile,
    build_spec,
    per_arm,
    per_arm_models,
    scene_options,
)
from mjconsensus.theory.robot import RobotParams

if TYPE_CHECKING:
    from mjconsensus.simulation.pymjcf_reference import arm_model, build_world, pymjcf_model

__all__ = [
    "model_path",
    "arm_model",
    "scene_options",
    "build_world",
    "pymjcf_model",
    "build_spec",
    "arm_template",
    "ArmsWorld",
    "ARM_SPACING_M",
    "MOUNT_HEIGHT_M",
    "BLOCK",
    "GROUP",
    "OBSERVER_STATES",
    "PLANT_MJCF",
]

# the PyMJCF reference's names, re-exported on first use (dm_control is imported by that module)
_PYMJCF_NAMES = ("arm_model", "build_world", "pymjcf_model")


def __getattr__(name: str) -> Any:
    if name in _PYMJCF_NAMES:
        from mjconsensus.simulation import pymjcf_reference

        return getattr(pymjcf_reference, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_PLANT_UNITS = {"damping": "N m s/rad", "frictionloss": "N m", "armature": "kg m^2", "torque_saturation": "N m"}


@dataclass(eq=False)
class ArmsWorld:
    """A compiled world with name-bound index arrays (one entry per arm, arm 1 first).

    Attributes:
      model, data: the compiled ``mujoco.MjModel`` / ``mujoco.MjData``.
      link_qpos, rotor_qpos, link_dof, rotor_dof, actuator: ``(N,)`` int index arrays.
      link_sensor: ``(N,)`` address in ``sensordata`` of each arm's link-angle sensor.
      observer_act, observer_ctrl: ``(N,)`` the address in ``act`` and the actuator (``ctrl``)
        index of each arm's ``observer_1``, its four states being consecutive; None without observers.
      params, plant, dt, integrator: what is written in the model now, ``params`` one per arm
        (None if the world was compiled elsewhere and bound with :meth:`from_model`).
      models: each arm's model file (None: the shipped arm), as built.
    """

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
    params: tuple[RobotParams, ...] | None = None
    plant: Plant | None = None
    dt: float | None = None
    integrator: str | None = None
    models: tuple[Path | None, ...] | None = None
    _layout_cache: tuple | None = field(default=None, repr=False)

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
        models: ModelFile | Sequence[ModelFile] = None,
    ) -> ArmsWorld:
        """Build and compile the world (:func:`build_spec`, which says what the arguments are)."""
        kw = dict(dt=dt, integrator=integrator, plant=plant, observer=observer, models=models)
        model = build_spec(params, n_arms, **kw).compile()  # type: ignore[arg-type]
        world = cls.from_model(model, n_arms, observer=observer)
        world.params, world.plant, world.dt, world.integrator = per_arm(params, n_arms), plant, dt, integrator
        world.models = per_arm_models(models, n_arms)
        return world

    @classmethod
    def from_model(cls, model: mujoco.MjModel, n_arms: int, *, observer: bool = False) -> ArmsWorld:
        """Bind a compiled arms world (from either builder) by its element names."""
        m = model
        # A diverging run must stop with a message, not be reset silently.
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET

        def ids(kind, suffix):
            out = np.array([mujoco.mj_name2id(m, kind, f"arm_{i}/{suffix}") for i in range(1, n_arms + 1)])
            if len(out) and out.min() < 0:
                raise ValueError(f"not a world of {n_arms} arms: an element arm_<i>/{suffix} is missing")
            return out

        jl, jr = ids(mujoco.mjtObj.mjOBJ_JOINT, "link"), ids(mujoco.mjtObj.mjOBJ_JOINT, "rotor")
        obs_act = obs_ctrl = None
        if observer:
            first = [ids(mujoco.mjtObj.mjOBJ_ACTUATOR, f"observer_{k}") for k in range(1, OBSERVER_STATES + 1)]
            act = np.stack([m.actuator_actadr[a] for a in first], axis=1)
            if not (np.all(np.diff(act, axis=1) == 1) and np.all(np.diff(np.stack(first, axis=1), axis=1) == 1)):
                raise RuntimeError("the observer actuators of an arm did not compile to consecutive states")
            obs_act, obs_ctrl = act[:, 0].copy(), first[0].copy()
        return cls(
            m,
            mujoco.MjData(m),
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
        for arm in scenario.models or ():
            if arm_base(arm.path).digest != arm.digest:
                raise ValueError(f"{arm.path}: the model file changed since the scenario was loaded: load it again")
        return cls.create(
            scenario.simulated_arms,
            scenario.n_agents,
            dt=scenario.dt if dt is None else dt,
            integrator=scenario.integrator if integrator is None else integrator,
            plant=scenario.plant,
            observer=scenario.observer,
            models=scenario.model_files,
        )

    @property
    def has_observers(self) -> bool:
        """The world has each arm's observer actuators (their activations are the estimates)."""
        return self.observer_act is not None

    def configure(
        self,
        params: RobotParams | Sequence[RobotParams],
        *,
        dt: float,
        integrator: str,
        plant: Plant | None = None,
        models: ModelFile | Sequence[ModelFile] = None,
    ) -> None:
        """Write arms (one :class:`RobotParams` for all, or one per arm), a plant, a time step and an
        integrator into the compiled model.

        Each arm's per-element arrays (floats and flags: masses, inertias, positions, stiffness,
        damping, friction, the motor's range, ...) are copied from :func:`arm_template` of its
        parameters and file, the options from :func:`scene_options`; ``mj_setConst`` then
        recomputes what depends on them (subtree masses, ``dof_M0``, inverse weights, ...) and
        :func:`~mjconsensus.simulation.world_rewrite.mean_statistics` the solver's mean inertia.
        The result is the model a fresh build compiles, but for three statistics used only for
        drawing (``stat.meansize``, ``extent``, ``center``, kept from the first build).
        ``ValueError`` if the world was not built from parameters, ``models`` are not the files it
        was built from, or an arm compiled with the new values has another structure than the
        world's: then build a new world.
        """
        arms, files = per_arm(params, self.n_arms), per_arm_models(models, self.n_arms)
        if self.params is not None and files != self.models:
            raise ValueError("the arms' model files are not the ones this world was built from: build a new world")
        if (arms, plant, dt, integrator) == (self.params, self.plant, self.dt, self.integrator):
            return
        m = self.model
        if (arms, plant) != (self.params, self.plant):
            rows, signatures = self._layout()
            write_arms(m, rows, signatures, arms, files, plant, self.has_observers)
        options = scene_options(arms[0].gravity, dt=dt, integrator=integrator)
        m.opt.timestep = options["timestep"]
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        m.opt.gravity[:] = options["gravity"]
        if (arms, plant) != (self.params, self.plant):
            mujoco.mj_setConst(m, self.data)
            mean_statistics(m, self.data)
        mujoco.mj_resetData(m, self.data)
        self.params, self.plant, self.dt, self.integrator = arms, plant, dt, integrator

    def differences(
        self,
        params: RobotParams | Sequence[RobotParams],
        plant: Plant | None = None,
        models: ModelFile | Sequence[ModelFile] = None,
    ) -> list[str]:
        """Where the compiled model's arms are not ``params`` (one for all, or one per arm) with ``plant``.

        Read from the model by element name, as an arm file is read
        (:func:`~mjconsensus.simulation.arm_files.read_params`: the link's mass, centre of mass
        and inertia about the axis, the rotor's inertia, the spring's stiffness), and the
        ``[plant]`` values by :data:`PLANT_MJCF` (``models``: the arms' files, whose own rotor
        armature is not ``[plant]``'s), and the gravity. Each entry names the arm and the value
        (``[]``: the world is those arms). Equal means equal to ``1e-12`` relative (a model
        written as text and parsed again keeps 17 digits)."""
        arms, files = per_arm(params, self.n_arms), per_arm_models(models, self.n_arms)
        plant = Plant() if plant is None else plant
        m, out = self.model, []

        def compare(where: str, what: str, have: float, want: float) -> None:
            if not math.isclose(float(have), float(want), rel_tol=1e-12, abs_tol=0.0):
                out.append(f"{where}: {what} is {float(have):.10g} in the world, {float(want):.10g} in the scenario")

        compare("the world", "gravity [m/s^2]", float(np.linalg.norm(m.opt.gravity)), arms[0].gravity)
        labels = {
            "mass": "link mass M [kg]",
            "com_length": "com_length L [m]",
            "link_inertia": "link_inertia I [kg m^2]",
            "rotor_inertia": "rotor_inertia J [kg m^2]",
            "stiffness": "stiffness k [N m/rad]",
        }
        for i, (p, f) in enumerate(zip(arms, files), start=1):
            arm, prefix = f"arm {i}", f"arm_{i}/"
            base_armature = arm_base(f).rotor_armature
            have, _ = read_params(m, prefix, gravity=p.gravity, armature_offset=plant.armature)
            for name, label in labels.items():
                want = getattr(p, name)
                if name == "link_inertia":  # a point mass is written with a 1e-9 inertia about its centre
                    want = max(want, p.mass * p.com_length**2 + 1e-9)
                compare(arm, label, getattr(have, name), want)
            for name, where, value in plant_values(m, prefix, base_armature):
                compare(arm, f"{where} [{_PLANT_UNITS[name]}]", value, getattr(plant, name))
        return out

    def _layout(self) -> tuple[list[dict[str, np.ndarray]], list[str]]:
        """Per arm, its rows of each element kind, and the structure signature of its template as built."""
        if self._layout_cache is None:
            if self.params is None or self.models is None:
                raise ValueError("this world was not built from parameters (ArmsWorld.create): cannot rewrite them")
            templates = [arm_template(p, self.plant, self.has_observers, f) for p, f in zip(self.params, self.models)]
            rows = arm_rows(self.model, templates)
            for r, t in zip(rows, templates):
                for prefix, one in arm_rows(t, [t])[0].items():
                    if r[prefix].shape != one.shape:
                        k, k1 = r[prefix].shape[0], one.shape[0]
                        raise ValueError(f"an arm of the world has {k} {prefix} entries, the arm alone {k1}")
            self._layout_cache = (rows, [int_signature(t) for t in templates])
        return self._layout_cache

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
