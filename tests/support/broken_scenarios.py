"""Scenarios built in Python that fail a theorem condition (tests in several folders use them)."""

from __future__ import annotations

import numpy as np

import mjconsensus as mc
from mjconsensus.scenarios.examples import example1

X0 = np.arange(20.0).reshape(5, 4) / 10


def bad_observer_chain() -> mc.ChainScenario:
    """Issue 9's case: K3 = (1, 0, 0, 0), so A + K3 C (A the 4th-order shift, C = e1) has the
    characteristic polynomial s^4 - s^3: eigenvalues 1, 0, 0, 0."""
    base = example1()
    return mc.ChainScenario(
        "bad-observer", base.gains, base.schedule, X0, 5.0, dt=0.01, C=[1, 0, 0, 0], K3=[1, 0, 0, 0]
    )
