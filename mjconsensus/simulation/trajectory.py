"""Simulation results: one dataclass that every output (summary, recording, plots) reads."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mjconsensus.simulation.result import MujocoResult

__all__ = ["Trajectory", "spread", "time_to_agreement", "sample_rows"]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated run, sampled at ``T`` instants.

    Attributes:
      times: ``(T,)`` seconds (continuous time) or step numbers ``k`` (discrete time).
      states: ``(T, N, m)`` the paper's agent states ``x_i``.
      inputs: ``(T, N)`` the protocol's ``u_i`` at each sample (applied on the step after it;
        the last row is what the protocol would apply next).
      graph_index: ``(T,)`` 0-based index of the graph active on the step that starts at
        each sample (for the last row, the step that would come next: ``sigma(t_end)``).
      estimates: ``(T, N, m)`` observer states ``s_i`` / ``z_i``, or None.
      joints: ``(T, N, 4)`` ``(q_link, dq_link, q_rotor, dq_rotor)`` for robot arms, or None.
      torques: ``(T, N)`` applied joint torques for robot arms (MuJoCo: as the controller
        applied them at the first integrator stage of the step from each sample, after the
        motor's saturation), or None.
      measured: ``(T, N)`` the link angles as the arms' controllers measured them (noise,
        quantisation, held between controller samples), or None where they measure exactly.
      discrete: True if ``times`` counts steps.
      status: ``"completed"``, ``"diverged"`` or ``"interrupted"``.
      message: why the run stopped early, if it did.
      mujoco: what MuJoCo reported (the world, ``qpos``, peaks, message counts, stepping time,
        warnings, out of memory: :class:`~mjconsensus.simulation.result.MujocoResult`), or None
        for the reference engine.
      scene: the 3D scene of the run's bodies an output attached (``outputs.recording``), or None.
    """

    times: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    graph_index: np.ndarray
    estimates: np.ndarray | None = None
    joints: np.ndarray | None = None
    torques: np.ndarray | None = None
    measured: np.ndarray | None = None
    discrete: bool = False
    status: str = "completed"
    message: str = ""
    mujoco: MujocoResult | None = None
    scene: Any = None

    @property
    def n_agents(self) -> int:
        return self.states.shape[1]

    @property
    def final_state(self) -> np.ndarray:
        return self.states[-1]

    @property
    def spread(self) -> float:
        return spread(self.states[-1])

    def truncated(self, n: int, *, status: str, message: str = "") -> Trajectory:
        """The first ``n`` samples, marked as stopped early."""
        cut = lambda a: None if a is None else a[:n]
        return Trajectory(
            self.times[:n],
            self.states[:n],
            self.inputs[:n],
            self.graph_index[:n],
            cut(self.estimates),
            cut(self.joints),
            cut(self.torques),
            cut(self.measured),
            self.discrete,
            status,
            message,
            self.mujoco,
            self.scene,
        )


def spread(values: np.ndarray) -> float:
    """``max`` over components of ``max_i - min_i`` for ``(N, ...)`` values."""
    v = np.asarray(values, float)
    return float(np.max(v.max(axis=0) - v.min(axis=0)))


def sample_rows(times: np.ndarray, rate_hz: float | None) -> np.ndarray:
    """Indices of the samples to keep at ``rate_hz``: the first at or after each tick, plus the last.

    ``None`` keeps every sample. Used for recordings, 3D poses and video frames.
    """
    times = np.asarray(times, float)
    if rate_hz is None or len(times) < 2:
        return np.arange(len(times))
    period = 1.0 / rate_hz
    ticks = np.arange(times[0], times[-1], period)
    idx = np.searchsorted(times, ticks - 1e-9 * period)
    return np.unique(np.append(idx[idx < len(times)], len(times) - 1))


def time_to_agreement(times: np.ndarray, values: np.ndarray, tol: float) -> float | None:
    """First time after which ``max_i v_i - min_i v_i`` stays below ``tol``. ``values`` is ``(T, N)``.

    A non-finite spread never counts as agreement.
    """
    s = values.max(axis=1) - values.min(axis=1)
    bad = np.flatnonzero(~(s < tol))
    if len(bad) == 0:
        return float(times[0])
    if bad[-1] == len(times) - 1:
        return None
    return float(times[bad[-1] + 1])
