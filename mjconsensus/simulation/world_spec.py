"""Composing the world of N arms as a ``mujoco.MjSpec`` (the fast builder).

The world is ``models/scene.xml`` with, per arm ``i = 1..N`` (the paper's numbering), a mount
site ``mount_<i>`` and the arm attached there, its names prefixed ``arm_<i>/`` (``arm_3/link``,
``arm_3/motor``, ...). Each arm is its file as :class:`~mjconsensus.simulation.arm_files.PreparedArm`
holds it, with the arm's own values (:class:`RobotParams`, ``[plant]``) written just before it is
attached: distinct arms cost no more than equal ones (no PyMJCF, no XML per arm).

An attach into a spec costs time in proportion to what the spec holds already, so N attaches into
the world take O(N^2); the arms are attached in groups of :data:`GROUP` into small specs, the
groups in blocks of :data:`BLOCK` groups into larger ones and the blocks into the world (1000 arms
in about half a second, 2490 in about a second).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco

from mjconsensus.scenarios.robot_effects import Plant
from mjconsensus.simulation.arm_files import PreparedArm, model_path, prepared_arm
from mjconsensus.theory.robot import RobotParams

__all__ = [
    "ARM_SPACING_M",
    "MOUNT_HEIGHT_M",
    "GROUP",
    "BLOCK",
    "ModelFile",
    "scene_options",
    "per_arm",
    "per_arm_models",
    "mount",
    "camera_pos",
    "check_count",
    "attach_arm",
    "build_spec",
]

ARM_SPACING_M = 2.4  # arms in a row along x; each link sweeps a circle of radius 1 m
MOUNT_HEIGHT_M = 1.3
GROUP = 32  # arms per small intermediate spec in build_spec
BLOCK = 16  # groups per larger intermediate spec: 512 arms

ModelFile = str | Path | None  # an arm's MJCF file; None: the shipped arm, its values written from RobotParams


def check_count(n_arms: object) -> int:
    """``n_arms`` as an int, or ``ValueError`` if it is not a positive whole number."""
    if isinstance(n_arms, bool) or not isinstance(n_arms, (int, float)) or int(n_arms) != n_arms or n_arms < 1:
        raise ValueError(f"n_arms must be a positive integer, got {n_arms!r}")
    return int(n_arms)


def per_arm(params: RobotParams | Sequence[RobotParams], n_arms: int) -> tuple[RobotParams, ...]:
    """One :class:`RobotParams` per arm (one given for all, or one per arm); one gravity for all."""
    if isinstance(params, RobotParams):
        return (params,) * int(n_arms)
    arms = tuple(params)
    if len(arms) != n_arms:
        raise ValueError(f"expected one RobotParams per arm ({n_arms}), got {len(arms)}")
    if len({a.gravity for a in arms}) > 1:
        raise ValueError("the arms share one world, so they must have one gravity")
    return arms


def per_arm_models(models: ModelFile | Sequence[ModelFile], n_arms: int) -> tuple[Path | None, ...]:
    """One model file per arm, resolved (None: the shipped arm)."""
    if models is None or isinstance(models, (str, Path)):
        models = (models,) * n_arms
    out = tuple(None if f is None else Path(f).resolve() for f in models)
    if len(out) != n_arms:
        raise ValueError(f"expected one model file per arm ({n_arms}), got {len(out)}")
    return out


def scene_options(gravity: float, *, dt: float, integrator: str) -> dict:
    """The world's ``<option>`` values: time step [s], integrator name, gravity (magnitude ``gravity`` [m/s^2])."""
    return {"timestep": float(dt), "integrator": integrator, "gravity": (0.0, 0.0, -float(gravity))}


def mount(i: int, n_arms: int) -> tuple[float, float, float]:
    """Where arm ``i`` (1..N) hangs [m]."""
    return (-(n_arms - 1) * ARM_SPACING_M / 2 + (i - 1) * ARM_SPACING_M, 0.0, MOUNT_HEIGHT_M)


def camera_pos(n_arms: int) -> tuple[float, float, float] | None:
    """The front camera pulled back so a long row stays in view (None: the scene's own)."""
    return (0.0, -8.6 * n_arms / 5, 1.5) if n_arms > 5 else None


def attach_arm(parent: mujoco.MjSpec, arm: PreparedArm, name: str, pos: Sequence[float]) -> None:
    """The arm's base as body ``name`` (as PyMJCF makes it) at ``pos``, names prefixed ``name``."""
    frame_body = parent.worldbody.add_body(name=name, pos=list(pos))
    frame_body.add_frame().attach_body(arm.root, name, "")


def _set_options(spec: mujoco.MjSpec, options: dict) -> None:
    spec.option.timestep = options["timestep"]
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{options['integrator'].upper()}")
    spec.option.gravity = list(options["gravity"])


def _spec() -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.copy_during_attach = True  # every attach copies what it attaches
    return spec


def build_spec(
    params: RobotParams | Sequence[RobotParams],
    n_arms: int,
    *,
    dt: float = 1e-3,
    integrator: str = "RK4",
    plant: Plant | None = None,
    observer: bool = False,
    models: ModelFile | Sequence[ModelFile] = None,
) -> mujoco.MjSpec:
    """The world of ``n_arms`` arms in a row along x, as a ``mujoco.MjSpec``.

    ``params``: one :class:`RobotParams` for all arms or one per arm (arm 1 first): what each
    arm is written with (the shipped arm always; an arm from a file where they are not the
    file's own, e.g. under ``[plant] mismatch``). ``models``: one file for all or one per arm
    (None: the shipped arm). ``plant``: the ``[plant]`` written into every arm; ``observer``: the
    arms carry the observer actuators.
    """
    n_arms = check_count(n_arms)
    arms, files = per_arm(params, n_arms), per_arm_models(models, n_arms)
    spec = mujoco.MjSpec.from_file(str(model_path("scene.xml")))
    spec.copy_during_attach = True  # every attach copies the arm
    _set_options(spec, scene_options(arms[0].gravity, dt=dt, integrator=integrator))
    for i in range(1, n_arms + 1):
        site = spec.worldbody.add_site(name=f"mount_{i}", pos=list(mount(i, n_arms)))
        site.size[0] = 0.01  # the other two entries keep MuJoCo's defaults, as in PyMJCF
    prepared = {f: prepared_arm(f, observer) for f in set(files)}
    firsts = range(1, n_arms + 1, GROUP)
    for b in range(0, len(firsts), BLOCK):
        block = _spec()
        for first in firsts[b : b + BLOCK]:
            group = _spec()
            for i in range(first, min(n_arms, first + GROUP - 1) + 1):
                arm = prepared[files[i - 1]]
                arm.write(arms[i - 1], plant, always=files[i - 1] is None)
                attach_arm(group, arm, f"{i}/", mount(i, n_arms))
            block.attach(group, prefix="_", frame=block.worldbody.add_frame())
        # each attach puts its prefix in front: "arm" + "_" + "3/link" is "arm_3/link" (an empty
        # prefix for the inner one would do, but MuJoCo warns that such a spec may not save)
        spec.attach(block, prefix="arm", frame=spec.worldbody.add_frame())
    camera = camera_pos(n_arms)
    if camera is not None:
        spec.camera("front").pos = list(camera)
    return spec
