"""Arms described by a MuJoCo model file (``[agent] model = "my_arm.xml"``, docs/mujoco.md).

What the scenario layer knows of such an arm: the file, and the physical parameters that the
simulation layer read from the *compiled* model (:class:`ArmModel`). Compiling needs MuJoCo,
which this layer does not import: the reader is installed by the package
(``mjconsensus/__init__.py`` installs :func:`mjconsensus.simulation.arm_files.read_arm`) and
called through :func:`read_arm_model`, so that loading a scenario without a model file never
imports MuJoCo.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mjconsensus.theory.robot import RobotParams

__all__ = ["MODEL_FIELDS", "ArmModel", "ArmModelError", "install_reader", "read_arm_model"]

# The [agent] fields a model file gives (they are read from it, so a scenario may not give them too).
MODEL_FIELDS = ("mass", "com_length", "link_inertia", "rotor_inertia", "stiffness")


@dataclass(frozen=True)
class ArmModel:
    """One arm's model file and what was read from it.

    Attributes:
      path: the file, absolute.
      digest: SHA-256 of its bytes (a file edited since is another arm).
      params: M, L, I, J, k as compiled (gravity is the scenario's ``[agent] gravity``).
      gear: the motor's gear ratio (MuJoCo's ``gear``); the controller's torque is the rotor
        joint's, the motor's own torque is that divided by ``gear``.
      sources: one line per field of :data:`MODEL_FIELDS`, saying where in the compiled model it was read.
    """

    path: str
    digest: str
    params: RobotParams
    gear: float = 1.0
    sources: tuple[str, ...] = ()


class ArmModelError(ValueError):
    """A model file that is not a usable arm: the message is one line and names the file."""


_reader: Callable[[Path, float], ArmModel] | None = None


def install_reader(reader: Callable[[Path, float], ArmModel]) -> None:
    """Make ``reader(path, gravity)`` the function :func:`read_arm_model` calls."""
    global _reader
    _reader = reader


def read_arm_model(path: Path, gravity: float) -> ArmModel:
    """The arm in the MJCF file ``path``, read from the compiled model; ``ArmModelError`` if it is not one."""
    if _reader is None:  # pragma: no cover - the package installs it on import
        raise ArmModelError("no reader of arm model files is installed (import mjconsensus)")
    return _reader(path, gravity)
