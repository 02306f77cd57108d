"""Scenarios built in Python are checked on construction (files are checked by the loader)."""

from dataclasses import replace

import numpy as np
import pytest

from mjconsensus.scenarios.examples import example1, example2, example3
from mjconsensus.scenarios.types import ChainScenario
from mjconsensus.theory.gains import ChainGains


def test_shapes_and_counts_are_checked():
    sc = example1()
    with pytest.raises(ValueError, match=r"q0 must have shape \(N, 4\), got \(5, 3\)"):
        replace(sc, q0=np.zeros((5, 3)))
    with pytest.raises(ValueError, match="the graphs have 5 agents, the initial state 4"):
        replace(sc, q0=np.zeros((4, 4)))
    with pytest.raises(ValueError, match="gains are for order m = 3, the agents have m = 4"):
        replace(sc, gains=ChainGains([1.0, 2.0]))
    with pytest.raises(ValueError, match="dt must be positive"):
        replace(sc, dt=0.0)
    with pytest.raises(ValueError, match=r"K3 must have shape \(4,\), got \(3,\)"):
        replace(example2(), K3=np.ones(3))
    with pytest.raises(ValueError, match=r"z0 must have shape \(4, 4\)"):
        replace(example3(), z0=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="x0 must be finite"):
        replace(example3(), x0=np.full((4, 4), np.nan))


def test_observer_chain_needs_C_and_defaults_s0():
    sc = example1()
    x0 = np.ones((5, 4))
    with pytest.raises(ValueError, match="needs the output matrix C"):
        ChainScenario("c", sc.gains, sc.schedule, x0, 1.0, K3=np.ones(4))
    ok = ChainScenario("c", sc.gains, sc.schedule, x0, 1.0, C=[1, 0, 0, 0], K3=[-4, -6, -4, -1])
    assert ok.s0.shape == (5, 4) and not ok.s0.any() and ok.C.shape == (4,)
