"""The built-in consensus protocol as Python ``mc.Controller`` implementations (``mc.controllers``).

:class:`Consensus` is the paper's protocol (eq. protocol) at protocol level: each arm
broadcasts ``K2 x_i`` and applies

    u_i = K1 x_i - sum_j alpha_ij (K2 x_i - m_ij)

over the active graph, ``m_ij`` the last message arm i received from arm j (an edge with no
message yet contributes nothing). It reproduces the compiled controller to rounding in each
of its modes: joints measured or ``[observer]`` estimates, ideal or delayed and lossy network
(the project applies the observer, the network, the linearising torque, the actuation delay
and saturation around it). :class:`ConsensusTorque` is the same protocol at torque level,
the linearising torque written out here (the nominal ``[agent]`` model, from
:class:`~mjconsensus.simulation.interface.RunInfo`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from mjconsensus.simulation.interface import Controller, Inbox, Observation, RunInfo
from mjconsensus.theory.robot import joints_from_state, linearising_torque

__all__ = ["Consensus", "ConsensusTorque"]


class Consensus(Controller):
    """The paper's protocol, ``u_i = K1 x_i - sum_j alpha_ij (K2 x_i - K2 x_j)`` over the messages received.

    ``K1``, ``K2``: ``(4,)`` gains; default the scenario's.
    """

    level = "protocol"

    def __init__(self, K1: ArrayLike | None = None, K2: ArrayLike | None = None):
        self._given = (K1, K2)
        self._seen: tuple[np.ndarray | None, np.ndarray] = (None, np.zeros(0))  # message's (obs.x, K2 x), for act
        self.K1 = np.zeros(4) if K1 is None else K1
        self.K2 = np.zeros(4) if K2 is None else K2

    @property
    def K1(self) -> np.ndarray:
        """``(4,)`` gain."""
        return self._K1

    @K1.setter
    def K1(self, value: ArrayLike) -> None:
        self._K1 = np.asarray(value, float)

    @property
    def K2(self) -> np.ndarray:
        """``(4,)`` gain."""
        return self._K2

    @K2.setter
    def K2(self, value: ArrayLike) -> None:
        self._K2 = np.asarray(value, float)
        self._seen = (None, self._seen[1])

    def start(self, run: RunInfo) -> None:
        """Take the scenario's gains where none were given."""
        if self._given[0] is None:
            self.K1 = run.K1
        if self._given[1] is None:
            self.K2 = run.K2

    def message(self, obs: Observation) -> np.ndarray:
        """``K2 x_i``, ``(N, 1)``."""
        xbar = obs.x.dot(self._K2)
        self._seen = (obs.x, xbar)  # act of the same observation reuses it
        return xbar[:, None].copy()  # the caller's to change

    def act(self, obs: Observation, inbox: Inbox) -> np.ndarray:
        """``u``, ``(N,)``."""
        x, (seen, xbar) = obs.x, self._seen
        if seen is not x:
            xbar = x.dot(self._K2)
        # sum_j w_ij (K2 x_i - m_ij), w = alpha_ij where a message has arrived (else nothing), in
        # place and summed in order: the compiled controller's arithmetic, bit for bit
        e = xbar[:, None] - inbox.value[:, :, 0]
        e *= obs.graph
        e *= inbox.valid
        return x.dot(self._K1) - _sum(e, 1)


_sum = np.add.reduce  # without ndarray.sum's Python wrapper


class ConsensusTorque(Consensus):
    """:class:`Consensus` at torque level: its ``u`` turned into the feedback-linearising torque here."""

    level = "torque"

    def start(self, run: RunInfo) -> None:
        """The gains, and the nominal arms for the torque."""
        super().start(run)
        self.arms = run.arms

    def act(self, obs: Observation, inbox: Inbox) -> np.ndarray:
        """The linearising torque for the protocol's ``u``, ``(N,)`` [N m]."""
        u = super().act(obs, inbox)
        if obs.dq_link is None:  # link angle measured: the joints from the observer's estimate
            q1, dq1, q2, dq2 = joints_from_state(obs.x, self.arms).T
        else:
            q1, dq1, q2, dq2 = obs.q_link, obs.dq_link, obs.q_rotor, obs.dq_rotor
        return linearising_torque(q1, dq1, q2, dq2, u, self.arms)
