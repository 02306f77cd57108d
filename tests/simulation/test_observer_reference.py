"""Output feedback on the arms, checked independently: MuJoCo against the reference ODE (issue 14).

The reference integrates the ideal arms' equations of motion and every observer as one ODE
(DOP853 at rtol = atol = 1e-12, restarted at every switch); MuJoCo integrates the arms and the
observers' activations with RK4. The tolerance is RK4's own error at the step used, estimated
by Richardson extrapolation from MuJoCo itself at h and 2h: for a fourth-order method
``x_h - x* ~ (x_2h - x_h) / 15``; we allow twice that. The reference's own error (about 1e-7 rad
at its tolerance, from a run at 1e-13) is far below it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mjconsensus as mc
from mjconsensus.scenarios.conditions import ARM_OBSERVER_NOTE
from mjconsensus.simulation import reference
from mjconsensus.simulation.mujoco_engine import simulate_mujoco
from mjconsensus.simulation.trajectory import time_to_agreement

# One xdist worker for the whole module: its module fixture (two long MuJoCo runs and the reference) is computed once.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("observer_reference")]

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "robots" / "output_feedback.toml"


def _richardson_bound(fine: np.ndarray, coarse: np.ndarray) -> float:
    """Twice RK4's estimated error of ``fine`` (step h) from ``coarse`` (step 2h) at the common samples."""
    return 2 * np.abs(fine[::2] - coarse).max() / 15


@pytest.fixture(scope="module")
def output_feedback():
    sc = mc.load(EXAMPLE)  # dt = 0.5 ms, 80 s
    ref = reference.simulate(sc)
    fine, _ = simulate_mujoco(sc)
    coarse, _ = simulate_mujoco(sc, dt=2 * sc.dt)
    return sc, ref, fine, coarse


def test_the_arms_agree_and_the_estimates_converge(output_feedback):
    sc, ref, fine, _ = output_feedback
    assert sc.observer and ARM_OBSERVER_NOTE in sc.unproven  # beyond the paper: listed, not refused
    for tr in (fine, ref):
        assert tr.status == "completed"
        assert np.ptp(tr.joints[-1, :, 0]) < 1e-6
        assert np.abs(tr.estimates[-1] - tr.states[-1]).max() < 1e-6
    s = mc.summary(mc.RunResult(sc, fine, "mujoco", sc.duration, sc.dt, len(fine.times) - 1, 0.0))
    assert s["final_estimate_error"] < 1e-6 and s["peak_torque"] > 1e4  # the whirl before the observer catches up


def test_mujoco_is_held_to_the_reference_over_the_whole_run(output_feedback):
    sc, ref, fine, coarse = output_feedback
    for name in ("joints", "estimates"):
        a, c, r = getattr(fine, name), getattr(coarse, name), getattr(ref, name)
        angles = [0, 2] if name == "joints" else [0, 1, 2, 3]
        bound = _richardson_bound(a[..., angles], c[..., angles])
        assert np.abs(a[..., angles] - r[..., angles]).max() <= bound, name
    # The consensus values themselves, to 1e-5 rad (about ten turns from the start).
    np.testing.assert_allclose(fine.joints[-1, :, [0, 2]], ref.joints[-1, :, [0, 2]], rtol=0, atol=1e-5)
    assert abs(fine.joints[-1, 0, 0]) > 6 * np.pi


def test_halving_dt_shrinks_the_difference_sixteen_fold(output_feedback):
    sc, ref, fine, coarse = output_feedback
    err_fine = np.abs(fine.joints - ref.joints).max(axis=(1, 2))
    err_coarse = np.abs(coarse.joints - ref.joints[::2]).max(axis=(1, 2))
    two_s = int(round(2.0 / sc.dt))  # a smooth stretch: the start
    assert 10 < err_coarse[two_s // 2] / err_fine[two_s] < 24
    assert 10 < err_coarse.max() / err_fine.max() < 24  # and over the whole run, whirl included


def test_a_slow_observer_tells_the_same_story_on_both_engines():
    """Poles (-2, -2.5, -3, -3.5): the arms whirl for good; both engines agree on the first seconds."""
    sc = mc.load(EXAMPLE, duration=10.0, dt=0.001, fields={"observer.roots": [-2.0, -2.5, -3.0, -3.5]})
    ref = reference.simulate(sc)
    fine, _ = simulate_mujoco(sc)
    coarse, _ = simulate_mujoco(sc, dt=0.002)
    first = int(round(5.0 / sc.dt))  # beyond ~12 s the two separate (the motion is chaotic)
    bound = _richardson_bound(fine.joints[: first + 1], coarse.joints[: first // 2 + 1])
    assert np.abs(fine.joints[: first + 1] - ref.joints[: first + 1]).max() <= bound
    for tr in (fine, ref):
        assert tr.status == "completed"
        assert time_to_agreement(tr.times, tr.joints[:, :, 0], 1e-3) is None
        assert np.ptp(tr.joints[-1000:, :, 0], axis=1).min() > 1.0  # still radians apart at the end
        assert np.abs(tr.torques).max() > 1e4
