"""The OpenGL back end before a run: a video that cannot be rendered is refused before the
simulation, and a process without a display hears nothing of GLFW when it does not render."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap


def _headless(**env: str) -> dict[str, str]:
    """This process's environment without a display, without MUJOCO_GL, plus ``env``."""
    out = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}
    return {**out, **env}


def test_a_video_glfw_cannot_render_is_refused_before_the_simulation(tmp_path):
    summary, video = tmp_path / "s.json", tmp_path / "v.mp4"
    argv = ["run", "example1", "--duration", "1", "--no-progress", "--summary", str(summary), "--video", str(video)]
    p = subprocess.run(
        [sys.executable, "-m", "mjconsensus", *argv],
        env=_headless(MUJOCO_GL="glfw"),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 2, p.stderr
    assert p.stdout == ""  # no run: its summary would be printed here
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.startswith(f"mjconsensus: error: --video ({video}): MuJoCo cannot render")
    assert "MUJOCO_GL='glfw' (X11: The DISPLAY environment variable is missing)" in p.stderr
    assert list(tmp_path.iterdir()) == []


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], env=_headless(), capture_output=True, text=True, timeout=300
    )


def test_importing_mujoco_first_and_running_on_mujoco_prints_nothing_without_a_display():
    p = _python(
        """
        import mujoco
        import mjconsensus as mc

        res = mc.run(mc.load("example1", duration=0.05), engine="mujoco")
        assert res.trajectory.status == "completed"
        print("ran")
        """
    )
    assert (p.returncode, p.stdout, p.stderr) == (0, "ran\n", "")


def test_the_rendering_check_names_the_backend_mujoco_chose_when_imported_first():
    p = _python(
        """
        import mujoco
        import mjconsensus
        from mjconsensus.outputs.video import check_offscreen_rendering

        try:
            check_offscreen_rendering("--video v.mp4")
        except ValueError as e:
            print(e)
        """
    )
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert p.stdout.startswith("--video v.mp4: MuJoCo cannot render offscreen with glfw (mujoco was imported before")
