"""Run summaries' building blocks: spread, time to agreement, and where a run blew up."""

from __future__ import annotations

import numpy as np

from mjconsensus.simulation.trajectory import Trajectory, spread, time_to_agreement


def test_spread_is_largest_componentwise_range():
    v = np.array([[0.0, 10.0], [1.0, 7.0], [-2.0, 8.0]])
    assert spread(v) == 3.0  # component 0: 1 - (-2) = 3; component 1: 10 - 7 = 3
    v[1, 1] = 0.0
    assert spread(v) == 10.0
    assert spread(np.ones((4, 3))) == 0.0
    assert spread(np.array([1.0, 4.0, 2.0])) == 3.0


def test_time_to_agreement_is_the_last_entry_into_the_band():
    t = np.arange(6.0)
    values = np.array([[0, 5], [0, 0.5], [0, 2], [0, 0.5], [0, 0.1], [0, 0.0]])
    assert time_to_agreement(t, values, tol=1.0) == 3.0  # leaves the band at t = 2
    assert time_to_agreement(t, values, tol=10.0) == 0.0
    assert time_to_agreement(t, values, tol=0.0) is None  # never strictly below 0
    values[-1, 1] = 3.0
    assert time_to_agreement(t, values, tol=1.0) is None  # not in the band at the end


def test_truncated_keeps_the_first_samples():
    T, N, m = 5, 2, 3
    tr = Trajectory(
        np.arange(T) * 0.1, np.zeros((T, N, m)), np.zeros((T, N)), np.zeros(T, dtype=int), estimates=np.ones((T, N, m))
    )
    cut = tr.truncated(3, status="diverged", message="blew up")
    assert cut.times.shape == (3,) and cut.states.shape == (3, N, m) and cut.estimates.shape == (3, N, m)
    assert cut.joints is None and cut.status == "diverged" and cut.message == "blew up"
    assert tr.status == "completed" and tr.n_agents == N


def test_a_non_finite_spread_is_not_agreement():
    t = np.arange(4.0)
    values = np.array([[0.0, 5.0], [0.0, 0.0], [np.nan, 0.0], [np.nan, np.nan]])
    assert time_to_agreement(t, values, tol=1.0) is None
    assert time_to_agreement(t, values[:2], tol=1.0) == 1.0


def test_a_blow_up_is_cut_at_its_first_sample_whichever_array_and_value():
    """``cut_at_blow_up``: the first sample with a value that is NaN, infinite or beyond the bound,
    in any of the states, estimates, joints, inputs or torques (a bad input keeps its sample)."""
    from mjconsensus.simulation.reference import MAX_VALUE, cut_at_blow_up

    T, N, m = 12, 3, 4

    def run() -> Trajectory:
        return Trajectory(
            np.arange(T) * 0.1, np.ones((T, N, m)), np.ones((T, N)), np.zeros(T, dtype=int),
            estimates=np.ones((T, N, m)), joints=np.ones((T, N, 4)), torques=np.ones((T, N)),
        )  # fmt: skip

    assert cut_at_blow_up(run()).status == "completed"
    for name, sample, value, kept, said in [
        ("states", 7, np.nan, 7, "the state became non-finite"),
        ("estimates", 5, -np.inf, 5, "the state became non-finite"),
        ("joints", 9, 2 * MAX_VALUE, 9, "the state exceeded 1e+10"),
        ("joints", 4, MAX_VALUE, None, ""),  # at the bound: not beyond it
        ("inputs", 3, np.inf, 4, "the torque became non-finite"),
        ("torques", 6, -2 * MAX_VALUE, 7, "the torque exceeded 1e+10"),
    ]:
        tr = run()
        getattr(tr, name)[sample, 1] = value
        cut = cut_at_blow_up(tr)
        if kept is None:
            assert cut.status == "completed", name
            continue
        assert cut.status == "diverged" and len(cut.times) == kept, (name, len(cut.times))
        assert said in cut.message and f"t = {sample * 0.1:.6g} s" in cut.message, cut.message
    # no bound but finiteness (the discrete engines'): a huge value stays, an infinity does not
    tr = run()
    tr.states[3, 0] = 1e300
    assert cut_at_blow_up(tr, np.inf).status == "completed"
    tr.states[8, 2] = np.inf
    cut = cut_at_blow_up(tr, np.inf)
    assert cut.status == "diverged" and len(cut.times) == 8 and "became non-finite" in cut.message
