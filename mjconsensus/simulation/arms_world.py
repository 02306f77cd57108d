"""The MuJoCo world of Example 1: N flexible-joint arms in a row.

One arm is one MJCF file (``models/flexible_joint_arm.xml``); :func:`arm_model` writes a
scenario's parameters into it (the one function that does: its physical parameters, its
``[plant]``, and whether it keeps the observer actuators). The world is ``models/scene.xml``
with, per arm ``i = 1..N`` (the paper's numbering), a mount site ``mount_<i>`` and the arm
attached there, its names prefixed ``arm_<i>/`` (``arm_3/link``, ``arm_3/motor``, ...).

Two builders compose that same world (a test checks that they compile to the same model):

- :func:`build_world`: dm_control's PyMJCF, one ``attach`` per arm: the readable composition,
  but slow (17 s for 1000 arms).
- :func:`build_spec`: ``mujoco.MjSpec`` from the arm's XML as :func:`arm_model` writes it. An
  attach into a spec costs time in proportion to what the spec holds already, so N attaches
  into the world take O(N^2); the arms are attached in groups of :data:`GROUP` into small specs
  and the groups into the world, under a second for 1000 arms. :meth:`ArmsWorld.create` uses it.

A compiled world is reused for another scenario of the same structure (same number of arms,
same arm file, observers or not): :meth:`ArmsWorld.configure` writes the new arms, plant, time
step and integrator into the compiled model instead of compiling again (see :func:`arm_template`).
"""

from __future__ import annotations

import functools
import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from mjconsensus.scenarios.robot_effects import Plant
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.theory.robot import RobotParams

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
    "GROUP",
    "OBSERVER_STATES",
]

ARM_SPACING_M = 2.4  # arms in a row along x; each link sweeps a circle of radius 1 m
MOUNT_HEIGHT_M = 1.3
GROUP = 32  # arms per intermediate spec in build_spec (about the square root of a large N)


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
    link = arm.find("body", "link")
    link.inertial.mass = params.mass
    link.inertial.pos = (0.0, 0.0, -params.com_length)
    # Only the axis (y) inertia matters for a hinge; keep the others equal. A point mass
    # (I = M L^2) gets a negligible positive inertia about its centre, which MuJoCo requires.
    link.inertial.diaginertia = (_inertia_at_com(params),) * 3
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


def _inertia_at_com(params: RobotParams) -> float:
    """The link's inertia about its centre of mass, ``I - M L^2``, at least 1e-9 (MuJoCo needs > 0)."""
    return max(params.link_inertia - params.mass * params.com_length**2, 1e-9)


def _per_arm(params: RobotParams | Sequence[RobotParams], n_arms: int) -> tuple[RobotParams, ...]:
    if isinstance(params, RobotParams):
        return (params,) * int(n_arms)
    arms = tuple(params)
    if len(arms) != n_arms:
        raise ValueError(f"expected one RobotParams per arm ({n_arms}), got {len(arms)}")
    if len({a.gravity for a in arms}) > 1:
        raise ValueError("the arms share one world, so they must have one gravity")
    return arms


def scene_options(gravity: float, *, dt: float, integrator: str) -> dict:
    """The world's ``<option>`` values: time step [s], integrator name, gravity (magnitude ``gravity`` [m/s^2])."""
    return {"timestep": float(dt), "integrator": integrator, "gravity": (0.0, 0.0, -float(gravity))}


def _check_count(n_arms) -> int:
    if isinstance(n_arms, bool) or int(n_arms) != n_arms or n_arms < 1:
        raise ValueError(f"n_arms must be a positive integer, got {n_arms!r}")
    return int(n_arms)


def _mount(i: int, n_arms: int) -> tuple[float, float, float]:
    """Where arm ``i`` (1..N) hangs [m]."""
    return (-(n_arms - 1) * ARM_SPACING_M / 2 + (i - 1) * ARM_SPACING_M, 0.0, MOUNT_HEIGHT_M)


def _camera_pos(n_arms: int) -> tuple[float, float, float] | None:
    """The front camera pulled back so a long row stays in view (None: the scene's own)."""
    return (0.0, -8.6 * n_arms / 5, 1.5) if n_arms > 5 else None


def build_world(
    params: RobotParams | Sequence[RobotParams],
    n_arms: int,
    *,
    dt: float = 1e-3,
    integrator: str = "RK4",
    plant: Plant | None = None,
    observer: bool = False,
) -> mjcf.RootElement:
    """The scene with ``n_arms`` arms attached to mount sites in a row along x (PyMJCF).

    ``params``: one :class:`RobotParams` for all arms or one per arm (arm 1 first); ``plant``
    and ``observer`` as in :func:`arm_model`.
    """
    n_arms = _check_count(n_arms)
    arms = _per_arm(params, n_arms)
    scene = mjcf.from_path(str(model_path("scene.xml")))
    for key, value in scene_options(arms[0].gravity, dt=dt, integrator=integrator).items():
        setattr(scene.option, key, value)
    for i in range(1, n_arms + 1):
        site = scene.worldbody.add("site", name=f"mount_{i}", pos=_mount(i, n_arms), size=(0.01,))
        site.attach(arm_model(arms[i - 1], plant=plant, observer=observer, name=f"arm_{i}"))
    camera = _camera_pos(n_arms)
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
    """:func:`build_world` compiled (by dm_control's ``mjcf.Physics``): the reference for :func:`build_spec`."""
    scene = build_world(params, n_arms, dt=dt, integrator=integrator, plant=plant, observer=observer)
    return mjcf.Physics.from_mjcf_model(scene).model.ptr


@functools.lru_cache(maxsize=64)
def _arm_spec(params: RobotParams, plant: Plant | None, observer: bool) -> mujoco.MjSpec:
    """One arm as :func:`arm_model` writes it, as a spec to attach copies of (never changed itself)."""
    return mujoco.MjSpec.from_string(arm_model(params, plant=plant, observer=observer).to_xml_string())


def _attach_arm(parent: mujoco.MjSpec, arm: mujoco.MjSpec, name: str, pos) -> None:
    """The arm's worldbody as body ``name`` (as PyMJCF makes it) at ``pos``, names prefixed ``name``."""
    frame_body = parent.worldbody.add_body(name=name, pos=list(pos))
    frame_body.add_frame().attach_body(arm.body("base"), name, "")


def _set_options(spec: mujoco.MjSpec, options: dict) -> None:
    spec.option.timestep = options["timestep"]
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{options['integrator'].upper()}")
    spec.option.gravity = list(options["gravity"])


def build_spec(
    params: RobotParams | Sequence[RobotParams],
    n_arms: int,
    *,
    dt: float = 1e-3,
    integrator: str = "RK4",
    plant: Plant | None = None,
    observer: bool = False,
) -> mujoco.MjSpec:
    """The same world as :func:`build_world`, as a ``mujoco.MjSpec`` (fast; see the module docstring)."""
    n_arms = _check_count(n_arms)
    arms = _per_arm(params, n_arms)
    spec = mujoco.MjSpec.from_file(str(model_path("scene.xml")))
    spec.copy_during_attach = True  # every attach copies the arm
    _set_options(spec, scene_options(arms[0].gravity, dt=dt, integrator=integrator))
    for i in range(1, n_arms + 1):
        site = spec.worldbody.add_site(name=f"mount_{i}", pos=list(_mount(i, n_arms)))
        site.size[0] = 0.01  # the other two entries keep MuJoCo's defaults, as in PyMJCF
    for first in range(1, n_arms + 1, GROUP):
        group = mujoco.MjSpec()
        group.copy_during_attach = True
        for i in range(first, min(n_arms, first + GROUP - 1) + 1):
            _attach_arm(group, _arm_spec(arms[i - 1], plant, observer), f"{i}/", _mount(i, n_arms))
        spec.attach(group, prefix="arm_", frame=spec.worldbody.add_frame())  # "3/link" becomes "arm_3/link"
    camera = _camera_pos(n_arms)
    if camera is not None:
        spec.camera("front").pos = list(camera)
    return spec


@functools.lru_cache(maxsize=64)
def arm_template(params: RobotParams, plant: Plant | None = None, observer: bool = False) -> mujoco.MjModel:
    """One arm alone, compiled from :func:`arm_model`, attached as ``arm_1/`` at the origin.

    :meth:`ArmsWorld.configure` copies its per-element values into the arms of a compiled
    world. Cached by its arguments (a sweep that changes other fields compiles it once).
    """
    spec = mujoco.MjSpec()
    spec.copy_during_attach = True
    _attach_arm(spec, _arm_spec(params, plant, observer), "arm_1/", (0.0, 0.0, 0.0))
    return spec.compile()


# Compiled arrays that belong to one element each, by the element's prefix, and where the count is.
_OWNED_BY_BODY = {"jnt": "jnt_bodyid", "dof": "dof_bodyid", "geom": "geom_bodyid", "site": "site_bodyid"}
_OWNED_BY_BODY |= {"cam": "cam_bodyid", "light": "light_bodyid"}
_IN_ORDER = {"tendon": "ntendon", "wrap": "nwrap", "actuator": "nu", "sensor": "nsensor", "eq": "neq"}
_COUNT = {"body": "nbody", "jnt": "njnt", "dof": "nv", "geom": "ngeom", "site": "nsite", "cam": "ncam"}
_COUNT |= {"light": "nlight", "bvh": "nbvh", "qpos": "nq", **_IN_ORDER}
_QPOS_ARRAYS = ("qpos0", "qpos_spring")  # per qpos entry, not prefixed
_QPOS_WIDTH = {int(mujoco.mjtJoint.mjJNT_FREE): 7, int(mujoco.mjtJoint.mjJNT_BALL): 4}  # else 1


def _arrays(m: mujoco.MjModel, prefix: str) -> dict[str, np.ndarray]:
    """The model's arrays with one row per element of kind ``prefix``."""
    if prefix == "qpos":
        return {name: getattr(m, name) for name in _QPOS_ARRAYS}
    n = getattr(m, _COUNT[prefix])
    out = {}
    for name in dir(m):
        if name.startswith(prefix + "_"):
            a = getattr(m, name)
            if isinstance(a, np.ndarray) and a.shape[:1] == (n,):
                out[name] = a
    return out


def _ranges(starts, counts) -> np.ndarray:
    return np.concatenate([np.arange(a, a + c) for a, c in zip(starts, counts)] or [np.zeros(0, int)]).astype(int)


def _arm_rows(m: mujoco.MjModel, n_arms: int, one_arm: mujoco.MjModel) -> dict[str, np.ndarray]:
    """``prefix -> (n_arms, k)`` rows of each arm's elements, arm 1 first, in compiled order.

    A body belongs to arm i if its root (child of the world) is the body ``arm_<i>/``, which is
    left out itself (it only places the arm); joints, geoms, ... and bounding-volume nodes
    belong to their body's arm, qpos entries to their joint's; tendons, actuators, ... come arm
    by arm after the scene's own, in the order the arms were attached (as many per arm as
    ``one_arm``, the arm compiled alone, has).
    """
    roots = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"arm_{i}/") for i in range(1, n_arms + 1)]
    if min(roots) < 0:
        raise ValueError("not an arms world: a body arm_<i>/ is missing")
    body = [np.flatnonzero((m.body_rootid == r) & (np.arange(m.nbody) != r)) for r in roots]
    has_bvh = [b[m.body_bvhadr[b] >= 0] for b in body]
    rows = {"body": body, "bvh": [_ranges(m.body_bvhadr[b], m.body_bvhnum[b]) for b in has_bvh]}
    for prefix, owner in _OWNED_BY_BODY.items():
        bodies = getattr(m, owner)
        rows[prefix] = [np.flatnonzero(m.body_rootid[bodies] == r) for r in roots]
    width = np.array([_QPOS_WIDTH.get(int(t), 1) for t in m.jnt_type], dtype=int)
    rows["qpos"] = [_ranges(m.jnt_qposadr[j], width[j]) for j in rows["jnt"]]
    out = {k: np.array(v, dtype=int).reshape(n_arms, -1) for k, v in rows.items()}
    for prefix, count in _IN_ORDER.items():
        total, per = getattr(m, count), getattr(one_arm, count)
        out[prefix] = total - per * n_arms + np.arange(per * n_arms).reshape(n_arms, per)
    return out


def _int_signature(m: mujoco.MjModel) -> str:
    """A hash of the compiled model's integer arrays: the structure (ids, addresses, types)."""
    h = hashlib.sha256()
    for name in sorted(dir(m)):
        a = getattr(m, name, None)
        if isinstance(a, np.ndarray) and a.dtype.kind == "i":
            h.update(name.encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _mean_statistics(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    """``stat.meanmass`` and ``stat.meaninertia`` as MuJoCo's compiler computes them (``mj_setConst``
    does not): the mean body mass, and the mean diagonal of the mass matrix at ``qpos0``. The
    solver scales its tolerance by the latter. Summed in MuJoCo's order, so the bits agree."""
    mass = 0.0
    for i in range(1, m.nbody):
        mass += float(m.body_mass[i])
    if m.nbody > 1:
        m.stat.meanmass = mass / (m.nbody - 1)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    inertia = 0.0
    for i in range(m.nv):
        inertia += float(d.M[m.M_rowadr[i] + m.M_rownnz[i] - 1])
    if m.nv:
        m.stat.meaninertia = inertia / m.nv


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
    _pairs: tuple | None = field(default=None, repr=False)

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
        """Build and compile the world (:func:`build_spec`; arguments as in :func:`build_world`)."""
        model = build_spec(params, n_arms, dt=dt, integrator=integrator, plant=plant, observer=observer).compile()
        world = cls.from_model(model, n_arms, observer=observer)
        world.params, world.plant, world.dt, world.integrator = _per_arm(params, n_arms), plant, dt, integrator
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
        """The world has each arm's observer actuators (their activations are the estimates)."""
        return self.observer_act is not None

    def configure(
        self,
        params: RobotParams | Sequence[RobotParams],
        *,
        dt: float,
        integrator: str,
        plant: Plant | None = None,
    ) -> None:
        """Write arms (one :class:`RobotParams` for all, or one per arm), a plant, a time step and an
        integrator into the compiled model.

        Each arm's per-element arrays (floats and flags: masses, inertias, positions,
        stiffness, damping, friction, the motor's range, ...) are copied from
        :func:`arm_template` of its parameters, the options from :func:`scene_options`;
        ``mj_setConst`` then recomputes what depends on them (subtree masses, ``dof_M0``,
        inverse weights, ...) and :func:`_mean_statistics` the solver's mean inertia. The result
        is the model a fresh build compiles, but for three statistics used only for drawing
        (``stat.meansize``, ``extent``, ``center``, kept from the first build). ``ValueError`` if
        the world was not built from parameters, or an arm compiled with the new ones has another
        structure (integer arrays) than the world's: then build a new world.
        """
        arms = _per_arm(params, self.n_arms)
        if (arms, plant, dt, integrator) == (self.params, self.plant, self.dt, self.integrator):
            return
        m = self.model
        observer = self.has_observers
        if (arms, plant) != (self.params, self.plant):
            signature, pairs = self._layout()
            for p in set(arms):
                template = arm_template(p, plant, observer)
                if _int_signature(template) != signature:
                    raise ValueError("an arm compiled with these parameters has another structure than the world's")
                which = np.array([a == p for a in arms])
                for prefix, (rows, src) in pairs.items():
                    mine = rows[which]
                    if mine.size:
                        for name, a in _arrays(m, prefix).items():
                            if a.dtype.kind in "fbu":  # floats and flags; integers are the structure
                                a[mine.ravel()] = getattr(template, name)[np.tile(src, mine.shape[0])]
        options = scene_options(arms[0].gravity, dt=dt, integrator=integrator)
        m.opt.timestep = options["timestep"]
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        m.opt.gravity[:] = options["gravity"]
        if (arms, plant) != (self.params, self.plant):
            mujoco.mj_setConst(m, self.data)
            _mean_statistics(m, self.data)
        mujoco.mj_resetData(m, self.data)
        self.params, self.plant, self.dt, self.integrator = arms, plant, dt, integrator

    def differences(self, params: RobotParams | Sequence[RobotParams], plant: Plant | None = None) -> list[str]:
        """Where the compiled model's arms are not ``params`` (one for all, or one per arm) with ``plant``.

        Read from the model by element name, as :func:`arm_model` writes them: the link's mass,
        centre of mass and inertia, the rotor's inertia, the spring's stiffness, the joints'
        damping and dry friction, the rotor's armature, the motor's range and the gravity. Each
        entry names the arm and the value (``[]``: the world is those arms). Equal means equal to
        ``1e-12`` relative (a model written as text and parsed again keeps 17 digits)."""
        arms = _per_arm(params, self.n_arms)
        plant = Plant() if plant is None else plant
        m, out = self.model, []

        def compare(where: str, what: str, have: float, want: float) -> None:
            if not math.isclose(float(have), float(want), rel_tol=1e-12, abs_tol=0.0):
                out.append(f"{where}: {what} is {float(have):.10g} in the world, {float(want):.10g} in the scenario")

        compare("the world", "gravity [m/s^2]", float(np.linalg.norm(m.opt.gravity)), arms[0].gravity)

        def idx(kind: mujoco.mjtObj, i: int, suffix: str) -> int:
            return mujoco.mj_name2id(m, kind, f"arm_{i}/{suffix}")

        for i, p in enumerate(arms, start=1):
            arm = f"arm {i}"
            link, rotor = idx(mujoco.mjtObj.mjOBJ_BODY, i, "link"), idx(mujoco.mjtObj.mjOBJ_BODY, i, "rotor")
            compare(arm, "link mass M [kg]", m.body_mass[link], p.mass)
            compare(arm, "com_length L [m]", -m.body_ipos[link][2], p.com_length)
            compare(arm, "link inertia about its centre of mass [kg m^2]", m.body_inertia[link][1], _inertia_at_com(p))
            compare(arm, "rotor_inertia J [kg m^2]", m.body_inertia[rotor][1], p.rotor_inertia)
            compare(
                arm,
                "stiffness k [N m/rad]",
                m.tendon_stiffness[idx(mujoco.mjtObj.mjOBJ_TENDON, i, "spring")],
                p.stiffness,
            )
            for joint in ("link", "rotor"):
                dof = m.jnt_dofadr[idx(mujoco.mjtObj.mjOBJ_JOINT, i, joint)]
                compare(arm, f"{joint} damping [N m s/rad]", m.dof_damping[dof], plant.damping)
                compare(arm, f"{joint} frictionloss [N m]", m.dof_frictionloss[dof], plant.frictionloss)
            rotor_dof = m.jnt_dofadr[idx(mujoco.mjtObj.mjOBJ_JOINT, i, "rotor")]
            compare(arm, "rotor armature [kg m^2]", m.dof_armature[rotor_dof], plant.armature)
            motor = idx(mujoco.mjtObj.mjOBJ_ACTUATOR, i, "motor")
            limited = bool(m.actuator_ctrllimited[motor])
            compare(
                arm,
                "torque_saturation [N m]",
                m.actuator_ctrlrange[motor][1] if limited else math.inf,
                plant.torque_saturation,
            )
        return out

    def _layout(self) -> tuple[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
        """The world's structure signature and, per element kind, ``(world rows (N, k), one arm's rows (k,))``."""
        if self._pairs is None:
            if self.params is None:
                raise ValueError("this world was not built from parameters (ArmsWorld.create): cannot rewrite them")
            template = arm_template(self.params[0], self.plant, self.has_observers)
            one, pairs = _arm_rows(template, 1, template), {}
            for prefix, rows in _arm_rows(self.model, self.n_arms, template).items():
                if rows.shape[1] != one[prefix].shape[1]:
                    k, k1 = rows.shape[1], one[prefix].shape[1]
                    raise ValueError(f"each arm of the world has {k} {prefix} entries, one arm alone {k1}")
                pairs[prefix] = (rows, one[prefix][0])
            self._pairs = (_int_signature(template), pairs)
        return self._pairs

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
