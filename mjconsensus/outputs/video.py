"""Pictures of MuJoCo states: offscreen frames, MP4 files, and the 3D scene for the recording.

Rendering is headless. MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when
``mujoco`` is first imported, so :func:`ensure_headless_gl` must run before that import
(this module calls it on import and imports mujoco only inside its functions). It chooses
``egl`` (GPU or Mesa's EGL, the usual headless backend) if libEGL is present, else
``osmesa`` (software; needs libOSMesa), and never overrides a value the user has set.
If EGL is present but fails at run time, start Python with ``MUJOCO_GL=osmesa``.
"""

from __future__ import annotations

import os
import re
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mjconsensus._util.files import atomic_output
from mjconsensus._util.gl import ensure_headless_gl  # re-exported; the package __init__ has run it already
from mjconsensus.outputs.scene3d import AGENT_COLORS, GEOM_KINDS, WORLD, ArmLabels, Geom, GraphArrows, Scene3D

if TYPE_CHECKING:  # mujoco is imported inside the functions, after the GL backend is chosen
    import mujoco

    from mjconsensus.simulation.arms_world import ArmsWorld

__all__ = [
    "ensure_headless_gl",
    "check_offscreen_rendering",
    "render_frames",
    "write_mp4",
    "encode_mp4",
    "scene_from_qpos",
    "scene_poses",
    "graph_anchors",
]


_RENDERING_CHECKED: set[str] = set()  # backends that made a context in this process


def check_offscreen_rendering(what: str) -> None:
    """Refuse (``ValueError``, one line naming ``what``, if given) before a run if MuJoCo cannot render
    offscreen in this process: a context and a renderer are made once, 16 x 16 pixels, and
    closed (``MUJOCO_GL=glfw`` without a display fails here, not after the simulation)."""
    import warnings

    import mujoco

    backend = _gl_backend()
    if backend in _RENDERING_CHECKED:
        return
    problem = None
    with warnings.catch_warnings(record=True) as said:  # GLFW says why as warnings
        warnings.simplefilter("always")
        try:
            renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), height=16, width=16)
        except Exception as e:
            problem = " ".join(str(e).split()) or type(e).__name__
        else:
            renderer.close()
    if problem is None:
        _RENDERING_CHECKED.add(backend)
        return
    reason = [re.sub(r"^\(\d+\) b'(.*)'$", r"\1", str(w.message)) for w in said] + [problem]  # GLFW: (code) b'text'
    env = os.environ.get("MUJOCO_GL", "")
    how = (
        f"MUJOCO_GL={env!r}" if env == backend else f"{backend} (mujoco was imported before MUJOCO_GL={env!r} was set)"
    )
    raise ValueError(
        f"{what + ': ' if what else ''}MuJoCo cannot render offscreen with {how} ({reason[0]}); "
        "start Python with MUJOCO_GL=egl, or MUJOCO_GL=osmesa for software rendering "
        "(mujoco reads it once, when first imported)"
    )


def _gl_backend() -> str:
    """The OpenGL backend ``mujoco.Renderer`` uses in this process (``egl``, ``osmesa``, ``glfw``; ``none``)."""
    import mujoco

    context = getattr(mujoco, "GLContext", None)
    return context.__module__.rsplit(".", 1)[-1] if context is not None else "none"


def render_frames(
    model: mujoco.MjModel,
    qpos_seq: np.ndarray,
    *,
    width: int = 640,
    height: int = 480,
    camera: str | int | None = None,
    fps: float = 30,
    progress: Callable[[int, int], None] | None = None,
    stop: Callable[[], bool] | None = None,
    arrows: Sequence[GraphArrows | None] | None = None,
    overlay: Sequence[Sequence[str]] | None = None,
    labels: ArmLabels | None = None,
) -> np.ndarray:
    """Render one RGB image per row of ``qpos_seq``.

    Args:
      model: a compiled ``mujoco.MjModel``.
      qpos_seq: ``(F, nq)`` joint positions, one row per frame (already sampled at ``fps``;
        ``fps`` is only checked here, it belongs to the caller's timing).
      width: image width [px]; with ``height``, it must fit the model's offscreen buffer
        (``<visual><global offwidth offheight>``).
      height: image height [px].
      camera: camera name or id, or None for MuJoCo's free camera.
      progress: optional ``progress(done_frames, total_frames)``, called after each frame.
      stop: optional ``stop() -> bool``, asked after each frame; when it says True, rendering
        ends there and only the frames so far come back.
      arrows: optional, per frame: the active graph's :class:`~mjconsensus.outputs.scene3d.GraphArrows`,
        drawn into the scene as connector geoms (capsules and an arrow per edge, in the sender's colour).
      overlay: optional, per frame: lines of text drawn in the bottom-left corner.
      labels: optional: each arm's number, drawn in every frame at its point (MuJoCo geom labels).

    Returns ``(F, height, width, 3)`` uint8 (fewer rows if ``stop`` ended it).
    """
    import mujoco

    qpos_seq = np.asarray(qpos_seq, dtype=float)
    if qpos_seq.ndim != 2 or qpos_seq.shape[1] != model.nq:
        raise ValueError(f"qpos_seq must be (F, nq) = (F, {model.nq}), got {qpos_seq.shape}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps}")
    if isinstance(camera, str) and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        raise ValueError(f"camera {camera!r} is not in the model")
    for name, per_frame in (("arrows", arrows), ("overlay", overlay)):
        if per_frame is not None and len(per_frame) != len(qpos_seq):
            raise ValueError(f"{name} must have one entry per frame ({len(qpos_seq)}), got {len(per_frame)}")
    text = _Overlay(height) if overlay is not None else None
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except ValueError:  # larger than the offscreen buffer: MuJoCo's message says what to change
        raise
    except Exception as e:  # no usable OpenGL context
        raise RuntimeError(
            f"could not create an offscreen OpenGL context with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} ({e}); "
            "start Python with MUJOCO_GL=egl, or MUJOCO_GL=osmesa for software rendering "
            "(mujoco reads MUJOCO_GL once, when it is first imported)"
        ) from e
    data = mujoco.MjData(model)
    frames = np.empty((len(qpos_seq), height, width, 3), dtype=np.uint8)
    with renderer:
        for k, qpos in enumerate(qpos_seq):
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            if camera is None:
                renderer.update_scene(data)
            else:
                renderer.update_scene(data, camera=camera)
            drawn = None if arrows is None else arrows[k]
            if drawn is not None:
                _add_arrows(renderer.scene, drawn)
            if labels is not None:
                _add_labels(renderer.scene, labels)
            frames[k] = renderer.render()
            if text is not None and overlay is not None:
                text.draw(frames[k], overlay[k])
            if progress is not None:
                progress(k + 1, len(qpos_seq))
            if stop is not None and stop():
                return frames[: k + 1]
    return frames


def _add_arrows(scene, ga: GraphArrows, *, width: float = 0.035) -> None:
    """The graph's arrows as connector geoms appended to a ``mujoco.MjvScene``: each tail as
    two capsules, then an arrow onto the receiver (MuJoCo's user-geom way to draw into a scene)."""
    import mujoco

    need = 3 * len(ga.senders)
    if scene.ngeom + need > scene.maxgeom:
        raise ValueError(f"the scene has room for {scene.maxgeom - scene.ngeom} more geoms, the graph needs {need}")
    eye3, zero3 = np.eye(3).ravel(), np.zeros(3)
    for e, j in enumerate(ga.senders):
        rgba = np.append(AGENT_COLORS[j % len(AGENT_COLORS)] / 255.0, 1.0).astype(np.float32)
        pieces = [(mujoco.mjtGeom.mjGEOM_CAPSULE, ga.tails[e, k], ga.tails[e, k + 1], width) for k in range(2)]
        pieces.append((mujoco.mjtGeom.mjGEOM_ARROW, ga.origins[e], ga.origins[e] + ga.vectors[e], 2.5 * width))
        for kind, a, b, w in pieces:
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(g, kind, zero3, zero3, eye3, rgba)
            mujoco.mjv_connector(g, kind, w, np.asarray(a, float), np.asarray(b, float))
            scene.ngeom += 1


def _add_labels(scene, labels: ArmLabels) -> None:
    """Each label as a MuJoCo geom label on a speck of a sphere (mjr_render draws a geom's label text)."""
    import mujoco

    if scene.ngeom + len(labels.texts) > scene.maxgeom:
        raise ValueError(
            f"the scene has room for {scene.maxgeom - scene.ngeom} more geoms, the labels need {len(labels.texts)}"
        )
    size, eye3, white = np.array([0.005, 0.0, 0.0]), np.eye(3).ravel(), np.ones(4, dtype=np.float32)
    for p, text in zip(labels.positions, labels.texts):
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, size, np.asarray(p, float), eye3, white)
        g.label = text
        scene.ngeom += 1


class _Overlay:
    """Lines of text on a dark box in a frame's bottom-left corner, over the floor (Pillow's own font)."""

    def __init__(self, height: int) -> None:
        from PIL import ImageFont

        self.size = max(10, round(height / 24))
        self.font = ImageFont.load_default(size=self.size)

    def draw(self, frame: np.ndarray, lines: Sequence[str]) -> None:
        from PIL import Image, ImageDraw

        if not lines:
            return
        img = Image.fromarray(frame)
        draw = ImageDraw.Draw(img, "RGBA")
        pad, gap = self.size // 2, self.size // 4
        text = "\n".join(lines)
        _, top, _, bottom = draw.multiline_textbbox((0, 0), text, font=self.font, spacing=gap)
        at = (pad, frame.shape[0] - pad - bottom)
        box = draw.multiline_textbbox(at, text, font=self.font, spacing=gap)
        draw.rectangle(
            (box[0] - pad // 2, box[1] - pad // 2, box[2] + pad // 2, box[3] + pad // 2), fill=(0, 0, 0, 150)
        )
        draw.multiline_text(at, text, font=self.font, fill=(255, 255, 255, 255), spacing=gap)
        frame[:] = np.asarray(img)


def _check_frames(frames) -> np.ndarray:
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
        raise ValueError(f"frames must be (F, H, W, 3) uint8 with F >= 1, got {frames.shape} {frames.dtype}")
    if frames.shape[1] % 2 or frames.shape[2] % 2:
        raise ValueError(
            f"frame height and width must be even for yuv420p video, got {frames.shape[1]}x{frames.shape[2]}"
        )
    return frames


_CODEC_PARAMS = {
    "libx264": ["-crf", "20", "-bf", "0", "-preset", "veryfast"],
    "libsvtav1": ["-crf", "35", "-preset", "10"],
}


def write_mp4(path: str | Path, frames: np.ndarray, fps: float, *, codec: str = "libx264") -> Path:
    """Write ``(F, H, W, 3)`` uint8 frames as an MP4 file; returns the path.

    ``codec`` is an ffmpeg encoder of imageio-ffmpeg's bundled ffmpeg: ``"libx264"`` (H.264,
    plays anywhere; CRF 20, no B-frames) or ``"libsvtav1"`` (AV1, which rerun's viewer decodes
    without a system ffmpeg). Height and width must be even (yuv420p). The file is written
    whole or not at all (:func:`~mjconsensus._util.files.atomic_output`): if ffmpeg fails (a
    full disk, a file size limit) ``OSError`` says why in one line and ``path`` is left as it was.
    """
    frames = _check_frames(frames)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps}")
    with atomic_output(path, suffix=Path(path).suffix or ".mp4") as tmp:
        _ffmpeg_encode(frames, fps, codec, tmp)
    return Path(path)


def _ffmpeg_encode(frames: np.ndarray, fps: float, codec: str, out: Path) -> None:
    """Pipe raw RGB frames into ffmpeg; ``OSError`` with ffmpeg's last error line if it fails.

    ffmpeg runs in its own session, so a Ctrl-C at the terminal reaches this process only
    (which decides); if this process is interrupted, ffmpeg is killed. Its messages are kept
    off the terminal: only the last one comes back, in the error.
    """
    import imageio_ffmpeg

    _, h, w, _ = frames.shape
    rate = Fraction(fps).limit_denominator(1_000_000)
    cmd = [
        imageio_ffmpeg.get_ffmpeg_exe(),
        "-y",
        "-hide_banner",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        f"{rate.numerator}/{rate.denominator}",
        "-i",
        "-",
        "-an",
        "-vcodec",
        codec,
        "-pix_fmt",
        "yuv420p",
        *_CODEC_PARAMS.get(codec, []),
        str(out),
    ]
    env = {**os.environ, "SVT_LOG": os.environ.get("SVT_LOG", "1")}  # SVT-AV1 prints a banner unless told not to
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(  # restore_signals=False: an ignored SIGXFSZ stays ignored (EFBIG, not death)
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=log,
            env=env,
            start_new_session=True,
            restore_signals=False,
        )
        try:
            assert proc.stdin is not None
            try:
                for f in frames:
                    proc.stdin.write(np.ascontiguousarray(f).tobytes())
                proc.stdin.close()
            except BrokenPipeError:  # ffmpeg stopped; its message says why
                pass
            code = proc.wait()
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        if code != 0:
            log.seek(0)
            lines = [x.strip() for x in log.read().decode("utf-8", "replace").splitlines() if x.strip()]
            how = f"was stopped by signal {-code}" if code < 0 else f"failed (exit status {code})"
            raise OSError(f"ffmpeg {how}: {lines[-1] if lines else 'no message'}")


def encode_mp4(frames: np.ndarray, fps: float, *, codec: str = "libx264") -> bytes:
    """The MP4 bytes :func:`write_mp4` would write."""
    with tempfile.TemporaryDirectory() as d:
        return write_mp4(Path(d) / "video.mp4", frames, fps, codec=codec).read_bytes()


def scene_from_qpos(
    model: mujoco.MjModel, qpos_seq: np.ndarray, *, times: np.ndarray | None = None, max_group: int = 2
) -> Scene3D:
    """The :class:`~mjconsensus.scene3d.Scene3D` of a qpos sequence, by forward kinematics.

    Takes the model's primitive geoms in groups ``0..max_group`` (MuJoCo's visible groups;
    meshes and height fields are skipped) and records ``d.xpos``/``d.xquat`` of every body
    that carries one. ``qpos_seq`` is ``(T, nq)``; ``times`` ``(T,)`` or None.
    """
    import mujoco

    qpos_seq = np.asarray(qpos_seq, dtype=float)
    if qpos_seq.ndim != 2 or qpos_seq.shape[1] != model.nq:
        raise ValueError(f"qpos_seq must be (T, nq) = (T, {model.nq}), got {qpos_seq.shape}")
    geoms, body_ids = [], []
    texture_means: dict[int, np.ndarray] = {}
    type_names = {t: mujoco.mjtGeom(t).name.removeprefix("mjGEOM_").lower() for t in set(model.geom_type.tolist())}
    body_names: dict[int, str] = {}
    for g in range(model.ngeom):
        kind = type_names[int(model.geom_type[g])]
        if kind not in GEOM_KINDS or model.geom_group[g] > max_group:  # meshes, height fields, hidden groups
            continue
        rgba = _geom_rgba(model, g, texture_means)
        if rgba[3] == 0:
            continue
        b = int(model.geom_bodyid[g])
        if b not in body_names:
            body_names[b] = WORLD if b == 0 else _body_name(model, b)
            if b != 0:
                body_ids.append(b)
        geoms.append(
            Geom(
                body_names[b],
                kind,
                model.geom_size[g],  # Geom copies what it is given
                model.geom_pos[g],
                model.geom_quat[g],
                np.clip(rgba, 0, 1),
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "",
            )
        )
    names = [body_names[b] for b in body_ids]
    xpos, xquat = _body_poses(model, body_ids, qpos_seq)
    fixed = tuple(n for n, b in zip(names, body_ids) if model.body_weldid[b] == 0)  # no joint up to the world
    return Scene3D(names, xpos, xquat, geoms, times=times, fixed=fixed)


def scene_poses(
    model: mujoco.MjModel, scene: Scene3D, qpos_seq: np.ndarray, *, times: np.ndarray | None = None
) -> Scene3D:
    """``scene`` (from :func:`scene_from_qpos` of the same model) at other joint positions: the
    same bodies and geoms, new poses. Cheaper than :func:`scene_from_qpos` for a run sent in pieces."""
    import mujoco

    qpos_seq = np.asarray(qpos_seq, dtype=float)
    if qpos_seq.ndim != 2 or qpos_seq.shape[1] != model.nq:
        raise ValueError(f"qpos_seq must be (T, nq) = (T, {model.nq}), got {qpos_seq.shape}")
    body_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in scene.body_names]
    xpos, xquat = _body_poses(model, body_ids, qpos_seq)
    return Scene3D(scene.body_names, xpos, xquat, scene.geoms, times=times, fixed=scene.fixed)


_POSE_BLOCK = 2**20  # body poses posed at once (bounds the temporaries for many arms: about 100 MB)


def _body_poses(model, body_ids: list[int], qpos_seq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T, B, 3)`` positions and ``(T, B, 4)`` orientations of the bodies, by forward kinematics.

    A tree of hinge and slide joints (every arm shipped) is posed for all samples at once, with
    ``mj_kinematics``'s own steps and their order (so equal to it to rounding, tested); a
    model with ball or free joints or mocap bodies is posed sample by sample by ``mj_kinematics``.
    """
    import mujoco

    ids = np.asarray(body_ids, dtype=int)
    xpos = np.empty((len(qpos_seq), len(ids), 3))
    xquat = np.empty((len(qpos_seq), len(ids), 4))
    if _poses_at_once(model):
        block = max(1, _POSE_BLOCK // model.nbody)  # samples at a time
        for a in range(0, len(qpos_seq), block):
            pos, quat = _tree_poses(model, qpos_seq[a : a + block])
            xpos[a : a + block], xquat[a : a + block] = pos[:, ids], quat[:, ids]
        return xpos, xquat
    data = mujoco.MjData(model)
    qpos_v, xpos_v, xquat_v = data.qpos, data.xpos, data.xquat  # views, taken once
    for k, qpos in enumerate(qpos_seq):
        qpos_v[:] = qpos
        mujoco.mj_kinematics(model, data)
        xpos[k] = xpos_v[ids]
        xquat[k] = xquat_v[ids]
    return xpos, xquat


# Quaternions (w, x, y, z) and vectors component first: (4, ...) and (3, ...), each component contiguous.


def _poses_at_once(model) -> bool:
    """Whether :func:`_tree_poses` poses the model: hinge and slide joints only, no mocap bodies."""
    import mujoco

    at_once = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    return model.nmocap == 0 and set(model.jnt_type.tolist()) <= at_once


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion products ``a b``, as ``mju_mulQuat``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` rotated by unit quaternions ``q``, as ``mju_rotVecQuat`` (``v + 2 w (u x v) + 2 u x (u x v)``)."""
    t = _cross(q[1:], v)
    t = t + t
    return v + q[0] * t + _cross(q[1:], t)


def _tree_poses(model, qpos_seq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T, nbody, 3)``, ``(T, nbody, 4)``: ``mj_kinematics`` for hinge and slide joints,
    vectorised over the T samples and over the bodies at the same depth of the tree."""
    T, nbody = len(qpos_seq), model.nbody
    parent, jntadr, jntnum = model.body_parentid, model.body_jntadr, model.body_jntnum
    depth = np.zeros(nbody, dtype=int)
    for b in range(1, nbody):  # a parent's number is below its child's
        depth[b] = depth[parent[b]] + 1
    xpos = np.zeros((3, T, nbody))
    xquat = np.zeros((4, T, nbody))
    xquat[0, :, 0] = 1.0
    qpos_t = np.ascontiguousarray(qpos_seq.T)  # (nq, T)
    for d in range(1, int(depth.max(initial=0)) + 1):
        bodies = np.flatnonzero(depth == d)
        up = parent[bodies]
        pos = xpos[:, :, up] + _qrot(xquat[:, :, up], model.body_pos[bodies].T[:, None])
        quat = _qmul(xquat[:, :, up], model.body_quat[bodies].T[:, None])
        for r in range(int(jntnum[bodies].max(initial=0))):  # each body's r-th joint, in MuJoCo's order
            sel = np.flatnonzero(jntnum[bodies] > r)
            j = jntadr[bodies[sel]] + r
            adr = model.jnt_qposadr[j]
            q = (qpos_t[adr] - model.qpos0[adr][:, None]).T  # (T, S)
            p0, q0 = pos[:, :, sel], quat[:, :, sel]
            axis, at = model.jnt_axis[j].T[:, None], model.jnt_pos[j].T[:, None]  # (3, 1, S)
            half = q / 2  # hinge: mju_axisAngle2Quat, then the rotation about the anchor
            local = np.concatenate([np.cos(half)[None], np.sin(half) * axis])
            local[:, q == 0] = np.array([1.0, 0.0, 0.0, 0.0])[:, None]
            hinged = _qmul(q0, local)
            # the anchor stays where it was: pos = anchor - R' at, with anchor = p0 + R at
            moved = p0 if not at.any() else _qrot(q0, at) + p0 - _qrot(hinged, at)
            slide = model.jnt_type[j] == 2  # mjJNT_SLIDE
            if slide.any():
                moved = np.where(slide, p0 + _qrot(q0, axis) * q, moved)
                hinged = np.where(slide, q0, hinged)
            pos[:, :, sel], quat[:, :, sel] = moved, hinged
        xpos[:, :, bodies] = pos
        xquat[:, :, bodies] = quat / np.sqrt((quat * quat).sum(axis=0))  # mju_normalize4
    return xpos.transpose(1, 2, 0), xquat.transpose(1, 2, 0)


def graph_anchors(world: ArmsWorld) -> np.ndarray:
    """``(N, 3)`` points just above the reach of each arm's link, where the active graph is drawn [m].

    ``world``: an :class:`~mjconsensus.simulation.arms_world.ArmsWorld`.
    """
    return world.base_positions() + np.array([0.0, 0.0, world.link_reach() + 0.15])


def _geom_rgba(model, g: int, texture_means: dict[int, np.ndarray] | None = None) -> np.ndarray:
    """The geom's colour; a textured material counts as its texture's mean colour.

    ``texture_means``: the mean colours found so far, by texture (geoms share textures).
    """
    mat = model.geom_matid[g]
    if mat < 0:
        return model.geom_rgba[g]
    rgba = model.mat_rgba[mat].copy()
    tex = [t for t in np.ravel(model.mat_texid[mat]) if t >= 0]
    if tex:
        t = int(tex[0])
        means = {} if texture_means is None else texture_means
        if t not in means:
            means[t] = _texture_mean(model, t)
        rgba[:3] *= means[t]
    return rgba


def _texture_mean(model, t: int) -> np.ndarray:
    """Texture ``t``'s mean colour in [0, 1]: ``(3,)``, or ``(1,)`` for a grey texture."""
    nc = int(model.tex_nchannel[t])
    n = int(model.tex_width[t] * model.tex_height[t])
    texels = model.tex_data[model.tex_adr[t] : model.tex_adr[t] + n * nc]
    channels = range(3) if nc >= 3 else range(1)  # each channel a strided sum in integers (5x a float mean)
    return np.array([np.add.reduce(texels[c::nc], dtype=np.uint64) for c in channels]) / (n * 255.0)


def _body_name(model, b: int) -> str:
    return model.body(b).name or f"body_{b}"
