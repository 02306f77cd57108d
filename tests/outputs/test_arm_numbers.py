"""Arms are numbered 1..N where a user sees them: in the video's frames, in the recording's 3D
view; and the recording's graph view is told to show every node."""

from __future__ import annotations

import numpy as np
import pytest
from rrd_reader import Recording, _reader
from scipy import ndimage

import mjconsensus as mc
from mjconsensus.outputs.scene3d import (
    GRAPH_NODE_RADIUS,
    GRAPH_VIEW_BOUNDS,
    arm_labels,
    graph_node_positions,
)
from mjconsensus.outputs.video import graph_anchors, render_frames


@pytest.fixture(scope="module")
def arms_run():
    return mc.run(mc.load("example1", duration=0.02), engine="mujoco")


def _frame(res, labels) -> np.ndarray:
    tr = res.trajectory
    world, qpos = tr.mujoco.world, tr.mujoco.qpos
    return render_frames(world.model, qpos[-1:], width=640, height=360, camera="front", labels=labels)[0]


@pytest.mark.slow
def test_each_arm_s_number_is_drawn_in_the_frame_left_to_right(arms_run):
    world = arms_run.trajectory.mujoco.world
    labels = arm_labels(graph_anchors(world))
    assert labels.texts == ("1", "2", "3", "4", "5")  # the paper's numbering, as the command prints "arm i"
    plain, numbered = _frame(arms_run, None), _frame(arms_run, labels)
    changed = np.abs(numbered.astype(int) - plain.astype(int)).max(axis=2) > 60
    assert changed.any()
    # The changed pixels are five glyphs, one per arm, in the order of the arms along x.
    columns = ndimage.label(changed.any(axis=0))[0]
    spans = [np.flatnonzero(columns == k) for k in range(1, columns.max() + 1)]
    assert len(spans) == 5, [(s[0], s[-1]) for s in spans]
    bases = world.base_positions()[:, 0]
    assert np.all(np.diff(bases) > 0)  # arm 1 is leftmost in the front camera, as are the glyphs
    rows = np.flatnonzero(changed.any(axis=1))
    assert rows.max() - rows.min() < 40  # one line of text, where the labels are, not the whole arm
    glyphs = [changed[rows.min() : rows.max() + 1, s[0] : s[-1] + 1] for s in spans]
    shapes = {(g.shape, g.tobytes()) for g in glyphs}
    assert len(shapes) == 5  # five different numbers, not one mark five times
    # "1" is the narrowest digit of MuJoCo's font
    assert min(range(5), key=lambda k: glyphs[k].sum()) == 0


@pytest.mark.slow
def test_the_video_of_a_run_has_the_numbers(arms_run):
    from mjconsensus.outputs.writers import render_video

    frames = render_video(arms_run, fps=20, overlay=False)
    numbered = frames.images[-1]
    plain = _frame(arms_run, None)
    assert np.abs(numbered.astype(int) - plain.astype(int)).max() > 60


def test_the_recording_has_a_label_per_arm_in_the_3d_view(arms_run, tmp_path):
    from mjconsensus.outputs.writers import write_recording

    rec = Recording(write_recording(arms_run, tmp_path / "a.rrd"))
    labels = rec.static["world/labels"]
    assert labels["Points3D:labels"] == ["1", "2", "3", "4", "5"]
    expected = arm_labels(graph_anchors(arms_run.trajectory.mujoco.world)).positions
    np.testing.assert_allclose(np.array(labels["Points3D:positions"]), expected, atol=1e-6)
    assert labels["Points3D:show_labels"] in (True, [True])


@pytest.mark.parametrize("n", [2, 3, 5, 12, 50])
def test_every_graph_node_lies_inside_the_bounds_the_view_is_told_to_show(n):
    lo, hi = GRAPH_VIEW_BOUNDS
    p = graph_node_positions(n)
    assert np.all(p - 2 * GRAPH_NODE_RADIUS >= lo) and np.all(p + 2 * GRAPH_NODE_RADIUS <= hi)
    np.testing.assert_allclose(p[0], [0.0, -120.0], atol=1e-9)  # agent 1 on top (y down)


def test_the_blueprint_gives_the_graph_view_its_bounds_and_no_forces(tmp_path):
    from mjconsensus.outputs.recording import write_rrd
    from mjconsensus.simulation.reference import simulate

    sc = mc.load("example1", duration=0.05)
    reader = _reader(write_rrd(tmp_path / "r.rrd", sc, simulate(sc)))
    props = {}
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.startswith(("VisualBounds2D:", "Force")):
                props[name] = batch.column(name).to_pylist()[-1][0]
    lo, hi = GRAPH_VIEW_BOUNDS
    assert props.pop("VisualBounds2D:range") == {"x_range": [lo, hi], "y_range": [lo, hi]}
    assert props == {f"{force}:enabled": False for force in FORCES}  # the nodes stay where they were put


FORCES = ("ForceLink", "ForceManyBody", "ForcePosition", "ForceCollisionRadius", "ForceCenter")
