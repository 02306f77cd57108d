"""User controllers (mc.Controller): the paper's protocol and the linearising torque written by a
user reproduce the compiled controller; the Python twins of the built-in protocol in each of
its modes; a run stepped from outside; [controller] python = in run, sweep and the errors."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from ci_requirements import needs_native

import mjconsensus as mc
from mjconsensus.cli import main
from mjconsensus.scenarios.robot_effects import ControllerTiming, Network, Sensing
from mjconsensus.simulation.session import SampleSession

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "controllers"
# Rounding in another order (numpy's dot products against C's sums), carried by the closed loop
# over the run: measured 1e-13 rad; 1e-10 leaves three orders of room and still fails on any
# difference of formula, draw or timing (those move the angles by 1e-4 rad and more).
ROUNDING_RAD = 1e-10
ANGLES = [0, 2]  # q_link, q_rotor in Trajectory.joints


class HandLinearised(mc.Controller):
    """The paper's protocol at torque level, the feedback-linearising torque written out by hand
    (corrected eq. robotcontrol, SPEC.md): tau = (I J / k)(u - g s (dq^2 + g c + k/I) - (k/I)(q1 - q2)(k/I + k/J + g c))."""

    level = "torque"

    def start(self, run):
        self.K1, self.K2, a = run.K1, run.K2, run.arms
        self.I, self.J, self.k, self.mgl = a.link_inertia, a.rotor_inertia, a.stiffness, a.mgl

    def message(self, obs):
        return (obs.x @ self.K2)[:, None]

    def act(self, obs, inbox):
        xbar = obs.x @ self.K2
        w = obs.graph * inbox.valid
        u = obs.x @ self.K1 - np.sum(w * (xbar[:, None] - inbox.value[:, :, 0]), axis=1)
        I, J, k, mgl = self.I, self.J, self.k, self.mgl
        g, q1, dq1, q2 = mgl / I, obs.q_link, obs.dq_link, obs.q_rotor
        s, c = np.sin(q1), np.cos(q1)
        return (I * J / k) * (u - g * s * (dq1**2 + g * c + k / I) - (k / I) * (q1 - q2) * (k / I + k / J + g * c))


def _paper_protocol():
    import importlib.util

    spec = importlib.util.spec_from_file_location("paper_protocol", EXAMPLES / "paper_protocol.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.PaperProtocol()


NETWORKS = {"ideal": Network(), "delay-and-loss": Network(delay_s=0.003, loss=0.2, seed=4)}


def _at_1khz(network: Network, duration: float = 2.0):
    return replace(mc.example1(duration=duration), controller=ControllerTiming(rate_hz=1000.0), network=network)


@needs_native
@pytest.mark.parametrize("network", NETWORKS, ids=list(NETWORKS))
@pytest.mark.parametrize("make", [_paper_protocol, HandLinearised], ids=["protocol-level", "torque-level"])
def test_a_user_controller_reproduces_the_compiled_one_at_1khz(make, network):
    sc = _at_1khz(NETWORKS[network])
    built_in = mc.run(sc).trajectory
    user = mc.run(sc, controller=make()).trajectory
    assert built_in.mujoco.controller == "native" and user.mujoco.controller.startswith("python:")
    assert user.status == built_in.status == "completed" and len(user.times) == len(built_in.times) == 2001
    gap = np.abs(user.joints[:, :, ANGLES] - built_in.joints[:, :, ANGLES]).max()
    assert gap <= 1e-8, gap  # the bar; in fact rounding (ROUNDING_RAD)
    assert gap <= ROUNDING_RAD
    # the same draws: the same messages due and lost
    assert (user.mujoco.messages_sent, user.mujoco.messages_lost) == (
        built_in.mujoco.messages_sent,
        built_in.mujoco.messages_lost,
    )
    if network != "ideal":
        assert built_in.mujoco.messages_lost > 0


MODES = {
    "joints-ideal": {},
    "joints-network": {"network": Network(delay_s=0.002, loss=0.1, seed=2)},
    "observer-ideal": {"sensing": Sensing(measure="link_angle")},
    "observer-network": {"sensing": Sensing(measure="link_angle"), "network": Network(delay_s=0.002, loss=0.1, seed=2)},
}


@needs_native
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("rate_hz", [500.0, 0.0], ids=["sampled", "every-stage"])
@pytest.mark.slow
def test_the_python_twin_of_the_built_in_protocol_in_each_compiled_mode(mode, rate_hz):
    """mc.controllers.Consensus per sample (C stepping between) and at every stage (a Python callback)."""
    effects = dict(MODES[mode])
    if rate_hz:
        effects["sensing"] = replace(effects.get("sensing", Sensing()), noise_std=1e-3, seed=9)
    observer = effects.get("sensing", Sensing()).measure == "link_angle"
    base = (
        mc.load(ROOT / "examples/robots/output_feedback.toml", duration=1.0) if observer else mc.example1(duration=1.0)
    )
    sc = replace(base, controller=ControllerTiming(rate_hz=rate_hz), **effects)
    compiled = mc.run(sc, allow_unproven=True).trajectory
    twin = mc.run(sc, allow_unproven=True, controller=mc.controllers.Consensus()).trajectory
    assert twin.status == compiled.status == "completed"
    for name in ("joints", "estimates", "measured"):
        a, b = getattr(twin, name), getattr(compiled, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert np.abs(a - b).max() <= ROUNDING_RAD * max(1.0, np.abs(b).max()), name
    assert np.nanmax(np.abs(twin.torques - compiled.torques)) <= 1e-8 * np.nanmax(np.abs(compiled.torques))


@needs_native
def test_a_run_stepped_from_outside_is_the_run_of_the_same_controller():
    sc = replace(_at_1khz(NETWORKS["delay-and-loss"], 1.0), sensing=Sensing(noise_std=1e-3, seed=3))
    ref = mc.run(sc, controller=mc.controllers.Consensus()).trajectory
    sess = SampleSession(sc)
    ctrl = mc.controllers.Consensus()
    ctrl.start(sess.info)
    obs, n = sess.observation, 0
    while not sess.done:
        inbox = sess.transmit(ctrl.message(obs))
        sess.step(ctrl.act(obs, inbox))
        obs, n = sess.observation, n + 1
    tr = sess.trajectory()
    assert sess.status == "completed" and n == sess.n_samples == 1000
    np.testing.assert_array_equal(tr.joints, ref.joints)  # the same code in the same order
    assert tr.mujoco.messages_sent == ref.mujoco.messages_sent
    with pytest.raises(RuntimeError, match="has ended"):
        sess.step(np.zeros(5))
    sess.reset()
    with pytest.raises(ValueError, match=r"step\(action\): action returned shape \(3,\) at t = 0 s; expected \(5,\)"):
        sess.step(np.zeros(3))


@needs_native
def test_sessions_stepped_in_turn_with_runs_between_are_each_their_run_and_leave_other_models_alone():
    """Step leaves the compiled callback installed: two sessions in turn, an mc.run and raw MuJoCo
    steps of another world between their samples change none of them; close() removes it."""
    import mujoco

    from mjconsensus.simulation.arms_world import ArmsWorld

    sc = replace(_at_1khz(NETWORKS["delay-and-loss"], 0.3), sensing=Sensing(noise_std=1e-3, seed=3))
    ref = mc.run(sc, controller=mc.controllers.Consensus()).trajectory
    short = mc.example1(duration=0.01)
    other = ArmsWorld.for_scenario(short)  # raw physics, zero torque: with no callback, and under the kept one
    mujoco.mj_step(other.model, other.data, 5)
    alone = other.data.qpos.copy()
    mujoco.mj_resetData(other.model, other.data)
    sessions = [SampleSession(sc), SampleSession(sc)]
    ctrls = [mc.controllers.Consensus(), mc.controllers.Consensus()]
    for sess, ctrl in zip(sessions, ctrls):
        ctrl.start(sess.info)
    while not sessions[0].done:
        for sess, ctrl in zip(sessions, ctrls):
            obs = sess.observation
            sess.step(ctrl.act(obs, sess.transmit(ctrl.message(obs))))
        if sessions[0].sample == 100:
            assert mujoco.get_mjcb_control() is not None  # kept between samples
            mujoco.mj_step(other.model, other.data, 5)
            np.testing.assert_array_equal(other.data.qpos, alone)  # the idle callback did nothing to it
            mc.run(short)  # removes it, runs with its own, removes that
            assert mujoco.get_mjcb_control() is None
    for sess in sessions:
        assert sess.status == "completed"
        np.testing.assert_array_equal(sess.trajectory().joints, ref.joints)
    assert mujoco.get_mjcb_control() is not None
    sessions[0].close()
    assert mujoco.get_mjcb_control() is None
    with SampleSession(sc) as sess:
        sess.step(np.zeros(5))
        assert mujoco.get_mjcb_control() is not None
    assert mujoco.get_mjcb_control() is None


def _write(tmp_path: Path, code: str, *, cls: str = "Bad", rate_hz: float = 100.0, params: str = "") -> Path:
    (tmp_path / "bad.py").write_text(code)
    text = (ROOT / "mjconsensus/scenarios/files/example1.toml").read_text().replace("duration = 60.0", "duration = 0.5")
    text += f'\n[controller]\nrate_hz = {rate_hz}\npython = "bad.py:{cls}"\n' + (
        f"params = {params}\n" if params else ""
    )
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


BEFORE_THE_RUN = {
    "import-fails": (
        "x = 1 / 0\n",
        "Bad",
        "",
        "importing bad.py failed: ZeroDivisionError: division by zero (bad.py, line 1)",
    ),
    "no-class": ("class Good:\n    pass\n", "Bad", "", "bad.py has no class Bad (found nothing)"),
    "no-act": ("import mjconsensus as mc\nclass Bad(mc.Controller):\n    pass\n", "Bad", "", "has no act(obs, inbox)"),
    "bad-params": (
        "class Bad:\n    def __init__(self, gain=1.0):\n        pass\n    def act(self, obs, inbox):\n        return obs.x[:, 0]\n",
        "Bad",
        "{gian = 2.0}",
        "Bad(**params) raised TypeError",
    ),
    "slow-import": ("import time\ntime.sleep(30)\n", "Bad", "", "importing bad.py took longer than 0.5 s"),
}


@pytest.mark.parametrize("case", BEFORE_THE_RUN)
def test_a_controller_that_cannot_be_built_stops_the_command_before_the_run(case, tmp_path, capsys, monkeypatch):
    code, cls, params, needle = BEFORE_THE_RUN[case]
    monkeypatch.setenv("MJCONSENSUS_IMPORT_TIMEOUT", "0.5")
    path = _write(tmp_path, code, cls=cls, params=params)
    assert main(["run", str(path), "--summary", str(tmp_path / "s.json"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.python" in err[0] and needle in err[0], err
    assert not (tmp_path / "s.json").exists()


DURING_THE_RUN = {
    "wrong-shape": ("return np.zeros(3)", "controller Bad.act returned shape (3,) at t = 0.2 s; expected (5,)"),
    "nan": ("return np.full(5, np.nan)", "controller Bad.act returned a non-finite action at t = 0.2 s (arm 1: nan)"),
    "raises": ("raise RuntimeError('boom')", "the controller raised RuntimeError: boom"),
}


@needs_native
@pytest.mark.parametrize("case", DURING_THE_RUN)
@pytest.mark.parametrize("rate_hz", [100.0, 0.0], ids=["sampled", "every-stage"])
def test_a_controller_that_fails_mid_run_stops_it_with_the_summary_kept(case, rate_hz, tmp_path, capsys):
    body, needle = DURING_THE_RUN[case]
    code = (
        "import numpy as np\nimport mjconsensus as mc\n\nclass Bad(mc.Controller):\n"
        "    def act(self, obs, inbox):\n"
        f"        if obs.t < 0.2 - 1e-9:\n            return np.zeros(5)\n        {body}\n"
    )
    path = _write(tmp_path, code, rate_hz=rate_hz)
    assert main(["run", str(path), "--summary", str(tmp_path / "s.json"), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "diverged at t = 0.2" in err[0], err
    s = json.loads((tmp_path / "s.json").read_text())
    # per sample: the sample at t = 0.2 s fails before its step; at every stage: the last RK4 stage of
    # the step from t = 0.199 s is at t = 0.2 s, and that step is not kept
    assert s["status"] == "diverged" and s["steps"] == (200 if rate_hz else 199) and s["controller"] == "python:Bad"


@needs_native
@pytest.mark.slow
def test_the_event_triggered_example_sends_fewer_messages_and_the_summary_counts_them(tmp_path):
    sc = mc.load(EXAMPLES / "event_triggered.toml")  # 60 s at 100 Hz, one sample of network delay
    s = mc.summary(mc.run(sc))
    periodic = mc.summary(mc.run(replace(sc, controller=replace(sc.controller, python="", params={}))))
    assert s["controller"] == "python:EventTriggered" and periodic["controller"] == "native"
    # three edges on at each sample; with one sample of delay, those sent at samples 0..5998 are due in the run
    assert periodic["messages_sent"] == 3 * 5999
    assert 0 < s["messages_sent"] < periodic["messages_sent"] / 10
    # no exact agreement (a neighbour's state is known to within the threshold), but close: from 5.6 rad apart
    assert s["status"] == "completed" and s["time_to_agreement_s"] is None and s["spread_q_link"] < 0.1


@needs_native
def test_the_shipped_controller_examples_run_from_their_files(tmp_path, capsys):
    for name in ("paper_protocol", "event_triggered", "pd_torque"):
        out = tmp_path / f"{name}.json"
        assert (
            main(["run", str(EXAMPLES / f"{name}.toml"), "--duration", "0.3", "--summary", str(out), "--no-progress"])
            == 0
        )
        assert json.loads(out.read_text())["controller"].startswith("python:")
    capsys.readouterr()


def test_a_built_in_controller_choice_contradicting_the_file_is_refused():
    sc = mc.load(EXAMPLES / "paper_protocol.toml", duration=0.01)
    with pytest.raises(ValueError, match="names its own"):
        mc.run(sc, controller="native")


@needs_native
@pytest.mark.slow
@pytest.mark.xdist_group("sweep_cluster")  # the session's LocalCluster (tests/conftest.py)
def test_a_sweep_runs_the_scenario_s_own_controller_on_every_dask_worker(tmp_path, sweep_cluster):
    """Two worker processes of a real LocalCluster each import the controller's file by its path."""
    pytest.importorskip("distributed")
    from mjconsensus.outputs.summary import summary
    from mjconsensus.studies.sweep import case_scenario, load_sweep
    from mjconsensus.studies.sweep_run import read_results, run_sweep

    (tmp_path / "ctrl").mkdir()
    (tmp_path / "ctrl" / "event_triggered.py").write_text((EXAMPLES / "event_triggered.py").read_text())
    base = (EXAMPLES / "event_triggered.toml").read_text().replace('"event_triggered.py:', '"ctrl/event_triggered.py:')
    (tmp_path / "base.toml").write_text(base)
    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text(
        'base = "base.toml"\n[set]\nduration = 2.0\n[grid]\n"controller.params.threshold" = [0.02, 0.05, 0.2, 0.5]\n'
    )
    sweep = load_sweep(sweep_file)
    out = tmp_path / "r.parquet"
    outcome = run_sweep(sweep, out, scheduler=sweep_cluster.scheduler.address, progress=False)
    assert outcome.counts == {"completed": 4}
    rows = read_results(out).to_pylist()
    import tomllib

    doc = tomllib.loads(sweep.base_text)
    for case, row in zip(sweep.cases, rows):
        s = summary(mc.run(case_scenario(doc, sweep.base_label, case.fields, allow_unproven=False)))
        assert s["controller"] == "python:EventTriggered"
        assert row["spread_q_link"] == s["spread_q_link"] and row["peak_torque"] == s["peak_torque"]
    assert len({r["spread_q_link"] for r in rows}) == 4  # each threshold its own run
    assert len({r["worker"] for r in rows}) == 2


@needs_native
def test_compare_measures_a_user_controller_against_the_exact_reference(tmp_path):
    """The paper's protocol as a user controller at every stage: as close to the reference as the built-in one."""
    from mjconsensus.studies.compare import compare_engines

    sc = mc.example1(duration=0.5)
    user = replace(sc, controller=ControllerTiming(python=f"{EXAMPLES / 'paper_protocol.py'}:PaperProtocol"))
    built_in = compare_engines(sc, integrators=("RK4",), dts=(0.002, 0.001)).cases
    theirs = compare_engines(user, integrators=("RK4",), dts=(0.002, 0.001)).cases
    for a, b in zip(theirs, built_in):
        assert a.status == "completed" and 0 < a.max_diff < 1e-6  # RK4's error at these steps
        assert abs(a.max_diff - b.max_diff) <= ROUNDING_RAD


@needs_native
def test_the_torque_level_twin_with_observers_feeds_them_the_u_its_torque_realises():
    """At torque level the observers integrate the u the torque realises on the nominal model (C and Python alike)."""
    effects = {"sensing": Sensing(measure="link_angle"), "network": Network(delay_s=0.002, loss=0.1, seed=2)}
    sc = replace(mc.load(ROOT / "examples/robots/output_feedback.toml", duration=1.0), **effects)
    sc = replace(sc, controller=ControllerTiming(rate_hz=500.0))
    compiled = mc.run(sc, allow_unproven=True).trajectory
    twin = mc.run(sc, allow_unproven=True, controller=mc.controllers.ConsensusTorque()).trajectory
    for name in ("joints", "estimates"):
        a, b = getattr(twin, name), getattr(compiled, name)
        assert np.abs(a - b).max() <= ROUNDING_RAD * max(1.0, np.abs(b).max()), name
    np.testing.assert_allclose(twin.inputs[:-1], compiled.inputs[:-1], rtol=0, atol=1e-9)
