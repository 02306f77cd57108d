"""The robot scenario sections of docs/robots.md: [sensing], [observer], [controller], [network], [plant],
per-arm [agent] lists and [initial] estimate: one-line errors, `show` and the round trip, dotted overrides."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mjconsensus as mc
from mjconsensus.scenarios.conditions import ARM_OBSERVER_NOTE, check_conditions
from mjconsensus.scenarios.fields import ScenarioError
from mjconsensus.scenarios.robot_effects import Sensing

OBSERVE = {"sensing.measure": "link_angle", "observer.roots": [-4.0, -5.0, -6.0, -7.0]}

REJECTIONS = {
    "measure": (
        {"sensing.measure": "angles"},
        r"sensing\.measure \(overridden\): expected one of 'joints', 'link_angle', found 'angles'",
    ),
    "noise": (
        {"sensing.noise_std": -1.0},
        r"sensing\.noise_std \(overridden\): expected a standard deviation >= 0 \[rad, rad/s\], found -1\.0",
    ),
    "noise type": (
        {"sensing.noise_std": "0.1"},
        r"sensing\.noise_std \(overridden\): expected a number, found string '0\.1'",
    ),
    "counts": (
        {"sensing.encoder_counts": 4096.0},
        r"sensing\.encoder_counts \(overridden\): expected an integer, found 4096\.0",
    ),
    "counts sign": (
        {"sensing.encoder_counts": -2},
        r"sensing\.encoder_counts \(overridden\): expected a whole number of counts per revolution >= 0",
    ),
    "seed": ({"network.seed": 1.5}, r"network\.seed \(overridden\): expected an integer, found 1\.5"),
    "unknown field": (
        {"network.jitter": 0.1},
        r"network\.jitter \(overridden\): unknown field \(expected one of: delay_s, loss, seed\)",
    ),
    "loss": ({"network.loss": 1.5}, r"network\.loss \(overridden\): expected a probability in \[0, 1\], found 1\.5"),
    "rate off the grid": (
        {"controller.rate_hz": 300.0},
        r"controller\.rate_hz \(overridden\): expected a sample period 1 / rate_hz that is a whole number of time steps of dt = 0\.001 s, found 300 Hz",
    ),
    "rate above 1/dt": (
        {"controller.rate_hz": 2000.0},
        r"controller\.rate_hz \(overridden\): expected a sample period .* found 2000 Hz \(period 0\.0005 s\)",
    ),
    "rate and dwell": (
        {"controller.rate_hz": 100 / 3},
        r"controller\.rate_hz \(overridden\): expected a sample period 1 / rate_hz that divides every dwell time, found period 0\.03 s and schedule\.dwell with 0\.1 s",
    ),
    "rate whose period overflows": (
        {"controller.rate_hz": 1e-300},
        r"controller\.rate_hz \(overridden\): expected a sample period of at most 2147483647 time steps of dt = 0\.001 s, found 1e-300 Hz",
    ),
    "period longer than the dwell": (
        {"controller.rate_hz": 1e-6},
        r"controller\.rate_hz \(overridden\): expected a sample period 1 / rate_hz that divides every dwell time, found period 1e\+06 s and schedule\.dwell with 0\.1 s",
    ),
    "delay shorter than a sample": (
        {"controller.rate_hz": 0.5, "schedule.dwell": 2.0, "controller.delay_s": 0.001},
        r"controller\.delay_s \(overridden\): expected a whole number of controller samples of 2 s, found 0\.001 s",
    ),
    "delay not samples": (
        {"controller.rate_hz": 100.0, "network.delay_s": 0.015},
        r"network\.delay_s \(overridden\): expected a whole number of controller samples of 0\.01 s, found 0\.015 s",
    ),
    "delay not steps": (
        {"controller.delay_s": 0.0015},
        r"controller\.delay_s \(overridden\): expected a whole number of time steps of dt = 0\.001 s, found 0\.0015 s",
    ),
    "negative delay": (
        {"network.delay_s": -0.001},
        r"network\.delay_s \(overridden\): expected a delay >= 0 \[s\], found -0\.001",
    ),
    "saturation": (
        {"plant.torque_saturation": 0.0},
        r"plant\.torque_saturation \(overridden\): expected a positive torque \[N m\], or inf for none, found 0\.0",
    ),
    "mismatch": (
        {"plant.mismatch": 1.0},
        r"plant\.mismatch \(overridden\): expected a relative spread in \[0, 1\), found 1\.0",
    ),
    "damping": (
        {"plant.damping": math.nan},
        r"plant\.damping \(overridden\): expected a damping >= 0 \[N m s/rad\], found nan",
    ),
    "observer missing": (
        {"sensing.measure": "link_angle"},
        r"observer: missing: sensing\.measure = \"link_angle\" needs an observer gain K3",
    ),
    "observer unneeded": (
        {"observer.K3": [-22.0, -179.0, -638.0, -840.0]},
        r"observer \(overridden\): expected no observer: the arms measure their joints",
    ),
    "observer both": (
        {**OBSERVE, "observer.K3": [1.0, 2.0, 3.0, 4.0]},
        r"observer \(overridden\): expected exactly one of 'K3' \(the gain\) or 'roots'.*found both",
    ),
    "observer C": (
        {**OBSERVE, "observer.C": [1.0, 0.0, 0.0, 0.0]},
        r"observer\.C \(overridden\): unknown field here: the arms measure their link angle",
    ),
    "observer roots count": (
        {"sensing.measure": "link_angle", "observer.roots": [-1.0]},
        r"observer\.roots \(overridden\): expected a list of 4 poles of A \+ K3 C",
    ),
    "observer unstable": (
        {"sensing.measure": "link_angle", "observer.roots": [-4.0, -5.0, -6.0, 1.0]},
        r"observer\.K3: expected A \+ K3 C to be Hurwitz .*found eigenvalues \(-6, -5, -4, 1\); pass --allow-unproven",
    ),
    "estimate without observer": (
        {"initial.estimate": [[0.0] * 4] * 5},
        r"initial\.estimate \(overridden\): unknown field here: 'estimate' .* needs an observer",
    ),
    "estimate shape": (
        {**OBSERVE, "initial.estimate": [[0.0] * 4] * 4},
        r"initial\.estimate \(overridden\): expected a 5x4 array \(the observers' initial estimates",
    ),
    "list length": (
        {"agent.mass": [1.5, 1.5]},
        r"agent\.mass \(overridden\): expected link mass M \[kg\]: a number, or a list of one per arm \(N = 5\), found a list of 2 items",
    ),
    "list entry": (
        {"agent.stiffness": [2.5, 2.5, -1.0, 2.5, 2.5]},
        r"agent\.stiffness\[2\] \(overridden\): expected joint stiffness k \[N m/rad\], > 0, found -1\.0",
    ),
    "list gravity": (
        {"agent.gravity": [9.8] * 5},
        r"agent\.gravity \(overridden\): expected one gravity g \[m/s\^2\] for all arms",
    ),
    "list point mass": (
        {"agent.mass": [1.5, 1.5, 1.6, 1.5, 1.5]},
        r"agent\.link_inertia: expected a link inertia about the joint axis of at least M L\^2 = 1\.024 kg m\^2 for arm 3",
    ),
    "reference engine": (
        {"engine": "reference", "controller.rate_hz": 100.0},
        r"controller\.rate_hz \(overridden\): the reference engine simulates the ideal arms only \(with observers at most\); controller\.rate_hz = 100 needs the mujoco engine",
    ),
    "section on chain": (
        None,
        r"sensing \(overridden\): unknown field here: 'sensing' applies to kind 'robot' only, this is kind 'lti'",
    ),
}


@pytest.mark.parametrize("case", sorted(REJECTIONS))
def test_one_line_errors_name_the_field(case):
    fields, pattern = REJECTIONS[case]
    spec = "example1"
    if fields is None:
        spec, fields = "example2", {"sensing.noise_std": 0.1}
    with pytest.raises(ScenarioError, match=pattern) as info:
        mc.load(spec, fields=fields)
    assert "\n" not in str(info.value) and str(info.value).startswith(f"{spec}: ")  # shipped files go by name


EVERYTHING = {
    **OBSERVE,
    "sensing.noise_std": 1e-4,
    "sensing.encoder_counts": 65536,
    "sensing.seed": 3,
    "controller.rate_hz": 500.0,
    "controller.delay_s": 0.002,
    "network.delay_s": 0.004,
    "network.loss": 0.01,
    "network.seed": 9,
    "plant.damping": 0.01,
    "plant.frictionloss": 0.02,
    "plant.armature": 0.003,
    "plant.torque_saturation": 300.0,
    "plant.mismatch": 0.05,
    "plant.seed": 4,
    "agent.stiffness": [2.5, 2.6, 2.4, 2.5, 2.7],
    "initial.estimate": [[0.1 * i, 0.0, 0.0, 0.0] for i in range(5)],
}


def test_every_field_reaches_the_scenario_and_round_trips_through_show():
    sc = mc.load("example1", fields=EVERYTHING)
    assert sc.sensing == Sensing(measure="link_angle", noise_std=1e-4, encoder_counts=65536, seed=3)
    assert (sc.controller.rate_hz, sc.controller.delay_s) == (500.0, 0.002)
    assert (sc.network.delay_s, sc.network.loss, sc.network.seed) == (0.004, 0.01, 9)
    assert sc.plant.torque_saturation == 300.0 and sc.plant.mismatch == 0.05 and sc.plant.seed == 4
    np.testing.assert_array_equal(sc.K3, [-22.0, -179.0, -638.0, -840.0])  # the poles (-4, -5, -6, -7), exactly
    assert [p.stiffness for p in sc.nominal_arms] == [2.5, 2.6, 2.4, 2.5, 2.7]
    assert sc.s0[3, 0] == pytest.approx(0.3)
    text = mc.dumps(sc)
    expected = (
        'measure = "link_angle"',
        "rate_hz = 500.0",
        "loss = 0.01",
        "torque_saturation = 300.0",
        "stiffness = [2.5, 2.6, 2.4, 2.5, 2.7]",
        "K3 = [-22.0, -179.0, -638.0, -840.0]",
        "estimate = [",
    )
    for line in expected:
        assert line in text
    again = mc.loads(text)
    assert mc.dumps(again) == text
    for name in ("sensing", "controller", "network", "plant"):
        assert getattr(again, name) == getattr(sc, name)
    assert again.simulated_arms == sc.simulated_arms  # the same seeded mismatch
    np.testing.assert_array_equal(again.s0, sc.s0)
    assert mc.dumps(mc.load("example1")).count("[") == mc.dumps(mc.example1()).count("[")  # ideal: no new sections


def test_beyond_the_paper_is_listed_but_never_refused():
    sc = mc.load("example1", fields=EVERYTHING)  # no allow_unproven needed
    failures = check_conditions(sc)
    assert all(f.advisory for f in failures) and len(failures) == 2
    assert sc.unproven[0] == ARM_OBSERVER_NOTE
    assert sc.unproven[1].startswith(
        "sensing.noise_std = 0.0001, sensing.encoder_counts = 65536, controller.rate_hz = 500"
    )
    assert "consensus is not proven" in sc.unproven[1]
    text = mc.dumps(sc)
    assert "# the conditions of Theorem 2 (on the arms' linearised chains) hold" in text
    assert "# BEYOND THE PAPER (runs, not proven): the torque is computed from the joints recovered" in text
    assert mc.run(mc.example1(duration=0.01)).scenario.unproven == ()  # the ideal arms: nothing to list
