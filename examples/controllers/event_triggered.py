"""An event-triggered protocol: an arm broadcasts only when its state has moved by more than
``threshold`` (in the max norm) since its last message; between messages its neighbours use
the last one they received. The summary's ``messages_sent`` counts what was sent.

Same feedback as the paper's protocol, on the last broadcast states:
u_i = K1 x_i - sum_j alpha_ij K2 (x_i - xhat_j), xhat_j the last state arm j sent.
"""

import numpy as np

import mjconsensus as mc


class EventTriggered(mc.Controller):
    level = "protocol"

    def __init__(self, threshold=0.05):
        self.threshold = float(threshold)

    def start(self, run):
        self.K1, self.K2 = run.K1, run.K2
        self.sent = np.full((run.n, 4), np.inf)  # the last state each arm sent (none yet)

    def message(self, obs):
        moved = np.max(np.abs(obs.x - self.sent), axis=1) > self.threshold
        self.sent[moved] = obs.x[moved]
        out = np.full_like(obs.x, np.nan)  # a NaN row: this arm sends nothing now
        out[moved] = obs.x[moved]
        return out

    def act(self, obs, inbox):
        xbar = obs.x @ self.K2
        xhat = inbox.value @ self.K2  # (N, N): K2 of the last state i received from j
        w = obs.graph * inbox.valid
        return obs.x @ self.K1 - np.sum(w * (xbar[:, None] - xhat), axis=1)
