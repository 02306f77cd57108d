"""Offscreen frames of a tiny MJCF, the MP4 read back, and the 3D scene's kinematics."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from mjconsensus._util import gl as _gl
from mjconsensus.outputs import video  # first: selects a headless MUJOCO_GL before mujoco is imported

mujoco = pytest.importorskip("mujoco")
imageio = pytest.importorskip("imageio.v2")

PENDULUM = """
<mujoco>
  <visual><global offwidth="160" offheight="120"/></visual>
  <worldbody>
    <light pos="0 -1 3" dir="0 0.3 -1"/>
    <geom type="plane" size="2 2 0.1" rgba="0.4 0.4 0.4 1"/>
    <camera name="side" pos="0 -2.5 1" xyaxes="1 0 0 0 0 1"/>
    <body name="pole" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.6" size="0.04" rgba="0.2 0.4 0.9 1"/>
      <geom type="sphere" pos="0 0 -0.6" size="0.1" rgba="0.9 0.2 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(PENDULUM)


@pytest.fixture(scope="module")
def frames(model):
    qpos = np.linspace(-1.2, 1.2, 8)[:, None]
    try:
        return video.render_frames(model, qpos, width=160, height=120, camera="side")
    except RuntimeError as e:
        if "OpenGL context" in str(e):
            pytest.skip(str(e))
        raise


def test_headless_backend_selected():
    assert os.environ.get("MUJOCO_GL") in ("egl", "osmesa")


@pytest.mark.parametrize(
    ("egl", "osmesa", "chosen"), [(True, True, "egl"), (False, True, "osmesa"), (False, False, "egl")]
)
def test_backend_choice(egl, osmesa, chosen, monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delitem(sys.modules, "mujoco")  # as before mujoco's first import
    monkeypatch.setattr(_gl, "_loadable", lambda *names: egl if names[0].startswith("libEGL") else osmesa)
    assert _gl.ensure_headless_gl() == chosen == os.environ["MUJOCO_GL"]


def test_backend_choice_leaves_a_users_setting_and_an_imported_mujoco_alone(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    assert _gl.ensure_headless_gl() == "glfw"
    monkeypatch.delenv("MUJOCO_GL")
    assert "mujoco" in sys.modules and _gl.ensure_headless_gl() == ""  # too late to choose: unchanged
    assert "MUJOCO_GL" not in os.environ


_RENDER_WITH_OSMESA = f"""
import sys, numpy as np
from mjconsensus.outputs import video
import mujoco
model = mujoco.MjModel.from_xml_string({PENDULUM!r})
frames = video.render_frames(model, np.linspace(-1.2, 1.2, 8)[:, None], width=160, height=120, camera="side")
np.save(sys.argv[1], frames)
"""


@pytest.mark.skipif(
    not _gl._loadable("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")
    and not os.environ.get("MJCONSENSUS_REQUIRE_OSMESA"),  # set by .ci/run once it has installed libosmesa6
    reason="libOSMesa is not installed",
)
def test_osmesa_renders_the_same_scene(frames, tmp_path):
    """The software fallback, in a fresh process (MUJOCO_GL is read once, at mujoco's import)."""
    out = tmp_path / "osmesa.npy"
    env = dict(os.environ, MUJOCO_GL="osmesa")
    env.pop("PYOPENGL_PLATFORM", None)  # mujoco set it to match this process's MUJOCO_GL
    subprocess.run([sys.executable, "-c", _RENDER_WITH_OSMESA, str(out)], env=env, check=True, timeout=120)
    soft = np.load(out)
    assert soft.shape == frames.shape and soft.std() > 5
    # Two OpenGL implementations may rasterise the edges differently, nothing else.
    differ = np.abs(soft.astype(int) - frames.astype(int)).max(axis=-1) > 64
    assert differ.mean() < 0.05


def test_frames_show_the_motion(frames):
    assert frames.shape == (8, 120, 160, 3) and frames.dtype == np.uint8
    diffs = [np.abs(frames[k + 1].astype(int) - frames[k]).sum() for k in range(len(frames) - 1)]
    assert min(diffs) > 0, "consecutive frames are identical"
    assert frames.std() > 5, "frames are blank"


@pytest.mark.parametrize("codec", ["libx264", "libsvtav1"])
def test_mp4_reads_back(frames, tmp_path, codec):
    path = video.write_mp4(tmp_path / f"pendulum_{codec}.mp4", frames, fps=10, codec=codec)
    assert path.stat().st_size > 0
    back = imageio.mimread(path, format="FFMPEG", memtest=False)
    assert len(back) == len(frames)
    assert back[0].shape == frames[0].shape
    # Lossy, but each decoded frame is closest to its own original.
    err = np.array([[np.abs(b.astype(float) - f).mean() for f in frames] for b in back])
    np.testing.assert_array_equal(err.argmin(axis=1), np.arange(len(frames)))


def test_bad_frames_are_rejected(tmp_path):
    with pytest.raises(ValueError, match=r"frames must be \(F, H, W, 3\) uint8"):
        video.write_mp4(tmp_path / "x.mp4", np.zeros((2, 4, 4)), fps=10)
    with pytest.raises(ValueError, match="must be even"):
        video.write_mp4(tmp_path / "x.mp4", np.zeros((2, 5, 4, 3), np.uint8), fps=10)


def test_render_checks_shapes_and_camera(model):
    with pytest.raises(ValueError, match=r"qpos_seq must be \(F, nq\) = \(F, 1\)"):
        video.render_frames(model, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="camera 'nope' is not in the model"):
        video.render_frames(model, np.zeros((3, 1)), camera="nope")


def test_scene_from_qpos_is_hinge_rotation(model):
    theta = np.array([0.0, 0.5, -1.0, np.pi / 2])
    scene = video.scene_from_qpos(model, theta[:, None], times=np.arange(4) * 0.1)
    assert scene.body_names == ["pole"]
    assert [(g.body, g.kind) for g in scene.geoms] == [("world", "plane"), ("pole", "capsule"), ("pole", "sphere")]
    np.testing.assert_allclose(scene.xpos[:, 0], np.tile([0, 0, 1.0], (4, 1)), atol=1e-12)
    # A hinge about y by theta: q = (cos(theta/2), 0, sin(theta/2), 0).
    want = np.stack([np.cos(theta / 2), 0 * theta, np.sin(theta / 2), 0 * theta], axis=1)
    np.testing.assert_allclose(scene.xquat[:, 0], want, atol=1e-12)
    np.testing.assert_allclose(scene.geoms[1].size, [0.04, 0.3])
