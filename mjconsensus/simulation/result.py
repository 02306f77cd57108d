"""What a MuJoCo run reports beside its samples: one typed record, :class:`MujocoResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["MujocoResult"]


@dataclass(frozen=True, eq=False)
class MujocoResult:
    """What MuJoCo reports of a run (``trajectory.mujoco``).

    Attributes:
      world: the :class:`~mjconsensus.simulation.arms_world.ArmsWorld` that ran (its model and data:
        ``world.model``, or :attr:`model`).
      qpos: ``(T, nq)`` MuJoCo's ``qpos`` at the trajectory's samples (:attr:`final_qpos`: the last).
      controller: what computed the torque: ``"native"``, ``"python"`` or ``"python:ClassName"``.
      stepping_s: seconds of the stepping loop (the rest is set-up and the trajectory).
      peak_torque: the largest |torque| applied, at every stage of the steps taken (after
        saturation; not the step that stopped a run) [N m].
      peak_torque_requested: the largest the controller asked for, that step included [N m].
      messages_sent, messages_lost: the network's messages due at the samples of the steps taken,
        and of them lost.
      warnings: MuJoCo's warning counts by name (``BADQACC``, ...).
      steps: the steps taken.
      out_of_memory: why only the first and last samples were kept, or None.
      link_angles: ``(T, N)`` the link angles of every sample, where the trajectory keeps only its
        first and last (``simulate_mujoco(keep_samples=False)``: a sweep's case), else None.
    """

    world: Any
    qpos: np.ndarray
    controller: str = ""
    stepping_s: float = 0.0
    peak_torque: float = 0.0
    peak_torque_requested: float = 0.0
    messages_sent: int = 0
    messages_lost: int = 0
    warnings: dict[str, int] = field(default_factory=dict)
    steps: int = 0
    out_of_memory: str | None = None
    link_angles: np.ndarray | None = None

    @property
    def model(self):
        """The compiled ``mujoco.MjModel``."""
        return self.world.model

    @property
    def final_qpos(self) -> np.ndarray:
        return self.qpos[-1]
