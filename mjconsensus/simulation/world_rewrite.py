"""Rewriting a compiled world for other arms (a sweep's next case) instead of compiling again.

:func:`arm_template` is one arm alone, compiled through the same builder as a world; its
per-element arrays (floats and flags: masses, inertias, positions, stiffness, damping, friction,
the motor's range, ...) are copied into that arm's rows of the world (:func:`arm_rows` finds them),
``mj_setConst`` recomputes what depends on them and :func:`mean_statistics` the solver's mean
inertia. Integer arrays are the structure: an arm whose template has other ones than the world's
arm cannot be written in (``ValueError``: build a new world).
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from mjconsensus.scenarios.robot_effects import Plant
from mjconsensus.simulation.arm_files import prepared_arm
from mjconsensus.simulation.world_spec import attach_arm
from mjconsensus.theory.robot import RobotParams

__all__ = ["arm_template", "arm_rows", "int_signature", "mean_statistics", "write_arms"]

# Compiled arrays that belong to one element each, by the element's prefix, and where the count is.
_OWNED_BY_BODY = {"jnt": "jnt_bodyid", "dof": "dof_bodyid", "geom": "geom_bodyid", "site": "site_bodyid"}
_OWNED_BY_BODY |= {"cam": "cam_bodyid", "light": "light_bodyid"}
_IN_ORDER = {"tendon": "ntendon", "wrap": "nwrap", "actuator": "nu", "sensor": "nsensor", "eq": "neq"}
_COUNT = {"body": "nbody", "jnt": "njnt", "dof": "nv", "geom": "ngeom", "site": "nsite", "cam": "ncam"}
_COUNT |= {"light": "nlight", "bvh": "nbvh", "qpos": "nq", **_IN_ORDER}
_QPOS_ARRAYS = ("qpos0", "qpos_spring")  # per qpos entry, not prefixed
_QPOS_WIDTH = {int(mujoco.mjtJoint.mjJNT_FREE): 7, int(mujoco.mjtJoint.mjJNT_BALL): 4}  # else 1


@functools.lru_cache(maxsize=64)
def arm_template(
    params: RobotParams, plant: Plant | None = None, observer: bool = False, model: Path | None = None
) -> mujoco.MjModel:
    """One arm alone (file ``model``, None: the shipped arm) with ``params`` and ``plant`` written as a
    world's arm is, attached as ``arm_1/`` at the origin and compiled. Cached by its arguments."""
    arm = prepared_arm(model, observer)
    arm.write(params, plant, always=model is None)
    spec = mujoco.MjSpec()
    spec.copy_during_attach = True
    attach_arm(spec, arm, "arm_1/", (0.0, 0.0, 0.0))
    return spec.compile()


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


def arm_rows(m: mujoco.MjModel, ones: Sequence[mujoco.MjModel]) -> list[dict[str, np.ndarray]]:
    """Per arm (arm 1 first), ``prefix -> rows`` of its elements in compiled order; ``ones[i]`` is arm
    ``i + 1`` compiled alone (:func:`arm_template`), which says how many tendons, actuators, ... it has.

    A body belongs to arm i if its root (child of the world) is the body ``arm_<i>/``, which is
    left out itself (it only places the arm); joints, geoms, ... and bounding-volume nodes belong
    to their body's arm, qpos entries to their joint's; tendons, actuators, ... come arm by arm
    after the scene's own, in the order the arms were attached.
    """
    n_arms = len(ones)
    roots = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"arm_{i}/") for i in range(1, n_arms + 1)]
    if min(roots) < 0:
        raise ValueError("not an arms world: a body arm_<i>/ is missing")
    width = np.array([_QPOS_WIDTH.get(int(t), 1) for t in m.jnt_type], dtype=int)
    out: list[dict[str, np.ndarray]] = []
    for r in roots:
        body = np.flatnonzero((m.body_rootid == r) & (np.arange(m.nbody) != r))
        has_bvh = body[m.body_bvhadr[body] >= 0]
        rows = {"body": body, "bvh": _ranges(m.body_bvhadr[has_bvh], m.body_bvhnum[has_bvh])}
        for prefix, owner in _OWNED_BY_BODY.items():
            rows[prefix] = np.flatnonzero(m.body_rootid[getattr(m, owner)] == r)
        rows["qpos"] = _ranges(m.jnt_qposadr[rows["jnt"]], width[rows["jnt"]])
        out.append(rows)
    for prefix, count in _IN_ORDER.items():
        per = np.array([getattr(one, count) for one in ones], dtype=int)
        start = getattr(m, count) - int(per.sum()) + np.concatenate([[0], np.cumsum(per)[:-1]])
        for rows, s, k in zip(out, start, per):
            rows[prefix] = np.arange(s, s + k)
    return out


def int_signature(m: mujoco.MjModel) -> str:
    """A hash of the compiled model's integer arrays: the structure (ids, addresses, types)."""
    h = hashlib.sha256()
    for name in sorted(dir(m)):
        a = getattr(m, name, None)
        if isinstance(a, np.ndarray) and a.dtype.kind == "i":
            h.update(name.encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def mean_statistics(m: mujoco.MjModel, d: mujoco.MjData) -> None:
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


def write_arms(
    m: mujoco.MjModel,
    rows: list[dict[str, np.ndarray]],
    signatures: Sequence[str],
    arms: Sequence[RobotParams],
    models: Sequence[Path | None],
    plant: Plant | None,
    observer: bool,
) -> None:
    """Copy each arm's template (its params, file, plant) into its rows of ``m``; ``signatures[i]``
    is the structure of arm i's template as the world was built. ``ValueError`` if one differs."""
    groups: dict[tuple, list[int]] = {}
    for i, key in enumerate(zip(arms, models)):
        groups.setdefault(key, []).append(i)
    for (p, model), which in groups.items():
        template = arm_template(p, plant, observer, model)
        if int_signature(template) != signatures[which[0]]:
            raise ValueError("an arm compiled with these parameters has another structure than the world's")
        src = arm_rows(template, [template])[0]
        for prefix, one in src.items():
            mine = np.stack([rows[i][prefix] for i in which])
            if mine.size:
                for name, a in _arrays(m, prefix).items():
                    if a.dtype.kind in "fbu":  # floats and flags; integers are the structure
                        a[mine.ravel()] = getattr(template, name)[np.tile(one, mine.shape[0])]
