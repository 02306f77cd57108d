"""A torque-level PD consensus law that ignores the linearisation.

tau_i = MgL_i sin(q_i) + kp sum_j alpha_ij (q_j - q_i) - kd dq_rotor_i

Gravity is compensated at the measured link angle, each arm is pulled towards the link angles
its neighbours last sent, and the rotor is damped. No model of the flexible joint beyond MgL:
a law a practitioner would try first. On Example 1 it needs about 120 s to bring the link angles
within 0.03 rad of each other (the paper's protocol: 24 s), but with at most ~19 N m of
torque where the paper's protocol asks for 2230 N m (docs/controllers.md).
"""

import numpy as np

import mjconsensus as mc


class PDTorque(mc.Controller):
    level = "torque"

    def __init__(self, kp=3.0, kd=10.0):
        self.kp, self.kd = float(kp), float(kd)

    def start(self, run):
        self.mgl = run.arms.mgl  # (N,) each arm's nominal M g L

    def message(self, obs):
        return obs.q_link[:, None]

    def act(self, obs, inbox):
        w = obs.graph * inbox.valid
        pull = np.sum(w * (inbox.value[:, :, 0] - obs.q_link[:, None]), axis=1)
        return self.mgl * np.sin(obs.q_link) + self.kp * pull - self.kd * obs.dq_rotor
