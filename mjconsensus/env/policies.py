"""The paper's protocol written as a policy of the environments (numpy only)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["PaperProtocol"]


class PaperProtocol:
    """``u_i = K1 x_i - sum_j a_ij (K2 x_i - K2 m_ij)`` over the active graph, ``m_ij`` the last
    message arm i received from arm j (eq. protocol with the network of docs/robots.md).

    As a team policy (``mc.env.load``): ``policy(obs)`` returns ``u`` (N,). As one agent's
    (``mc.env.parallel_env``): ``policy.agent(obs_i)`` returns ``u_i`` (1,). Edges on which
    nothing has arrived yet count for nothing, as in the built-in controller.
    """

    def __init__(self, K1: ArrayLike, K2: ArrayLike):
        self.K1 = np.asarray(K1, float)
        self.K2 = np.asarray(K2, float)
        if self.K1.shape != (4,) or self.K2.shape != (4,):
            raise ValueError(f"K1 and K2 must have 4 entries each, got {self.K1.shape} and {self.K2.shape}")

    @classmethod
    def of(cls, scenario: Any) -> PaperProtocol:
        """The protocol with a scenario's gains (``scenario.gains.K1``, ``K2``)."""
        return cls(scenario.gains.K1, scenario.gains.K2)

    def __call__(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """The team's ``u`` (N,) from the team observation (``mc.env.load``)."""
        x, received = obs["x"], obs["inbox"] @ self.K2
        w = obs["graph"] * obs["inbox_valid"]
        xbar = x @ self.K2
        return x @ self.K1 - (w * (xbar[:, None] - received)).sum(axis=1)

    def agent(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """One agent's ``u_i`` (1,) from its own observation (``mc.env.parallel_env``)."""
        x = obs["x"]
        w = obs["weights"] * obs["mask"]
        xbar = x @ self.K2
        return np.array([x @ self.K1 - (w * (xbar - obs["inbox"] @ self.K2)).sum()])
