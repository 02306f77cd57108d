"""`mjconsensus run example1` as a user runs it: MuJoCo by default, with its outputs."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest
from rrd_reader import Recording

from mjconsensus.cli import main


@pytest.mark.slow
def test_run_example1_defaults_to_mujoco_with_all_outputs(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(
        [
            "run",
            "example1",
            "--duration",
            "0.5",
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
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "example1 on mujoco: completed" in printed and "MuJoCo warnings: none" in printed
    s = json.loads((out / "s.json").read_text())
    assert s["engine"] == "mujoco" and s["status"] == "completed" and s["steps"] == 500
    assert set(s["mujoco_warnings"]) >= {"BADQACC", "BADQVEL", "BADCTRL"}
    assert "time_to_agreement_s" in s and s["time_to_agreement_s"] is None  # 0.5 s is far too short
    assert np.shape(s["final_state"]) == (5, 4) and len(s["final_q_link"]) == len(s["final_q_rotor"]) == 5
    # 0.0, 0.1, ..., 0.5 s at 10 fps
    frames = iio.imread(out / "v.mp4")
    assert frames.shape[0] == 6 and frames.shape[-1] == 3
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1  # the arms moved
    rec = Recording(out / "r.rrd")
    assert {
        "world/arm_3/link",
        "world/arm_3/rotor",
        "camera/front",
        "topology/graph",
        "arms/arm_5/q_link",
    } <= rec.entities
    t, q = rec.scalars("arms/arm_5/q_link")
    assert len(t) == 501 and q[-1] == s["final_q_link"][4]
    assert (out / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_video_needs_the_mujoco_engine(tmp_path, capsys):
    code = main(["run", "example2", "--duration", "1", "--video", str(tmp_path / "v.mp4")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--video" in err
    assert not (tmp_path / "v.mp4").exists()
