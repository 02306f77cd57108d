"""One arm's MJCF file: its roles, its parameters read from the compiled model, and per-arm values written in.

An arm file describes one single-link flexible-joint arm by **roles** (element names; the
template is ``models/arm_template.xml``, the shipped arms ``models/flexible_joint_arm.xml`` and
``models/desk_arm.xml``; docs/mujoco.md):

- one body under ``<worldbody>``, fixed (the base), holding everything else;
- hinge joint ``link`` (the link's body) and hinge joint ``rotor`` (another body, not inside the
  link's, nor the link inside it), on parallel horizontal axes;
- fixed tendon ``spring`` over exactly those two joints with coefficients ``c`` and ``-c`` and
  a positive ``stiffness`` (the coupling spring, ``k = stiffness c^2``; no other form is accepted);
- actuator ``motor``: a ``<motor>`` on the rotor joint, any positive ``gear``;
- optional ``jointpos`` sensor ``link_angle`` on the link joint (added when missing).

:func:`read_arm` compiles a file alone, refuses what the linearising controller does not model
(:class:`~mjconsensus.scenarios.arm_models.ArmModelError`, one line naming the file) and reads
M, L, I, J, k from the compiled arrays (``body_mass``, ``body_ipos``, ``body_iquat``,
``body_inertia``, ``jnt_pos``, ``jnt_axis``, ``dof_armature``, ``tendon_stiffness``; no
``mj_setConst``). :class:`PreparedArm` is the file as a spec to attach copies of, with the
handles of its roles, through which a world builder writes each arm's values (its
:class:`RobotParams`, its ``[plant]``) just before attaching it: :data:`PLANT_MJCF` is the one
table of where each ``[plant]`` field goes, used to write it and to compare a compiled model.
"""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from mjconsensus.scenarios.arm_models import MODEL_FIELDS, ArmModel, ArmModelError
from mjconsensus.scenarios.robot_effects import Plant
from mjconsensus.theory.robot import MIN_INERTIA, RobotParams

__all__ = [
    "SHIPPED_ARM",
    "OBSERVER_STATES",
    "PLANT_MJCF",
    "model_path",
    "read_arm",
    "read_params",
    "plant_values",
    "arm_base",
    "prepared_arm",
    "ArmBase",
    "PreparedArm",
]

SHIPPED_ARM = "flexible_joint_arm.xml"  # the arm of Example 1, its M, L, I, J, k written from [agent]
OBSERVER_STATES = 4  # observer_1..observer_4, added to an arm when an observer runs: one activation per component of s
SENSOR = "link_angle"
_AXIS_TOL = 1e-9  # parallel / horizontal / straight down, as unit vectors (compiled values round at 1e-16)
_POS_TOL = 1e-9  # [m] a rotor's centre of mass off its axis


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


# [plant] field -> (element kind, role, spec attribute, compiled array): where a world holds it.
# The rotor's armature is added to the file's own (which counts in J); the saturation is the
# motor's control range (ctrllimited), in the rotor joint's torque (docs/mujoco.md).
PLANT_MJCF: tuple[tuple[str, str, str, str, str], ...] = (
    ("damping", "joint", "link", "damping", "dof_damping"),
    ("damping", "joint", "rotor", "damping", "dof_damping"),
    ("frictionloss", "joint", "link", "frictionloss", "dof_frictionloss"),
    ("frictionloss", "joint", "rotor", "frictionloss", "dof_frictionloss"),
    ("armature", "joint", "rotor", "armature", "dof_armature"),
    ("torque_saturation", "actuator", "motor", "ctrlrange", "actuator_ctrlrange"),
)


def _ids(m: mujoco.MjModel, prefix: str) -> dict[str, int]:
    obj = mujoco.mjtObj
    return {
        "link": mujoco.mj_name2id(m, obj.mjOBJ_JOINT, prefix + "link"),
        "rotor": mujoco.mj_name2id(m, obj.mjOBJ_JOINT, prefix + "rotor"),
        "spring": mujoco.mj_name2id(m, obj.mjOBJ_TENDON, prefix + "spring"),
        "motor": mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, prefix + "motor"),
        "sensor": mujoco.mj_name2id(m, obj.mjOBJ_SENSOR, prefix + SENSOR),
    }


def plant_values(m: mujoco.MjModel, prefix: str, base_armature: float = 0.0) -> list[tuple[str, str, float]]:
    """``(field, where, value)`` per row of :data:`PLANT_MJCF`: the ``[plant]`` values a compiled arm
    holds (``inf`` for an unlimited motor); ``base_armature`` is the rotor armature of the arm's
    file (not part of ``[plant]``)."""
    ids = _ids(m, prefix)
    out = []
    for field, kind, role, _attr, array in PLANT_MJCF:
        if kind == "joint":
            v = float(getattr(m, array)[m.jnt_dofadr[ids[role]]])
            v -= base_armature if field == "armature" else 0.0
            out.append((field, f"{role} {field}", v))
        else:
            motor = ids[role]
            out.append(
                (field, field, float(m.actuator_ctrlrange[motor][1]) if m.actuator_ctrllimited[motor] else math.inf)
            )
    return out


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _about_axis(inertia, iquat, axis) -> float:
    """``a^T R diag(inertia) R^T a``: a body's inertia about ``axis`` (body frame) through its centre of mass."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(iquat, float))
    w = R.reshape(3, 3).T @ _unit(axis)  # the axis in the principal frame
    return float(np.dot(np.asarray(inertia, float), w * w))


def read_params(
    m: mujoco.MjModel, prefix: str = "", *, gravity: float = 0.0, armature_offset: float = 0.0
) -> tuple[RobotParams, tuple[str, ...]]:
    """M, L, I, J, k of the arm named ``prefix...`` in a compiled model, and where each was read.

    M: the link body's ``body_mass``. L: the distance of its centre of mass (``body_ipos``) from
    the link joint's axis (``jnt_pos``, ``jnt_axis``; all in the link body's frame). I: the
    link's inertia about that axis, the parallel-axis theorem on ``body_inertia`` turned by
    ``body_iquat`` (``I = a^T R diag R^T a + M L^2``), plus the link joint's armature. J: the
    rotor body's inertia about the rotor axis plus the rotor joint's armature (less
    ``armature_offset``: a ``[plant]`` armature written into a world). k: the spring tendon's
    ``stiffness`` times its coefficient squared. ``ValueError`` (from :class:`RobotParams`) if
    they are not an arm's.
    """
    ids = _ids(m, prefix)
    jl, jr, t = ids["link"], ids["rotor"], ids["spring"]
    bl, br = int(m.jnt_bodyid[jl]), int(m.jnt_bodyid[jr])
    axis = _unit(m.jnt_axis[jl])
    r = m.body_ipos[bl] - m.jnt_pos[jl]
    perp = r - np.dot(r, axis) * axis
    mass, length = float(m.body_mass[bl]), float(np.linalg.norm(perp))
    arm_l, arm_r = float(m.dof_armature[m.jnt_dofadr[jl]]), float(m.dof_armature[m.jnt_dofadr[jr]]) - armature_offset
    link_i = _about_axis(m.body_inertia[bl], m.body_iquat[bl], axis) + mass * length * length + arm_l
    rotor_i = _about_axis(m.body_inertia[br], m.body_iquat[br], m.jnt_axis[jr]) + arm_r
    coef = float(m.wrap_prm[m.tendon_adr[t]])
    k = float(m.tendon_stiffness[t]) * coef * coef
    params = RobotParams(
        mass=mass, gravity=gravity, rotor_inertia=rotor_i, link_inertia=link_i, com_length=length, stiffness=k
    )
    sources = (
        "body_mass of the link joint's body",
        "distance of body_ipos from the link axis (jnt_pos, jnt_axis)",
        "body_inertia turned by body_iquat, about the link axis, + M L^2"
        + (f" + link armature {arm_l:g}" if arm_l else ""),
        "body_inertia turned by body_iquat, about the rotor axis" + (f" + rotor armature {arm_r:g}" if arm_r else ""),
        "tendon_stiffness of spring" + (f" x coefficient^2 ({coef:g}^2)" if abs(coef) != 1 else ""),
    )
    return params, sources


@dataclass(frozen=True, eq=False)
class ArmBase:
    """One arm file compiled alone and checked: its values as the world builders need them.

    ``params`` has gravity 0 (the world's is the scenario's). The link's and the rotor's inertial
    (mass, ``ipos``, ``iquat``, principal ``inertia``; body frames) are as compiled; ``link_*`` and
    ``rotor_*`` axes and the link joint's position likewise. ``coef``: the spring's link coefficient.
    """

    path: Path
    digest: str
    params: RobotParams
    sources: tuple[str, ...]
    gear: float
    link_mass: float
    link_ipos: np.ndarray
    link_iquat: np.ndarray
    link_inertia: np.ndarray
    link_jpos: np.ndarray
    link_axis: np.ndarray
    rotor_mass: float
    rotor_ipos: np.ndarray
    rotor_iquat: np.ndarray
    rotor_inertia: np.ndarray
    link_armature: float
    rotor_armature: float
    coef: float
    has_sensor: bool

    def model(self, gravity: float) -> ArmModel:
        """What the scenario layer keeps of this arm, with the scenario's gravity."""
        params = RobotParams(**{**self.params.__dict__, "gravity": float(gravity)})
        return ArmModel(str(self.path), self.digest, params, self.gear, self.sources)


def _fail(path: Path, reason: str) -> ArmModelError:
    return ArmModelError(f"{path}: {reason}")


def _mj_message(e: Exception) -> str:
    return "; ".join(line.strip() for line in str(e).splitlines() if line.strip())


def _check(path: Path, m: mujoco.MjModel) -> None:
    """Refuse, in one line, what is not a single-link flexible-joint arm as the controller models it."""
    obj, ids = mujoco.mjtObj, _ids(m, "")
    for role, what in (("link", "hinge joint"), ("rotor", "hinge joint"), ("spring", "fixed tendon")):
        if ids[role] < 0:
            raise _fail(
                path, f"no {what} named {role!r} (the roles: hinge joints link and rotor, tendon spring, motor)"
            )
    if ids["motor"] < 0:
        raise _fail(path, "no actuator named 'motor' (a <motor> on the rotor joint)")
    for role in ("link", "rotor"):
        if m.jnt_type[ids[role]] != mujoco.mjtJoint.mjJNT_HINGE:
            found = mujoco.mjtJoint(m.jnt_type[ids[role]]).name.removeprefix("mjJNT_").lower()
            raise _fail(path, f"joint {role!r} must be a hinge, found a {found} joint")
    extra = [
        mujoco.mj_id2name(m, obj.mjOBJ_JOINT, j) or f"#{j}"
        for j in range(m.njnt)
        if j not in (ids["link"], ids["rotor"])
    ]
    if extra:
        raise _fail(
            path, f"extra degrees of freedom (joint {extra[0]!r}): the controller models the link and the rotor only"
        )
    bl, br = int(m.jnt_bodyid[ids["link"]]), int(m.jnt_bodyid[ids["rotor"]])

    def ancestors(b: int) -> set[int]:
        out = set()
        while b:
            b = int(m.body_parentid[b])
            out.add(b)
        return out

    if bl == br or br in ancestors(bl) or bl in ancestors(br):
        raise _fail(path, "joints 'link' and 'rotor' must turn two bodies, neither inside the other")
    top = [b for b in range(1, m.nbody) if m.body_parentid[b] == 0]
    if len(top) != 1 or any(m.geom_bodyid == 0) or any(m.site_bodyid == 0):
        raise _fail(path, "everything of the arm must be inside one body under <worldbody> (its fixed base)")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    xl, xr = d.xaxis[ids["link"]], d.xaxis[ids["rotor"]]
    if np.linalg.norm(np.cross(xl, xr)) > _AXIS_TOL:
        raise _fail(path, f"the axes of 'link' {_vec(xl)} and 'rotor' {_vec(xr)} are not parallel")
    if abs(xl[2]) > _AXIS_TOL:
        raise _fail(path, f"the link axis {_vec(xl)} is not horizontal (gravity is along -z)")
    r = d.xipos[bl] - d.xanchor[ids["link"]]
    perp = r - np.dot(r, xl) * xl
    if np.linalg.norm(perp) == 0 or perp[2] / np.linalg.norm(perp) > -1 + _AXIS_TOL:
        raise _fail(
            path,
            "the link's centre of mass must hang straight below its axis at q = 0, found it at "
            f"{_vec(perp)} m from the axis",
        )
    rr = d.xipos[br] - d.xanchor[ids["rotor"]]
    if np.linalg.norm(rr - np.dot(rr, xr) * xr) > _POS_TOL:
        raise _fail(path, "the rotor's centre of mass must lie on its axis (the controller puts no gravity on it)")
    if np.any(m.qpos0 != 0):
        raise _fail(path, "joint 'ref' must be 0 (the angles are measured from the link hanging down)")
    t = ids["spring"]
    if m.ntendon != 1:
        raise _fail(path, "one tendon only, the spring")
    adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
    joints = {int(m.wrap_objid[a]): float(m.wrap_prm[a]) for a in range(adr, adr + num)}
    if (
        num != 2
        or any(m.wrap_type[a] != mujoco.mjtWrap.mjWRAP_JOINT for a in range(adr, adr + num))
        or sorted(joints) != sorted((ids["link"], ids["rotor"]))
        or joints[ids["link"]] != -joints[ids["rotor"]]
        or joints[ids["link"]] == 0
    ):
        raise _fail(
            path, "tendon 'spring' must be a <fixed> tendon over joints link and rotor with coefficients c and -c"
        )
    if not m.tendon_stiffness[t] > 0:
        raise _fail(path, f"tendon 'spring' must have a positive stiffness, found {m.tendon_stiffness[t]:g}")
    a = ids["motor"]
    if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or m.actuator_trnid[a][0] != ids["rotor"]:
        raise _fail(path, "actuator 'motor' must drive the joint 'rotor'")
    motor_like = (
        m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
        and m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        and m.actuator_gainprm[a][0] == 1
        and not np.any(m.actuator_gainprm[a][1:])
    )
    if not motor_like:
        raise _fail(path, "actuator 'motor' must be a <motor> (torque = gear x control: no dynamics, gain or bias)")
    if not m.actuator_gear[a][0] > 0 or np.any(m.actuator_gear[a][1:]):
        raise _fail(path, f"actuator 'motor' must have one positive gear ratio, found gear {_vec(m.actuator_gear[a])}")
    if m.nu != 1:
        other = next(mujoco.mj_id2name(m, obj.mjOBJ_ACTUATOR, i) for i in range(m.nu) if i != a)
        raise _fail(path, f"extra actuator {other!r}: one motor only (observers are added by mjconsensus)")
    if ids["sensor"] >= 0 and (
        m.sensor_type[ids["sensor"]] != mujoco.mjtSensor.mjSENS_JOINTPOS or m.sensor_objid[ids["sensor"]] != ids["link"]
    ):
        raise _fail(path, f"sensor {SENSOR!r} must be a <jointpos> of joint 'link'")
    # What the linearising controller does not model, each with where it belongs instead.
    for name, what in _UNMODELLED:
        if np.any(getattr(m, name)):
            raise _fail(path, f"{what}: refused, the linearising controller does not model it")
    collide = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    if collide:
        name = mujoco.mj_id2name(m, obj.mjOBJ_GEOM, collide[0]) or f"#{collide[0]}"
        raise _fail(
            path,
            f"geom {name!r} can collide (contype {m.geom_contype[collide[0]]}, conaffinity "
            f"{m.geom_conaffinity[collide[0]]}): the controller models no contacts; give every geom "
            'contype="0" conaffinity="0" (a <default> does it for all)',
        )


# Compiled arrays (or counts) that must be zero in an arm file, and what they are.
_UNMODELLED = (
    ("npair", "contact pairs"),
    ("neq", "equality constraints"),
    ("nflex", "flexes"),
    ("jnt_limited", "joint limits (a limit is a contact)"),
    ("jnt_stiffness", "joint stiffness (the coupling spring is the tendon 'spring')"),
    ("dof_damping", "joint damping in the file (give it as [plant] damping)"),
    ("dof_frictionloss", "joint friction in the file (give it as [plant] frictionloss)"),
    ("tendon_limited", "a limited spring tendon"),
    ("tendon_damping", "damping on the spring tendon"),
    ("tendon_frictionloss", "friction on the spring tendon"),
    ("tendon_armature", "armature on the spring tendon"),
    ("tendon_stiffnesspoly", "a nonlinear spring (stiffness beyond the first)"),
    ("tendon_lengthspring", "a spring length other than 0"),
    ("body_gravcomp", "gravity compensation"),
    ("actuator_ctrllimited", "a motor control range (give it as [plant] torque_saturation)"),
    ("actuator_forcelimited", "a motor force range (give it as [plant] torque_saturation)"),
    ("actuator_damping", "motor damping"),
    ("actuator_armature", "motor armature (give it as armature on joint 'rotor')"),
    ("actuator_delay", "a motor delay (give it as [controller] delay_s)"),
)


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.6g}" for x in v) + ")"


def _parse(path: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as e:
        raise _fail(path, f"MuJoCo cannot parse it: {_mj_message(e)}") from None


@functools.lru_cache(maxsize=64)
def _base(path: Path, digest: str) -> ArmBase:
    spec = _parse(path)
    try:
        m = spec.compile()
    except ValueError as e:
        raise _fail(path, f"MuJoCo cannot compile it: {_mj_message(e)}") from None
    _check(path, m)
    ids = _ids(m, "")
    try:
        params, sources = read_params(m)
    except ValueError as e:
        raise _fail(path, f"not an arm the controller can use: {e}") from None
    for what, v in (("link inertia I", params.link_inertia), ("rotor inertia J", params.rotor_inertia)):
        if v < MIN_INERTIA:
            raise _fail(path, f"{what} is {v:g} kg m^2, below {MIN_INERTIA:g} (MuJoCo's mass matrix clamps it)")
    jl, jr = ids["link"], ids["rotor"]
    bl, br = int(m.jnt_bodyid[jl]), int(m.jnt_bodyid[jr])
    return ArmBase(
        path=path,
        digest=digest,
        params=params,
        sources=sources,
        gear=float(m.actuator_gear[ids["motor"]][0]),
        link_mass=float(m.body_mass[bl]),
        link_ipos=m.body_ipos[bl].copy(),
        link_iquat=m.body_iquat[bl].copy(),
        link_inertia=m.body_inertia[bl].copy(),
        link_jpos=m.jnt_pos[jl].copy(),
        link_axis=_unit(m.jnt_axis[jl]),
        rotor_mass=float(m.body_mass[br]),
        rotor_ipos=m.body_ipos[br].copy(),
        rotor_iquat=m.body_iquat[br].copy(),
        rotor_inertia=m.body_inertia[br].copy(),
        link_armature=float(m.dof_armature[m.jnt_dofadr[jl]]),
        rotor_armature=float(m.dof_armature[m.jnt_dofadr[jr]]),
        coef=float(m.wrap_prm[m.tendon_adr[ids["spring"]]]),
        has_sensor=ids["sensor"] >= 0,
    )


def arm_base(path: str | Path | None = None) -> ArmBase:
    """The arm file ``path`` (None: the shipped :data:`SHIPPED_ARM`) compiled alone and checked; cached by content."""
    p = model_path(SHIPPED_ARM) if path is None else Path(path).resolve()
    try:
        digest = hashlib.sha256(p.read_bytes()).hexdigest()
    except OSError as e:
        raise _fail(p, f"cannot read the model file ({e.strerror or e})") from None
    return _base(p, digest)


def read_arm(path: Path, gravity: float) -> ArmModel:
    """The arm of an MJCF file as the scenario keeps it (the reader :mod:`mjconsensus.scenarios.arm_models` calls)."""
    return arm_base(path).model(gravity)


class PreparedArm:
    """An arm file as a ``mujoco.MjSpec`` to attach copies of, with handles on its roles.

    Prepared once per file and observer setting: the link's and the rotor's inertials made
    explicit (``MjSpec.adopt_inertial``: the values compiled from their geoms, which mismatch
    may then change), the motor's gain set to ``1 / gear`` (so that the control the
    controllers write is the rotor joint's torque; ``actuator_force`` is the motor's own, that
    divided by the gear), the ``link_angle`` sensor added if missing, the observer actuators
    added if ``observer``, keyframes removed. :meth:`write` sets one arm's values on it; a
    builder attaches it right after (``copy_during_attach``), so every arm has its own.
    """

    def __init__(self, base: ArmBase, observer: bool):
        self.base, self.observer = base, observer
        spec = _parse(base.path)
        for key in list(spec.keys):
            spec.delete(key)
        self.link_body, self.rotor_body = spec.joint("link").parent, spec.joint("rotor").parent
        for body in (self.link_body, self.rotor_body):
            spec.adopt_inertial(body)
            body.fullinertia[0] = math.nan  # the principal inertia and iquat hold it
        self.link, self.rotor = spec.joint("link"), spec.joint("rotor")
        self.spring, self.motor = spec.tendon("spring"), spec.actuator("motor")
        self.motor.gainprm[0] = 1.0 / base.gear
        self.bob = spec.geom("bob")  # the shipped arm's visual: drawn at the link's centre of mass
        self.bob_pos = None if self.bob is None else np.array(self.bob.pos)
        if not base.has_sensor:
            spec.add_sensor(
                name=SENSOR, type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT, objname="link"
            )
        if observer:
            for k in range(1, OBSERVER_STATES + 1):
                spec.add_actuator(
                    name=f"observer_{k}",
                    target="link",
                    trntype=mujoco.mjtTrn.mjTRN_JOINT,
                    dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
                    gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                    gainprm=[0.0] * 10,
                    biastype=mujoco.mjtBias.mjBIAS_NONE,
                    ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                    actlimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                )
        self.spec = spec
        self.root = spec.worldbody.first_body()
        # What write() scales, once per file: the link's centre of mass as a point along the axis
        # plus a unit vector across it, and the inertias about the axes through the centres of mass.
        r = base.link_ipos - base.link_jpos
        self._on_axis = base.link_jpos + np.dot(r, base.link_axis) * base.link_axis
        perp = base.link_ipos - self._on_axis
        self._across = perp / np.linalg.norm(perp)
        self._link_ic = _about_axis(base.link_inertia, base.link_iquat, base.link_axis)
        self._rotor_ic = _about_axis(base.rotor_inertia, base.rotor_iquat, base.link_axis)  # parallel (checked)

    def write(self, p: RobotParams, plant: Plant | None, *, always: bool) -> None:
        """Set one arm's M, L, I, J, k (``always``, or when they are not the file's) and its ``[plant]``."""
        b = self.base
        own = not always and _same_arm(p, b.params)
        if own:
            mass, ipos, link_i, rotor_i, k = b.link_mass, b.link_ipos, b.link_inertia, b.rotor_inertia, None
        else:
            mass = p.mass
            ipos = self._on_axis + self._across * p.com_length
            # The inertias about the centres of mass scaled, principal axes kept, so that their
            # axis components are I - M L^2 and J less the joints' armature (exact for an isotropic
            # inertia, the shipped arm's; a point-mass link gets a negligible positive one, as
            # MuJoCo requires).
            ic = max(p.link_inertia - p.mass * p.com_length**2 - b.link_armature, 1e-9)
            link_i = b.link_inertia / self._link_ic * ic
            rotor_i = b.rotor_inertia / self._rotor_ic * (p.rotor_inertia - b.rotor_armature)
            k = p.stiffness / (b.coef * b.coef)
        self.link_body.mass = mass
        self.link_body.ipos = ipos
        self.link_body.iquat = b.link_iquat
        self.link_body.inertia = link_i
        self.rotor_body.mass = b.rotor_mass
        self.rotor_body.ipos = b.rotor_ipos
        self.rotor_body.iquat = b.rotor_iquat
        self.rotor_body.inertia = rotor_i
        self.spring.stiffness[0] = b.params.stiffness / (b.coef * b.coef) if k is None else k
        if self.bob is not None and self.bob_pos is not None:
            self.bob.pos = self.bob_pos if own else ipos
        plant = _IDEAL if plant is None else plant
        for field, kind, role, attr, _array in PLANT_MJCF:
            v = getattr(plant, field)
            if kind == "joint":
                joint = self.link if role == "link" else self.rotor
                value = v + (b.rotor_armature if field == "armature" else 0.0)
                if isinstance(getattr(joint, attr), np.ndarray):  # damping is a polynomial: its first coefficient
                    getattr(joint, attr)[0] = value
                else:
                    setattr(joint, attr, value)
            elif math.isfinite(v):
                self.motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                self.motor.ctrlrange = [-v, v]
            else:
                self.motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
                self.motor.ctrlrange = [0.0, 0.0]


def _same_arm(p: RobotParams, q: RobotParams) -> bool:
    return all(getattr(p, f) == getattr(q, f) for f in MODEL_FIELDS)


_IDEAL = Plant()


@functools.lru_cache(maxsize=64)
def _prepared(path: Path, digest: str, observer: bool) -> PreparedArm:
    return PreparedArm(_base(path, digest), observer)


def prepared_arm(path: str | Path | None, observer: bool) -> PreparedArm:
    """The arm file ``path`` (None: the shipped arm) prepared for attaching (cached; see :class:`PreparedArm`)."""
    base = arm_base(path)
    return _prepared(base.path, base.digest, observer)
