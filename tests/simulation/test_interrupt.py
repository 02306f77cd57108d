"""A Ctrl-C press is never lost, even when Python would swallow its KeyboardInterrupt.

Python's default handler raises KeyboardInterrupt wherever the main thread happens to be;
inside a ``__del__`` (or a garbage-collector callback, as hypothesis installs one) that
exception is only reported as "ignored" and the run would go on to the end. CI saw exactly
that once. Each test here delivers the signal from inside a ``__del__``, deterministically.
"""

from __future__ import annotations

import os
import signal
from dataclasses import replace

import numpy as np
import pytest
from ci_requirements import require_native

from mjconsensus._util.signals import ctrl_c_flag
from mjconsensus.scenarios.examples import example1, example3
from mjconsensus.simulation import reference
from mjconsensus.simulation.mujoco_engine import simulate_mujoco


class _PressOnDelete:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)  # Python runs the handler here, inside __del__


def _press_inside_del():
    _PressOnDelete()  # created and collected at once


def test_a_press_inside_del_sets_the_flag():
    with ctrl_c_flag() as pressed:
        assert not pressed()
        _press_inside_del()
        assert pressed()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_second_press_raises():
    with ctrl_c_flag() as pressed, pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        assert pressed()
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):  # the handler runs at the next bytecode boundary
            pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_handler_of_the_process_is_left_alone():
    seen = []
    previous = signal.signal(signal.SIGINT, lambda *a: seen.append(1))
    try:
        with ctrl_c_flag() as pressed:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                pass
            assert not pressed() and seen == [1]
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("controller", ["native", "python"])
def test_mujoco_run_stops_on_a_press_python_would_swallow(controller):
    if controller == "native":
        require_native()
    calls = []

    def progress(done, total):  # called between dwell intervals
        calls.append(done)
        if len(calls) == 3:
            _press_inside_del()

    traj, _ = simulate_mujoco(example1(duration=5.0), controller=controller, progress=progress)
    assert traj.status == "interrupted"
    # The press came after the third 0.1 s interval; no more than the next one is simulated.
    assert 300 <= len(traj.times) - 1 <= 400
    assert np.all(np.isfinite(traj.joints))


def test_reference_stops_on_a_press_python_would_swallow(monkeypatch):
    real = reference._expm
    calls = []

    def expm_then_press(M):
        calls.append(1)
        if len(calls) == 2:  # G2's step map, needed at t = 0.1 s
            _press_inside_del()
        return real(M)

    monkeypatch.setattr(reference, "_expm", expm_then_press)
    tr = reference.simulate(replace(example1(), duration=5.0))
    assert tr.status == "interrupted"
    assert len(tr.times) == 101  # the first dwell interval, 100 steps, and no step of G2


def test_discrete_reference_stops_on_a_press_python_would_swallow(monkeypatch):
    real = reference.discrete_observer_feedback
    calls = []

    def feedback_then_press(*args):
        calls.append(1)
        if len(calls) == 10:
            _press_inside_del()
        return real(*args)

    monkeypatch.setattr(reference, "discrete_observer_feedback", feedback_then_press)
    tr = reference.simulate(example3())
    assert tr.status == "interrupted"
    assert len(tr.times) == 10  # steps 0..9 completed; the press stops it before step 10
