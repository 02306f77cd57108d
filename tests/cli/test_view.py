"""``mjconsensus view``: MuJoCo's viewer on a real X server (Xvfb), ending by itself and cleanly."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from xvfb import screenshot, xvfb_display

ROOT = Path(__file__).resolve().parents[2]


def _view(args: list[str], env: dict, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    return subprocess.Popen(
        [sys.executable, "-m", "mjconsensus", "view", *args],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def test_without_a_display_it_says_so_in_one_line_before_building_anything(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run(
        [sys.executable, "-m", "mjconsensus", "view", "example1"],
        env={**env, "PYTHONPATH": str(ROOT)},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        "mjconsensus: error: view needs a window: no display: DISPLAY (or WAYLAND_DISPLAY) is not set"
    ]
    # a display that is set but not there is refused the same way (GLFW cannot connect)
    done = subprocess.run(
        [sys.executable, "-m", "mjconsensus", "view", "example1"],
        env={**env, "PYTHONPATH": str(ROOT), "DISPLAY": ":4093"},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert len(done.stderr.splitlines()) == 1
    assert done.stderr.startswith(
        "mjconsensus: error: view needs a window: no display: GLFW could not connect to ':4093'"
    )


@pytest.mark.slow
def test_the_viewer_shows_the_arms_and_exits_0_at_the_duration(tmp_path):
    with xvfb_display() as display:
        blank = screenshot(display, tmp_path / "before.xwd")
        assert blank.std() == 0  # an empty X screen is one colour
        proc = _view(["example1", "--duration", "3"], {"DISPLAY": display})
        try:
            assert proc.stdout is not None
            opened = proc.stdout.readline()  # the world is built and the window open
            assert opened == "example1: viewer open (Space pauses, Right arrow steps, closing the window stops)\n"
            time.sleep(1.5)  # the arms moving for a while
            assert proc.poll() is None, proc.communicate()
            shot = screenshot(display, tmp_path / "view.xwd")
            out, err = proc.communicate(timeout=120)
        finally:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert out.strip() == "example1: viewer completed at t = 3 s"
    # Not a blank screen: the viewer's window holds many colours (floor grid, arms, overlay text).
    window = shot[np.any(shot != shot[-1, -1], axis=-1)]
    assert len(window) > 100_000, "the viewer's window is not on the screen"
    colours = np.unique(window.reshape(-1, 3) // 16, axis=0)
    assert len(colours) > 20, f"a nearly uniform window ({len(colours)} colours): nothing drawn"
