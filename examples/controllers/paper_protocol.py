"""The paper's protocol written as a user would: u_i = K1 x_i - sum_j alpha_ij K2 (x_i - x_j).

Each arm broadcasts the scalar K2 x_i; on each edge of the active graph it uses the last
message it received (an edge with no message yet contributes nothing). The project applies
the feedback-linearising torque for u, the network, sampling, delays and saturation around it,
so this run reproduces the built-in compiled controller (docs/controllers.md).
"""

import numpy as np

import mjconsensus as mc


class PaperProtocol(mc.Controller):
    level = "protocol"

    def start(self, run):
        self.K1, self.K2 = run.K1, run.K2  # the scenario's [gains]

    def message(self, obs):
        return (obs.x @ self.K2)[:, None]  # (N, 1): K2 x_i

    def act(self, obs, inbox):
        xbar = obs.x @ self.K2
        w = obs.graph * inbox.valid  # alpha_ij on the edges that have carried a message
        return obs.x @ self.K1 - np.sum(w * (xbar[:, None] - inbox.value[:, :, 0]), axis=1)
