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
        self._K = np.zeros((4, 2))  # columns K1, K2: x @ _K gives K1 x_i and K2 x_i in one product
        self._seen: tuple[np.ndarray | None, np.ndarray]  # message's (obs.x, obs.x @ _K), for act
        self.K1 = np.zeros(4) if K1 is None else K1
        self.K2 = np.zeros(4) if K2 is None else K2

    @property
    def K1(self) -> np.ndarray:
        """``(4,)`` gain (a copy; assign to change it)."""
        return self._K[:, 0].copy()

    @K1.setter
    def K1(self, value: ArrayLike) -> None:
        self._K[:, 0] = value
        self._seen = (None, self._K[:0])

    @property
    def K2(self) -> np.ndarray:
        """``(4,)`` gain (a copy; assign to change it)."""
        return self._K[:, 1].copy()

    @K2.setter
    def K2(self, value: ArrayLike) -> None:
        self._K[:, 1] = value
        self._seen = (None, self._K[:0])

    def start(self, run: RunInfo) -> None:
        """Take the scenario's gains where none were given."""
        if self._given[0] is None:
            self.K1 = run.K1
        if self._given[1] is None:
            self.K2 = run.K2

    def message(self, obs: Observation) -> np.ndarray:
        """``K2 x_i``, ``(N, 1)``."""
        xk = obs.x.dot(self._K)  # (N, 2): K1 x_i, K2 x_i; act of the same observation reuses it
        self._seen = (obs.x, xk)
        return xk[:, 1:].copy()  # the caller's to change

    def act(self, obs: Observation, inbox: Inbox) -> np.ndarray:
        """``u``, ``(N,)``."""
        x, (seen, xk) = obs.x, self._seen
        if seen is not x:
            xk = x.dot(self._K)
        # sum_j w_ij (K2 x_i - m_ij), w = alpha_ij where a message has arrived (else nothing), as one row-wise dot
        return xk[:, 0] - np.vecdot(obs.graph * inbox.valid, xk[:, 1:] - inbox.value[:, :, 0])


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
