"""Runs that stop early keep what they have: summary with status, readable recording."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ci_requirements import require_native
from process_limits import wait_until_cpu
from rrd_reader import Recording
from scenario_texts import CHAIN

from mjconsensus.cli import main
from mjconsensus.scenarios.loader import dumps, load_named

ROOT = Path(__file__).resolve().parents[2]


def _robot_file(tmp_path: Path, **agent_overrides) -> Path:
    text = dumps(load_named("example1"))
    for key, value in agent_overrides.items():
        text = text.replace("[agent]\n", f"[agent]\n{key} = {value}\n", 1)
    path = tmp_path / "arms.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_diverged_run_writes_summary_and_recording(tmp_path, capsys):
    # A torque limit far below what the protocol asks for stops the run at once.
    scenario = _robot_file(tmp_path, torque_limit=5.0)
    summary, rrd = tmp_path / "s.json", tmp_path / "r.rrd"
    code = main(["run", str(scenario), "--duration", "2", "--summary", str(summary), "--rrd", str(rrd)])
    assert code == 1
    err = capsys.readouterr().err
    assert "exceeded the limit of 5 N m" in err and "Traceback" not in err
    s = json.loads(summary.read_text())
    assert s["status"] == "diverged"
    assert 0 <= s["time_reached"] < 2.0
    assert "exceeded the limit" in s["message"]
    rec = Recording(rrd)
    t, q = rec.scalars("arms/arm_1/q_link")
    assert len(t) == s["steps"] + 1
    assert q[-1] == s["final_q_link"][0]


def test_unstable_integration_is_reported_not_reset(tmp_path, capsys):
    """Explicit Euler with a 0.1 s step blows up; MuJoCo's auto-reset must not hide it."""
    summary = tmp_path / "s.json"
    path = tmp_path / "euler.toml"
    path.write_text(dumps(load_named("example1")).replace('integrator = "RK4"', 'integrator = "Euler"'))
    code = main(["run", str(path), "--dt", "0.1", "--duration", "30", "--summary", str(summary)])
    assert code == 1
    s = json.loads(summary.read_text())
    assert s["status"] == "diverged"
    assert s["time_reached"] < 30
    assert np.all(np.isfinite(s["final_state"]))  # the last good sample, not the blown-up one
    assert "MuJoCo warned" in s["message"] or "non-finite" in s["message"]


@pytest.mark.slow
def test_ctrl_c_writes_summary_and_readable_recording(tmp_path):
    summary, rrd = tmp_path / "s.json", tmp_path / "r.rrd"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mjconsensus",
            "run",
            "example1",
            "--duration",
            "600",
            "--summary",
            str(summary),
            "--rrd",
            str(rrd),
            "--no-progress",
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_until_cpu(proc, 2.0)  # start-up with a recording takes about 1.1 s of CPU here, the 600 s run about 20 s
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    s = json.loads(summary.read_text())
    assert s["status"] == "interrupted"
    assert 0 < s["time_reached"] < 600
    rec = Recording(rrd)
    t, q = rec.scalars("arms/arm_2/q_link")
    assert len(t) == s["steps"] + 1
    assert q[-1] == s["final_q_link"][1]


def test_reference_stops_on_ctrl_c_with_what_it_has(monkeypatch):
    """The reference engine keeps its samples too (Ctrl-C arrives as KeyboardInterrupt)."""
    from mjconsensus.scenarios import examples as scenarios
    from mjconsensus.simulation import reference

    real = reference._expm
    calls = []

    def expm_then_interrupt(M):
        calls.append(1)
        if len(calls) > 3:  # the fourth dwell interval's graph: G1 is back in the cache, so it is G4 of the ring
            raise KeyboardInterrupt
        return real(M)

    monkeypatch.setattr(reference, "_expm", expm_then_interrupt)
    tr = reference.simulate(scenarios.example2(duration=10.0))
    assert tr.status == "interrupted"
    # G1, G2, G3 ran for 0.1 s each at dt = 10 ms before G4 needed its step map.
    assert len(tr.times) == 31 and tr.times[-1] == 0.3
    assert np.all(np.isfinite(tr.states)) and tr.estimates.shape == tr.states.shape


def test_both_engines_stop_at_the_torque_limit():
    """The limit is checked by the reference too: both stop where the torque first exceeds it."""
    from dataclasses import replace

    from mjconsensus.scenarios import examples as scenarios
    from mjconsensus.simulation import reference
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    sc = replace(scenarios.example1(duration=3.0), torque_limit=1000.0)
    ref = reference.simulate(sc)
    mj, _ = simulate_mujoco(sc)
    assert ref.status == mj.status == "diverged"
    assert 0 < len(ref.times) < 3001
    # MuJoCo also checks the torques of the intermediate RK4 stages, so it may stop one step earlier.
    assert abs(len(mj.times) - len(ref.times)) <= 1
    # The last sample kept is the one whose torque crossed the limit; none before it did.
    assert np.abs(ref.torques[:-1]).max() <= 1000.0 < np.abs(ref.torques[-1]).max()


@pytest.mark.parametrize("controller", ["python", "native"])
@pytest.mark.slow
def test_a_torque_limit_stop_reports_the_torque_applied_and_the_one_asked_for(controller):
    """peak_torque: applied in the steps kept (the stopping step is not one); peak_torque_requested: asked for."""
    import mjconsensus as mc

    if controller == "native":
        require_native()
    sc = mc.load("example1", duration=1.0, fields={"agent.torque_limit": 1000.0})
    s = mc.summary(mc.run(sc, controller=controller))
    assert s["status"] == "diverged"
    asked = float(re.search(r"a torque of (\S+) N m exceeded", s["message"]).group(1))
    assert s["peak_torque"] <= 1000.0 < s["peak_torque_requested"]
    assert s["peak_torque_requested"] == pytest.approx(asked, rel=1e-3)  # the message prints 4 digits


@pytest.mark.slow
def test_ctrl_c_while_rendering_keeps_the_frames_so_far_and_the_other_outputs(tmp_path, capsys, monkeypatch):
    import imageio.v3 as iio
    import mujoco

    real = mujoco.Renderer.render
    calls = []

    def render_then_press(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 4:
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(mujoco.Renderer, "render", render_then_press)
    out = tmp_path / "out"
    code = main(
        [
            "run",
            "example1",
            "--duration",
            "1",
            "--summary",
            str(out / "s.json"),
            "--rrd",
            str(out / "r.rrd"),
            "--plot",
            str(out / "p.png"),
            "--video",
            str(out / "v.mp4"),
            "--video-fps",
            "10",
            "--no-progress",
        ]
    )
    assert code == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mjconsensus: stopped by SIGINT after the run; kept the summary")
    assert "the video has the first 4 of 11 frames (up to t = 0.3 s)" in err
    assert "Traceback" not in err
    assert iio.imread(out / "v.mp4").shape[0] == 4
    s = json.loads((out / "s.json").read_text())
    assert s["status"] == "completed" and s["steps"] == 1000  # the simulation itself was not interrupted
    rec = Recording(out / "r.rrd")
    stamps, _ = rec.column("camera/front", "VideoFrameReference:timestamp")
    assert len(stamps) == 4
    assert len(rec.scalars("arms/arm_1/q_link")[0]) == 1001
    assert (out / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


_CHAIN_WITH_A_HUGE_WEIGHT = CHAIN.replace("edges = [[2, 1]]", "edges = [[2, 1, 1e200]]")
assert "1e200" in _CHAIN_WITH_A_HUGE_WEIGHT


def _strict_json(path: Path):
    def refuse(token):
        raise AssertionError(f"{token} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_reference_blow_up_is_a_divergence_not_a_result(tmp_path, capsys):
    """Theorem 1 holds for this file (any positive weights); 1e200 overflows the arithmetic."""
    path = tmp_path / "huge.toml"
    path.write_text(_CHAIN_WITH_A_HUGE_WEIGHT)
    code = main(["run", str(path), "--summary", str(tmp_path / "s.json")])
    assert code == 1
    err = capsys.readouterr().err
    assert "diverged at t = 0.01 s: the state became non-finite" in err
    assert "Warning" not in err and "Traceback" not in err  # no numpy overflow warnings either
    s = _strict_json(tmp_path / "s.json")
    assert s["status"] == "diverged" and s["steps"] == 0
    assert np.all(np.isfinite(s["final_state"]))


@pytest.mark.slow
def test_both_engines_call_an_unstable_gain_a_divergence(tmp_path):
    """a = (1, -3, 3) is not Hurwitz: MuJoCo stops on BADCTRL; the reference at the same bound, 1e10."""
    from dataclasses import replace

    from mjconsensus.scenarios import examples as scenarios
    from mjconsensus.simulation import reference
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco
    from mjconsensus.theory.gains import ChainGains

    sc = scenarios.example1(duration=30.0)
    sc = replace(sc, gains=ChainGains([1.0, -3.0, 3.0]))
    ref = reference.simulate(sc)
    mj, warnings = simulate_mujoco(sc)
    assert ref.status == mj.status == "diverged"
    assert "the torque exceeded 1e+10" in ref.message and "BADCTRL" in mj.message and warnings["BADCTRL"]
    # MuJoCo's 0-based actuator index is named as the arm, 1..N (actuator k drives arm k + 1 here)
    import re

    m = re.search(r"CTRL at the motor of arm (\d+) \(MuJoCo's ACTUATOR (\d+)\)", mj.message)
    assert m is not None, mj.message
    assert int(m.group(1)) == int(m.group(2)) + 1
    # Kept: the samples up to the one whose torque is the first beyond the bound (its state is fine).
    assert np.abs(ref.torques[:-1]).max() <= reference.MAX_VALUE < np.abs(ref.torques[-1]).max()
    # Where they stop differs (13.5 vs 15.9 s here): RK4 at 1 ms no longer follows a torque of 1e9 N m.
    assert 10 < ref.times[-1] < 30 and 10 < mj.times[-1] < 30


def test_discrete_blow_up_is_cut_at_the_first_bad_step():
    from dataclasses import replace

    from mjconsensus.scenarios import examples as scenarios
    from mjconsensus.simulation import reference
    from mjconsensus.theory.gains import DiscreteGains

    sc = replace(scenarios.example3(), gains=DiscreteGains([2.0, 0.75, 1.5]))  # not Schur
    tr = reference.simulate(sc, duration=3000)
    assert tr.status == "diverged" and tr.message.startswith("diverged at step ")
    assert tr.message.endswith("became non-finite")  # a linear agent has no bound of MuJoCo's
    assert 1 < len(tr.times) < 3001
    assert np.all(np.isfinite(tr.states)) and np.all(np.isfinite(tr.estimates))
    # Just before the cut, the run is fine; one step more and it is not.
    assert reference.simulate(sc, duration=len(tr.times) - 2).status == "completed"
    assert reference.simulate(sc, duration=len(tr.times)).status == "diverged"


def test_a_linear_agent_has_no_bound_but_finiteness(tmp_path):
    """The same linear run scaled by 1e11 is the same run: it completes (robot arms stop at 1e10)."""
    path = tmp_path / "big.toml"
    path.write_text(
        CHAIN.replace(
            "x = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.5, 0.0]]",
            "x = [[1e11, 0.0, 0.0], [2e11, 0.0, 0.0], [-1e11, 5e10, 0.0]]",
        )
    )
    assert main(["run", str(path), "--summary", str(tmp_path / "s.json")]) == 0
    assert _strict_json(tmp_path / "s.json")["status"] == "completed"


def test_summary_has_no_nan_tokens():
    from mjconsensus.outputs.summary import json_safe

    assert json_safe({"a": [1.0, float("nan")], "b": (float("inf"), 2), "c": "x"}) == {
        "a": [1.0, None],
        "b": [None, 2],
        "c": "x",
    }


def test_an_infinite_spread_is_printed_and_written_as_null(tmp_path, capsys):
    path = tmp_path / "edge.toml"
    path.write_text(
        CHAIN.replace(
            "x = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.5, 0.0]]",
            "x = [[1e308, 0.0, 0.0], [2.0, 0.0, 0.0], [-1e308, 0.5, 0.0]]",
        )
    )
    code = main(["run", str(path), "--summary", str(tmp_path / "s.json")])
    out, err = capsys.readouterr()
    assert code == 1 and "Traceback" not in err
    assert "inf" in out  # 1e308 - (-1e308) overflows
    s = _strict_json(tmp_path / "s.json")
    assert s["spread"] is None and s["status"] == "diverged"
