"""What both MuJoCo controllers need to know of a robot scenario, and the run's random draws.

:class:`ControlPlan` is read once from a :class:`~mjconsensus.scenarios.types.RobotScenario`
at a time step: gains, each arm's nominal model, the Laplacians and the directed edges of their
union, the sample period and delays in steps and samples, noise, quantisation, saturation. The
readable Python controller (:class:`~mjconsensus.simulation.controller.ConsensusController`)
and the compiled one (:class:`~mjconsensus.simulation.native.NativeController`) are built from
the same plan and consume the same :class:`Draws`, so they give the same trajectory to rounding.

Timing (docs/robots.md): a *sample* is taken every ``period`` time steps (every step when
``rate_hz = 0``). Noise and message losses are drawn once per sample. With ``continuous`` (no
sampling, no actuation delay) the torque is evaluated at every integrator stage, else at the
first stage of a sample's step and held. With an ideal network the protocol reads the
neighbours' current values; otherwise, at each sample, every edge active in that sample's graph
carries one message ``K2 x_j`` from its sender j, which arrives ``network_delay`` samples later
unless it is lost (an edge that is switched off carries nothing). The protocol uses, on each
edge of the active graph, the last message that has arrived on it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from mjconsensus.scenarios.robot_effects import run_delays, steps_per_sample
from mjconsensus.scenarios.types import RobotScenario
from mjconsensus.theory.gains import chain_matrices
from mjconsensus.theory.robot import ArmParams

__all__ = ["ControlPlan", "GraphEdges", "Draws", "Tally", "quantise", "first_sample", "CHANNELS"]

CHANNELS = ("q_link", "dq_link", "q_rotor", "dq_rotor")  # measured with sensing.measure = "joints"


@dataclass(frozen=True, eq=False)
class GraphEdges:
    """One graph's edges as entries of the union's edge list: ``receivers``, ``senders``, ``edge`` ids and
    ``weights``, each ``(E_g,)``."""

    receivers: np.ndarray
    senders: np.ndarray
    edge: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        _read_only(self)


@dataclass(frozen=True, eq=False)
class ControlPlan:
    """A robot scenario as its controllers use it (arrays are read-only; agents 0..N-1).

    Attributes:
      n: arms. K1, K2: ``(4,)`` protocol gains. K3: ``(4,)`` observer gain, or None (joints measured).
      nominal: each arm's model (the ``[agent]`` values) as ``(N,)`` arrays.
      laplacians: ``(N, N)`` dense, one per graph.
      edges: ``(E, 2)`` the directed edges ``(receiver, sender)`` of the union of all graphs.
      graph_edges: per graph, its edges as union edge ids with their weights.
      period: time steps per sample. continuous: the torque is evaluated at every integrator stage.
      ideal_network: neighbours' current values (no delay, no loss).
      network_delay, actuation_delay: in samples, at most one more than the run's last sample
        (:func:`~mjconsensus.scenarios.robot_effects.run_delays`: a longer delay delivers nothing in the run).
      noise_std [rad, rad/s], angle_step [rad] (0: none), saturation [N m] (inf: none).
      loss: message loss probability; noise_seed, loss_seed: the draws' seeds.
      s0: ``(N, 4)`` initial estimates, or None (each arm's first measured link angle, then 0).
      dt: the time step [s].
    """

    n: int
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray | None
    nominal: ArmParams
    laplacians: tuple[np.ndarray, ...]
    edges: np.ndarray
    graph_edges: tuple[GraphEdges, ...]
    period: int
    continuous: bool
    ideal_network: bool
    network_delay: int
    actuation_delay: int
    noise_std: float
    angle_step: float
    saturation: float
    loss: float
    noise_seed: int
    loss_seed: int
    s0: np.ndarray | None
    dt: float = 0.0

    def __post_init__(self) -> None:
        _read_only(self)
        for L in self.laplacians:
            L.setflags(write=False)

    @classmethod
    def from_scenario(cls, sc: RobotScenario, dt: float, *, steps: int | None = None) -> ControlPlan:
        """The plan of ``sc`` at time step ``dt`` [s], for a run of ``steps`` steps (None: delays not capped)."""
        laplacians = tuple(np.array(L, float) for L in sc.schedule.laplacians())
        union = np.zeros((sc.n_agents, sc.n_agents), dtype=bool)
        for g in sc.schedule.graphs:
            union |= np.asarray(g.weights) != 0
        np.fill_diagonal(union, False)
        receivers, senders = np.nonzero(union)  # row-major: edges sorted by receiver, then sender
        edge_id = -np.ones(union.shape, dtype=int)
        edge_id[receivers, senders] = np.arange(len(receivers))
        graph_edges = []
        for g in sc.schedule.graphs:
            w = np.asarray(g.weights, float).copy()
            np.fill_diagonal(w, 0.0)
            r, s = np.nonzero(w)
            graph_edges.append(GraphEdges(r, s, edge_id[r, s], w[r, s]))
        timing = sc.controller
        network_delay, actuation_delay = run_delays(sc, dt, steps)
        return cls(
            n=sc.n_agents,
            K1=np.asarray(sc.gains.K1, float),
            K2=np.asarray(sc.gains.K2, float),
            K3=None if sc.K3 is None else np.asarray(sc.K3, float),
            nominal=sc.arm_params,
            laplacians=laplacians,
            edges=np.stack([receivers, senders], axis=1),
            graph_edges=tuple(graph_edges),
            period=steps_per_sample(timing, dt),
            continuous=timing.continuous,
            ideal_network=sc.network.ideal,
            network_delay=network_delay,
            actuation_delay=actuation_delay,
            noise_std=sc.sensing.noise_std,
            angle_step=sc.sensing.angle_step,
            saturation=sc.plant.torque_saturation,
            loss=sc.network.loss,
            noise_seed=sc.sensing.seed,
            loss_seed=sc.network.seed,
            s0=None if sc.s0 is None else np.asarray(sc.s0, float),
            dt=float(dt),
        )

    @property
    def observer(self) -> bool:
        return self.K3 is not None

    @property
    def channels(self) -> int:
        """Measured channels per arm: the link angle, or the four joint values."""
        return 1 if self.observer else len(CHANNELS)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def adjacency(self) -> tuple[np.ndarray, ...]:
        """Each graph's ``(N, N)`` weights ``alpha_ij`` (arm i receives from arm j), zero diagonal."""
        out = []
        for L in self.laplacians:
            a = -np.array(L, float)
            np.fill_diagonal(a, 0.0)
            a.setflags(write=False)
            out.append(a)
        return tuple(out)

    @property
    def chain(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` of each arm's linearised chain: shift, ``e4`` and ``C = e1`` (the link angle)."""
        A, B = chain_matrices(4)
        return A, B.ravel(), np.eye(4)[0]


@dataclass(frozen=True)
class Tally:
    """What a controller has counted so far in a run.

    Attributes:
      peak_applied: the largest |torque| applied, after the motor's saturation, at any stage [N m].
      peak_requested: the largest |torque| the controller asked for [N m] (NaN once one was NaN).
      messages_sent: messages due on the network (delivered or lost); messages_lost: of them, lost.

    A step the run does not keep (it stopped the run) and the evaluation after the last step
    (which records the last row, but is never applied) are taken back with ``restore``.
    """

    peak_applied: float = 0.0
    peak_requested: float = 0.0
    messages_sent: int = 0
    messages_lost: int = 0


def _read_only(obj: object) -> None:
    """Make each numpy array attribute of a frozen dataclass read-only (a copy: the caller's stays writable)."""
    for name, value in vars(obj).items():
        if isinstance(value, np.ndarray):
            value = value.copy()
            value.setflags(write=False)
            object.__setattr__(obj, name, value)


def quantise(angle: ArrayLike, step: float) -> np.ndarray:
    """An encoder reading: ``angle`` rounded to the nearest multiple of ``step`` (ties to even); 0: as is."""
    angle = np.asarray(angle, dtype=float)
    return angle if step == 0 else step * np.rint(angle / step)


def first_sample(step: int, period: int) -> int:
    """The first sample taken at or after time step ``step``."""
    return -(-step // period)


class Draws:
    """The seeded draws of a run, per sample, in sample order; any sample from the oldest one kept on.

    ``take(a, b)`` returns ``(noise, lost)`` for samples ``a .. b-1``: noise ``(b - a, N, channels)``
    standard normal (None without noise) from ``default_rng(noise_seed)``, and lost ``(b - a, E)``
    booleans, True with probability ``loss`` (None without loss), from ``default_rng(loss_seed)``.
    Samples are drawn in order and kept from ``a`` on, so a sample read twice (the first one,
    for the initial estimate and at its step) is the same draw, however the run is chunked.
    """

    def __init__(self, plan: ControlPlan):
        self._start = self._stop = 0  # the samples kept: _start .. _stop - 1
        self._noise: _Stream | None = None
        self._lost: _Stream | None = None
        if plan.noise_std > 0:
            rng = np.random.default_rng(plan.noise_seed)
            shape = (plan.n, plan.channels)
            self._noise = _Stream(lambda k: rng.standard_normal((k, *shape)), np.empty((0, *shape)))
        if plan.loss > 0 and plan.n_edges:
            rng_loss, p, e = np.random.default_rng(plan.loss_seed), plan.loss, plan.n_edges
            self._lost = _Stream(lambda k: rng_loss.random((k, e)) < p, np.empty((0, e), dtype=bool))

    def take(self, a: int, b: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``(noise, lost)`` of samples ``a .. b-1`` (see the class docstring)."""
        if a < self._start or b < a:
            raise ValueError(f"samples {a}..{b - 1} were requested, but draws before {self._start} are gone")
        more, drop = max(0, b - self._stop), a - self._start
        out: list[np.ndarray | None] = []
        for stream in (self._noise, self._lost):
            if stream is None:
                out.append(None)
                continue
            stream.kept = np.concatenate([stream.kept, stream.draw(more)])[drop:]
            out.append(np.ascontiguousarray(stream.kept[: b - a]))
        self._start, self._stop = a, max(self._stop, b)
        return out[0], out[1]


@dataclass(eq=False)
class _Stream:
    """One seeded sequence of draws: ``draw(k)`` makes the next ``k`` samples; ``kept`` the ones kept."""

    draw: Callable[[int], np.ndarray]
    kept: np.ndarray
