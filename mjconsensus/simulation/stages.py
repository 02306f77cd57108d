"""The controller-side effects of a run, one named stage each, in the order a sample meets them.

=========  ======================================  ==========================================
stage      what it does                            scenario field
=========  ======================================  ==========================================
measure    :func:`measure_noise`,                  ``[sensing]`` noise_std, angle_step, seed
           :func:`measure_quantise`
transmit   :meth:`Network.transmit_delay`,         ``[network]`` delay_s, loss, seed
           :meth:`Network.transmit_loss`
actuate    :meth:`Actuation.actuate_delay`,        ``[controller]`` rate_hz, delay_s;
           :meth:`Actuation.actuate_hold`,         ``[plant]`` torque_saturation
           :func:`actuate_saturate`
=========  ======================================  ==========================================

The compiled controller (``native_controller.c``) has C functions of the same names doing the
same arithmetic; the Python controllers (the readable built-in one and every user
``mc.Controller``) use these. Both read the same :class:`~mjconsensus.simulation.control_plan.Draws`,
so a run is the same whichever computes it. A new effect is one function here, its C twin, and
its field in ``scenarios/robot_effects.py`` (docs/architecture.md).
"""

from __future__ import annotations

import math

import numpy as np

from mjconsensus.simulation.control_plan import ControlPlan, quantise
from mjconsensus.simulation.interface import Inbox, Observation
from mjconsensus.theory.robot import ArmParams, joints_from_state, state_from_joints

__all__ = [
    "measure_noise",
    "measure_quantise",
    "measure",
    "Network",
    "Actuation",
    "actuate_saturate",
    "linearised_input",
]


# ---- measure --------------------------------------------------------------------------------
def measure_noise(values: np.ndarray, noise: np.ndarray | None, std: float) -> np.ndarray:
    """A reading with its noise: ``values + std * noise`` (``noise`` standard normal; None: as is)."""
    return values if noise is None else values + std * noise


def measure_quantise(angle: np.ndarray, step: float) -> np.ndarray:
    """An encoder's reading: ``angle`` rounded to the nearest multiple of ``step`` (0: as is)."""
    return quantise(angle, step)


def measure(
    plan: ControlPlan,
    true: list[np.ndarray],
    estimate: np.ndarray | None,
    noise: np.ndarray | None,
    t: float,
    sample: int,
    graph: np.ndarray,
) -> tuple[Observation, list[np.ndarray]]:
    """``(obs, joints)`` at one sample: what the controller observes, and the joints the linearising torque uses.

    ``true``: the true ``[q_link, dq_link, q_rotor, dq_rotor]`` (``(N,)`` each; with an observer only
    the link angle is read); ``estimate``: the observers' ``(N, 4)`` states, or None; ``noise``:
    this sample's ``(N, channels)`` draws, or None.
    """
    std, step = plan.noise_std, plan.angle_step
    if estimate is not None:
        y = measure_quantise(measure_noise(true[0], None if noise is None else noise[:, 0], std), step)
        joints = list(joints_from_state(estimate, plan.nominal).T)
        return Observation(t, estimate, y, None, None, None, graph, sample), joints
    q = [measure_noise(true[c], None if noise is None else noise[:, c], std) for c in range(4)]
    q[0], q[2] = measure_quantise(q[0], step), measure_quantise(q[2], step)
    x = state_from_joints(q[0], q[1], q[2], q[3], plan.nominal)
    return Observation(t, x, q[0], q[1], q[2], q[3], graph, sample), q


# ---- transmit -------------------------------------------------------------------------------
class Network:
    """The ``[network]`` stage: messages ``(N, M)`` over the directed edges of the union of the graphs.

    Non-ideal: at each sample every edge of that sample's graph carries its sender's message
    (:meth:`transmit_delay`: it arrives ``network_delay`` samples later), unless it is lost
    (:meth:`transmit_loss`: the receiver keeps its last message). Ideal
    (:meth:`transmit_ideal`): each edge holds the sender's current message. A message row of
    NaN is not sent. ``messages_sent`` counts the messages due (delivered or lost),
    ``messages_lost`` those lost. The :class:`Inbox` is updated in place as messages arrive.
    """

    def __init__(self, plan: ControlPlan):
        self.plan = plan
        self.messages_sent = 0
        self.messages_lost = 0
        n = plan.n
        self._ring: np.ndarray | None = None  # (delay + 1, N, M) messages sent at each sample
        self._ring_graph = np.zeros(plan.network_delay + 1, dtype=int)
        self._box = Inbox(np.zeros((n, n, 0)), np.zeros((n, n), dtype=bool))
        self._receivers, self._senders = plan.edges[:, 0], plan.edges[:, 1]
        self._all_valid = False  # every union edge holds a message

    def _width(self, messages: np.ndarray) -> None:
        m, n = messages.shape[1], self.plan.n
        if self._ring is None:
            self._box = Inbox(np.zeros((n, n, m)), self._box.valid)
            self._ring = np.full((self.plan.network_delay + 1, n, m), np.nan)
        elif self._ring.shape[2] != m:
            raise ValueError(f"the message width changed from {self._ring.shape[2]} to {m} during the run")

    def _deliver(self, receivers: np.ndarray, senders: np.ndarray, m: np.ndarray) -> None:
        self._box.value[receivers, senders] = m
        self._box.valid[receivers, senders] = True

    def transmit_ideal(self, messages: np.ndarray) -> None:
        """Every edge holds its sender's current message (a NaN row: the last one stays)."""
        if self._ring is None or self._ring.shape[2] != messages.shape[1]:
            self._width(messages)
        r, s = self._receivers, self._senders
        if not math.isnan(np.add.reduce(messages, axis=None)):  # every arm sends (the common case)
            self._box.value[:] = messages  # row j to every receiver i; also off the edges, where valid stays False
            if not self._all_valid:
                self._box.valid[r, s] = self._all_valid = True
            return
        m = messages[s]
        sending = ~np.isnan(m).any(axis=1)
        self._deliver(r[sending], s[sending], m[sending])

    def transmit_delay(self, sample: int, graph: int, messages: np.ndarray, lost: np.ndarray | None) -> None:
        """Send ``messages`` on the edges of ``graph``; deliver those sent ``network_delay`` samples ago."""
        self._width(messages)
        assert self._ring is not None
        ring = self.plan.network_delay + 1
        self._ring[sample % ring], self._ring_graph[sample % ring] = messages, graph
        sent_at = sample - self.plan.network_delay
        if sent_at < 0:
            return
        e = self.plan.graph_edges[self._ring_graph[sent_at % ring]]  # the edges that were on when it was sent
        m = self._ring[sent_at % ring][e.senders]
        sending = ~np.isnan(m).any(axis=1)
        arrives = self.transmit_loss(sending, None if lost is None else lost[e.edge])
        self.messages_sent += int(sending.sum())
        self._deliver(e.receivers[arrives], e.senders[arrives], m[arrives])

    def transmit_loss(self, sending: np.ndarray, lost: np.ndarray | None) -> np.ndarray:
        """Which of the messages ``sending`` arrive: those not lost (``lost``: this sample's draws on their edges)."""
        if lost is None:
            return sending
        self.messages_lost += int((sending & lost).sum())
        return sending & ~lost

    def inbox(self) -> Inbox:
        """The last messages as ``(N, N, M)`` values and ``(N, N)`` valid flags (the network's own
        arrays, updated in place: copy them to keep a sample's inbox)."""
        return self._box


# ---- actuate --------------------------------------------------------------------------------
class Actuation:
    """The ``[controller]`` actuation stage: a sample's ``(torque, u)`` is applied ``actuation_delay``
    samples later (:meth:`actuate_delay`) and held until the next (:meth:`actuate_hold`); with
    ``continuous`` (no sampling, no delay) at once."""

    def __init__(self, plan: ControlPlan):
        self.plan = plan
        n = plan.n
        self._fifo = np.zeros((plan.actuation_delay + 1, 2, n))  # (torque, u) of each sample, a ring
        self.tau = np.zeros(n)  # what is applied now (before saturation)
        self.u = np.zeros(n)

    def actuate_delay(self, sample: int, tau: np.ndarray, u: np.ndarray) -> None:
        """Queue the torque computed at ``sample`` (and the ``u`` it realises)."""
        if self.plan.continuous:
            self.tau, self.u = tau, u
            return
        self._fifo[sample % (self.plan.actuation_delay + 1)] = (tau, u)

    def actuate_hold(self, sample: int) -> None:
        """From ``sample`` on, hold what was computed ``actuation_delay`` samples ago (zeros before)."""
        delay = self.plan.actuation_delay
        if not self.plan.continuous and sample >= delay:
            self.tau, self.u = self._fifo[(sample - delay) % (delay + 1)].copy()


def actuate_saturate(tau: np.ndarray, saturation: float) -> np.ndarray:
    """What the motor applies: ``tau`` clipped to ``[-saturation, saturation]`` (MuJoCo's ctrlrange)."""
    return np.clip(tau, -saturation, saturation)


def linearised_input(
    q1: np.ndarray, dq1: np.ndarray, q2: np.ndarray, dq2: np.ndarray, tau: np.ndarray, p: ArmParams
) -> np.ndarray:
    """The ``u`` a torque realises on the linearised chain: the inverse of
    :func:`~mjconsensus.theory.robot.linearising_torque` (``dq2`` does not enter)."""
    del dq2
    I, J, k, mgl = p.link_inertia, p.rotor_inertia, p.stiffness, p.mgl
    g, kI, kJ = mgl / I, k / I, k / J
    s, c = np.sin(q1), np.cos(q1)
    return tau * k / (I * J) + g * s * (dq1 * dq1 + g * c + kI) + kI * (q1 - q2) * (kI + kJ + g * c)
