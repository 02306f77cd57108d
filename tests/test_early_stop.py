"""Runs that stop early keep what they have: summary with status, readable recording."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from mjconsensus.cli import main
from mjconsensus.config import dumps, load_named
from rrd_reader import Recording

ROOT = Path(__file__).resolve().parent.parent


def _robot_file(tmp_path: Path, **agent_overrides) -> Path:
    text = dumps(load_named("example1"))
    for key, value in agent_overrides.items():
        text = text.replace("[agent]\n", f"[agent]\n{key} = {value}\n", 1)
    path = tmp_path / "arms.toml"
    path.write_text(text)
    return path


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


def test_ctrl_c_writes_summary_and_readable_recording(tmp_path):
    summary, rrd = tmp_path / "s.json", tmp_path / "r.rrd"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-m", "mjconsensus", "run", "example1", "--duration", "600",
         "--summary", str(summary), "--rrd", str(rrd), "--no-progress"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    time.sleep(4.0)  # imports, model compilation, and a second or more of simulation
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
    from mjconsensus import reference, scenarios

    real = reference.expm
    calls = []

    def expm_then_interrupt(M):
        calls.append(1)
        if len(calls) > 3:  # the fourth dwell interval's graph: G1 is back in the cache, so it is G4 of the ring
            raise KeyboardInterrupt
        return real(M)

    monkeypatch.setattr(reference, "expm", expm_then_interrupt)
    tr = reference.simulate(scenarios.example2(duration=10.0))
    assert tr.status == "interrupted"
    # G1, G2, G3 ran for 0.1 s each at dt = 10 ms before G4 needed its step map.
    assert len(tr.times) == 31 and tr.times[-1] == 0.3
    assert np.all(np.isfinite(tr.states)) and tr.estimates.shape == tr.states.shape


def test_both_engines_stop_at_the_torque_limit():
    """The limit is checked by the reference too: both stop where the torque first exceeds it."""
    from dataclasses import replace

    from mjconsensus import reference, scenarios
    from mjconsensus.mujoco_engine import simulate_mujoco

    sc = replace(scenarios.example1(duration=3.0), torque_limit=1000.0)
    ref = reference.simulate(sc)
    mj, _ = simulate_mujoco(sc)
    assert ref.status == mj.status == "diverged"
    assert 0 < len(ref.times) < 3001
    # MuJoCo also checks the torques of the intermediate RK4 stages, so it may stop one step earlier.
    assert abs(len(mj.times) - len(ref.times)) <= 1
    # The last sample kept is the one whose torque crossed the limit; none before it did.
    assert np.abs(ref.torques[:-1]).max() <= 1000.0 < np.abs(ref.torques[-1]).max()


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
    code = main(["run", "example1", "--duration", "1", "--summary", str(out / "s.json"), "--rrd", str(out / "r.rrd"),
                 "--plot", str(out / "p.png"), "--video", str(out / "v.mp4"), "--video-fps", "10", "--no-progress"])
    assert code == 130
    err = capsys.readouterr().err
    assert "video rendering interrupted: the video has the first 4 of 11 frames (up to t = 0.3 s)" in err
    assert "Traceback" not in err
    assert iio.imread(out / "v.mp4").shape[0] == 4
    s = json.loads((out / "s.json").read_text())
    assert s["status"] == "completed" and s["steps"] == 1000  # the simulation itself was not interrupted
    rec = Recording(out / "r.rrd")
    stamps, _ = rec.column("camera/front", "VideoFrameReference:timestamp")
    assert len(stamps) == 4
    assert len(rec.scalars("arms/arm_1/q_link")[0]) == 1001
    assert (out / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
