"""Offscreen frames of a tiny MJCF, the MP4 read back, and the 3D scene's kinematics."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from ci_requirements import skip_without_gl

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
            skip_without_gl(e)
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
    monkeypatch.setenv("DISPLAY", ":0")
    assert "mujoco" in sys.modules and _gl.ensure_headless_gl() == ""  # too late to choose: unchanged
    assert "MUJOCO_GL" not in os.environ


def test_without_a_display_an_imported_mujoco_still_gets_a_headless_choice_for_dm_control(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert "mujoco" in sys.modules and _gl.ensure_headless_gl() in ("egl", "osmesa")  # GLFW would warn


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
@pytest.mark.slow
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


@pytest.mark.slow
def test_frames_show_the_motion(frames):
    assert frames.shape == (8, 120, 160, 3) and frames.dtype == np.uint8
    diffs = [np.abs(frames[k + 1].astype(int) - frames[k]).sum() for k in range(len(frames) - 1)]
    assert min(diffs) > 0, "consecutive frames are identical"
    assert frames.std() > 5, "frames are blank"


@pytest.mark.parametrize("codec", ["libx264", "libsvtav1"])
@pytest.mark.slow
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


def test_scene_poses_match_scene_from_qpos(model):
    theta = np.linspace(-1, 1, 5)[:, None]
    full = video.scene_from_qpos(model, theta)
    again = video.scene_poses(model, video.scene_from_qpos(model, theta[:1]), theta)
    np.testing.assert_array_equal(again.xpos, full.xpos)
    np.testing.assert_array_equal(again.xquat, full.xquat)
    assert [(g.body, g.kind) for g in again.geoms] == [(g.body, g.kind) for g in full.geoms]
    assert again.body_names == full.body_names and again.fixed == full.fixed == ()


CHAIN = """
<mujoco>
  <worldbody>
    <body name="cart" pos="0.1 -0.2 0.5" quat="0.9 0.1 -0.3 0.2">
      <joint name="rail" type="slide" axis="1 0.5 0"/>
      <geom type="box" size="0.1 0.1 0.05"/>
      <body name="upper" pos="0 0.1 0.2" euler="10 20 30">
        <joint name="shoulder" type="hinge" axis="0 1 0" pos="0.05 0 -0.1"/>
        <joint name="twist" type="hinge" axis="1 1 1" pos="0 0.02 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.03"/>
        <body name="lower" pos="0 0 -0.4">
          <joint name="elbow" type="hinge" axis="0 0 1"/>
          <joint name="extend" type="slide" axis="0 0 -1" pos="0 0.3 0"/>
          <geom type="sphere" size="0.05"/>
        </body>
      </body>
    </body>
    <body name="ball" pos="1 0 1">
      <joint type="ball"/>
      <geom type="sphere" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""


def _poses_by_mj_kinematics(model, qpos_seq):
    data = mujoco.MjData(model)
    xpos, xquat = [], []
    for qpos in qpos_seq:
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        xpos.append(data.xpos[1:].copy())
        xquat.append(data.xquat[1:].copy())
    return np.array(xpos), np.array(xquat)


@pytest.mark.parametrize("which", ["example1 arms", "hinge and slide chain", "with a ball joint"])
def test_poses_equal_mj_kinematics(which, monkeypatch):
    """The poses of every body, vectorised over the samples for hinge and slide joints (sample by
    sample otherwise), equal MuJoCo's forward kinematics to rounding: the same steps in the same
    order. The samples are posed in blocks of 37 here (the last one shorter)."""
    rng = np.random.default_rng(3)
    if which == "example1 arms":
        from mjconsensus.scenarios.examples import example1
        from mjconsensus.simulation.arms_world import ArmsWorld

        sc = example1(duration=0.1)
        model = ArmsWorld.create(sc.params, sc.n_agents, dt=sc.dt).model
    else:
        xml = (
            CHAIN
            if which == "with a ball joint"
            else CHAIN[: CHAIN.index('    <body name="ball"')] + "  </worldbody>\n</mujoco>"
        )
        model = mujoco.MjModel.from_xml_string(xml)
    qpos = rng.normal(scale=2.0, size=(200, model.nq))
    qpos[:3] = model.qpos0  # joints at their reference: MuJoCo's unit quaternion shortcut
    if which == "with a ball joint":
        qpos[:, -4:] /= np.linalg.norm(qpos[:, -4:], axis=1, keepdims=True)
    monkeypatch.setattr(video, "_POSE_BLOCK", 37 * model.nbody)
    want_pos, want_quat = _poses_by_mj_kinematics(model, qpos)
    assert video._poses_at_once(model) == (which != "with a ball joint")
    got_pos, got_quat = video._body_poses(model, list(range(1, model.nbody)), qpos)
    scale = max(1.0, float(np.abs(want_pos).max()))
    np.testing.assert_allclose(got_pos, want_pos, rtol=0, atol=1e-14 * scale * model.nbody)
    np.testing.assert_allclose(got_quat, want_quat, rtol=0, atol=1e-14 * model.nbody)


@pytest.fixture(scope="module")
def arms_run():
    from mjconsensus.scenarios.examples import example1
    from mjconsensus.simulation.runner import run

    return run(example1(duration=0.3))


def _near(img: np.ndarray, rgb, tol: float = 40.0) -> int:
    return int((np.linalg.norm(img.astype(float) - np.array(rgb, float), axis=-1) < tol).sum())


@pytest.mark.slow
def test_video_draws_the_active_graph_and_the_overlay(arms_run):
    """The arrows of G1 (senders arm 1 and arm 3) are drawn into the scene in their senders'
    colours; the overlay is text on a dark box in the bottom-left corner, and only there."""
    from mjconsensus.outputs.scene3d import AGENT_COLORS
    from mjconsensus.outputs.writers import render_video

    try:
        with_all = render_video(arms_run, fps=10, size=(320, 180), progress=False)
    except RuntimeError as e:
        if "OpenGL context" in str(e):
            skip_without_gl(e)
        raise
    bare = render_video(arms_run, fps=10, size=(320, 180), overlay=False, progress=False)
    tr = arms_run.trajectory
    world = tr.mujoco.world
    plain = video.render_frames(world.model, tr.mujoco.qpos[[0]], width=320, height=180, camera="front")
    first, no_text = with_all.images[0], bare.images[0]
    top = slice(0, 70)  # above the arms, where the graph is drawn
    for sender in (0, 2):  # G1: 2<-1, 4<-1, 5<-3
        colour = AGENT_COLORS[sender]
        assert _near(no_text[top], colour) > 20 * max(1, _near(plain[0][top], colour)), sender
    assert (
        _near(no_text[top], AGENT_COLORS[3]) <= _near(plain[0][top], AGENT_COLORS[3]) + 5
    )  # arm 4 sends nothing in G1
    differ = np.abs(first.astype(int) - no_text.astype(int)).max(axis=-1) > 0
    rows, cols = np.nonzero(differ)
    assert differ.sum() > 500 and rows.min() > 180 // 2 and cols.max() < 0.6 * 320  # bottom-left only
    assert _near(first[rows.min() :, : cols.max()], (255, 255, 255), tol=30) > 50  # white text
    np.testing.assert_array_equal(with_all.times, bare.times)


def test_render_checks_per_frame_lengths(model):
    with pytest.raises(ValueError, match=r"overlay must have one entry per frame \(3\), got 1"):
        video.render_frames(model, np.zeros((3, 1)), overlay=[["x"]])
