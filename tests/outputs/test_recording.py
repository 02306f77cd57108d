"""The rerun recording, read back with rerun's own reader: paths, row counts, values, switches."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from rrd_reader import Recording

from mjconsensus.outputs import video
from mjconsensus.outputs.recording import switch_rows, write_rrd
from mjconsensus.outputs.scene3d import Geom, Scene3D, VideoFrames
from mjconsensus.scenarios.examples import example1, example2, example3
from mjconsensus.simulation.reference import simulate


def seconds_ns(t) -> np.ndarray:
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    sc = example1(duration=1.0)
    tr = simulate(sc)
    path = write_rrd(tmp_path_factory.mktemp("rec") / "example1.rrd", sc, tr)
    return sc, tr, Recording(path), path


ROBOT_LEAVES = ("q_link", "dq_link", "q_rotor", "dq_rotor", "torque", "xbar", "u")


def test_robot_entity_paths(robot_run):
    """One entity per quantity, the five arms as one batch per sample; all spreads in one entity."""
    _, tr, rec, _ = robot_run
    quantities = {f"arms/{leaf}" for leaf in ROBOT_LEAVES}
    assert rec.stored - {"__properties", "__properties/mjconsensus"} == quantities | {
        "consensus/spread",
        "consensus/log10_spread",
        "topology/graph",
        "topology/sigma",
    }
    for path in quantities:
        assert rec.series_names(path) == [f"arm {i}" for i in range(1, 6)]
        assert len(rec.static[path]["SeriesLines:colors"]) == 5
        assert [rb.num_rows for rb in rec.temporal[path]] == [len(tr.times)]  # one chunk: one time column


def test_robot_series_rows_and_values(robot_run):
    sc, tr, rec, _ = robot_run
    T = len(tr.times)
    idx, q = rec.batches("arms/q_link")
    assert q.shape == (T, 5)
    np.testing.assert_array_equal(idx, seconds_ns(tr.times))
    np.testing.assert_array_equal(q, tr.joints[:, :, 0])  # float64 both ways: equal, not close
    np.testing.assert_array_equal(rec.batches("arms/dq_rotor")[1], tr.joints[:, :, 3])
    np.testing.assert_array_equal(rec.batches("arms/torque")[1], tr.torques)
    np.testing.assert_array_equal(rec.batches("arms/u")[1], tr.inputs)
    _, xbar = rec.batches("arms/xbar")
    np.testing.assert_allclose(xbar, tr.states @ sc.gains.K2, rtol=1e-12, atol=1e-12)
    idx_s, spread = rec.batches("consensus/spread")
    np.testing.assert_array_equal(idx_s, idx)
    for k, (leaf, label) in enumerate((("q_link", "link angle [rad]"), ("q_rotor", "rotor angle [rad]"))):
        values = tr.joints[:, :, 0 if leaf == "q_link" else 2]
        np.testing.assert_allclose(spread[:, k], values.max(axis=1) - values.min(axis=1), rtol=0, atol=1e-12)
        assert rec.series_names("consensus/spread")[k] == f"spread of {label}"
    xb = tr.states @ sc.gains.K2
    np.testing.assert_allclose(spread[:, 2], xb.max(axis=1) - xb.min(axis=1), rtol=1e-12, atol=1e-12)


def test_series_of_the_previous_layout_are_read_from_both_layouts(robot_run, tmp_path):
    """The reader answers the previous layout's per-arm paths from a batched recording, and reads a
    recording written in the previous layout (one entity per arm and quantity) as it was written."""
    import rerun as rr
    from rrd_reader import row_counts

    _, tr, rec, path = robot_run
    _, q3 = rec.scalars("arms/arm_3/q_link")
    np.testing.assert_array_equal(q3, tr.joints[:, 2, 0])
    np.testing.assert_array_equal(rec.scalars("arms/arm_1/torque")[1], tr.torques[:, 0])
    np.testing.assert_array_equal(
        rec.scalars("consensus/log10_spread_q_rotor")[1], rec.batches("consensus/log10_spread")[1][:, 1]
    )
    assert "arms/arm_5/xbar" in rec.entities and "arms/arm_6/q_link" not in rec.entities
    assert row_counts(path)["arms/arm_2/q_link"] == row_counts(path)["arms/q_link"] == len(tr.times) + 1
    old = tmp_path / "old.rrd"  # the previous layout, written with rerun directly
    stream = rr.RecordingStream("mjconsensus")
    stream.save(old)
    times = rr.TimeColumn("time", duration=tr.times)
    for i in range(5):
        stream.log(f"arms/arm_{i + 1}/q_link", rr.SeriesLines(names=f"arm {i + 1}"), static=True)
        stream.send_columns(
            f"arms/arm_{i + 1}/q_link", indexes=[times], columns=rr.Scalars.columns(scalars=tr.joints[:, i, 0])
        )
    stream.send_columns(
        "consensus/spread_q_link",
        indexes=[times],
        columns=rr.Scalars.columns(scalars=np.ptp(tr.joints[:, :, 0], axis=1)),
    )
    stream.flush()
    stream.disconnect()
    before = Recording(old)
    assert before.aliases == {} and before.entities == before.stored
    np.testing.assert_array_equal(before.scalars("arms/arm_3/q_link")[1], tr.joints[:, 2, 0])
    np.testing.assert_allclose(
        before.scalars("consensus/spread_q_link")[1], rec.scalars("consensus/spread_q_link")[1], atol=1e-12
    )


def test_graph_logged_exactly_at_switches(robot_run):
    sc, tr, rec, _ = robot_run
    idx, edges = rec.column("topology/graph", "GraphEdges:edges")
    # sigma(t) = mod(10 t, 3) + 1: a new graph every 0.1 s, from t = 0 up to the run's end at
    # 1.0 s, itself a switch (to G2, the graph the next step would use).
    np.testing.assert_array_equal(idx, np.arange(11) * 100_000_000)
    np.testing.assert_array_equal(idx, seconds_ns(tr.times[switch_rows(tr.graph_index)]))
    graphs = sc.schedule.graphs
    for k, row in enumerate(edges):
        got = {(e["first"], e["second"]) for e in row}
        want = {(str(j), str(i)) for i, j, _ in graphs[k % 3].edges()}  # sender -> receiver
        assert got == want, f"switch {k}"
    assert {("1", "2"), ("1", "4"), ("3", "5")} == {(e["first"], e["second"]) for e in edges[0]}  # G1: 2<-1, 4<-1, 5<-3
    nodes = rec.static["topology/graph"]
    assert nodes["GraphNodes:node_ids"] == ["1", "2", "3", "4", "5"]
    from rerun.components import GraphType

    assert nodes["GraphEdges:graph_type"] == [GraphType.Directed.value]
    t_sigma, sigma = rec.scalars("topology/sigma")
    np.testing.assert_array_equal(sigma[:-1], np.arange(10) % 3 + 1)
    assert t_sigma[-1] == seconds_ns(tr.times[-1])


def test_blueprint_shows_graph_and_series(robot_run):
    _, _, rec, _ = robot_run
    assert rec.blueprints, "no blueprint in the file"
    text = rec.blueprint_text
    for name in ("Active communication graph", "Link angles", "Rotor angles", "Spread"):
        assert name in text
    assert "Arms (MuJoCo)" not in text  # no scene given


def test_observer_scenario_series(tmp_path):
    sc = example2(duration=0.5)
    tr = simulate(sc)
    rec = Recording(write_rrd(tmp_path / "ex2.rrd", sc, tr))
    T = len(tr.times)
    for leaf in ("y", "u", "state/x1", "state/x4", "estimate/x3"):
        assert f"agents/{leaf}" in rec.stored
        assert len(rec.series_names(f"agents/{leaf}")) == 4
    assert rec.series_names("agents/estimate/x3")[3] == "agent 4 estimate"
    assert not any(e.startswith(("arms", "world")) for e in rec.entities)
    idx, y = rec.batches("agents/y")
    assert len(idx) == T
    np.testing.assert_array_equal(y, tr.states[:, :, 2])  # C = (0, 0, 1, 0): the altitude
    np.testing.assert_array_equal(rec.batches("agents/estimate/x3")[1], tr.estimates[:, :, 2])
    np.testing.assert_array_equal(rec.batches("agents/state/x1")[1], tr.states[:, :, 0])
    _, spread = rec.batches("consensus/spread")
    assert rec.series_names("consensus/spread") == [f"spread of x_{k}" for k in range(1, 5)]
    np.testing.assert_allclose(spread[0, 2], 8000 - 5000)
    idx, _ = rec.column("topology/graph", "GraphEdges:edges")
    np.testing.assert_array_equal(idx, np.arange(6) * 100_000_000)  # the end, 0.5 s, is a switch too


def test_discrete_uses_step_sequence(tmp_path):
    sc = example3(duration=12)
    tr = simulate(sc)
    rec = Recording(write_rrd(tmp_path / "ex3.rrd", sc, tr))
    idx, x = rec.batches("agents/state/x1", timeline="step")
    np.testing.assert_array_equal(idx, np.arange(13))
    np.testing.assert_array_equal(x, tr.states[:, :, 0])
    assert "time" not in rec.temporal["agents/state/x1"][0].schema.names
    steps, _ = rec.column("topology/graph", "GraphEdges:edges", timeline="step")
    np.testing.assert_array_equal(steps, np.arange(13))  # sigma[k] = mod(k, 4) + 1 changes every step
    assert "Step" in rec.blueprint_text or "step" in rec.blueprint_text


def test_max_rate_decimates_series_not_switches(tmp_path):
    sc = example1(duration=1.0)
    tr = simulate(sc)
    rec = Recording(write_rrd(tmp_path / "dec.rrd", sc, tr, max_rate_hz=50))
    idx, q = rec.batches("arms/q_link")
    np.testing.assert_array_equal(idx, np.arange(51) * 20_000_000)  # 0, 20 ms, ..., 1 s
    np.testing.assert_array_equal(q, tr.joints[::20, :, 0])
    np.testing.assert_array_equal(rec.batches("consensus/spread")[0], idx)
    idx, _ = rec.column("topology/graph", "GraphEdges:edges")
    np.testing.assert_array_equal(idx, np.arange(11) * 100_000_000)  # every switch, at full time resolution


PENDULUM = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" rgba="0.3 0.3 0.3 1"/>
    <body name="base" pos="0 0 1">
      <geom name="mount" type="box" size="0.05 0.05 0.05"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02"/>
        <geom name="bob" type="sphere" pos="0 0 -0.5" size="0.05" rgba="0.8 0.2 0.2 1"/>
        <geom name="disc" type="cylinder" size="0.06 0.01" zaxis="0 1 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def pendulum_scene(n: int):
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_string(PENDULUM)
    d = mujoco.MjData(m)
    d.qpos[0] = 1.0
    qpos = []
    for _ in range(n):
        qpos.append(d.qpos.copy())
        mujoco.mj_step(m, d)
    return m, np.array(qpos), video.scene_from_qpos(m, np.array(qpos))


def test_scene_transforms_and_geometry(tmp_path):
    sc = example1(duration=0.2)
    tr = simulate(sc)
    _, qpos, scene = pendulum_scene(len(tr.times))
    assert scene.body_names == ["base", "pole"]
    assert [g.kind for g in scene.geoms] == ["plane", "box", "capsule", "sphere", "cylinder"]
    rec = Recording(write_rrd(tmp_path / "scene.rrd", sc, tr, scene=scene))
    assert {
        "world",
        "world/base",
        "world/pole",
        "world/fixed/floor",
        "world/base/mount",
        "world/pole/rod",
        "world/pole/bob",
        "world/pole/disc",
    } <= rec.entities
    # The base never moves: one static pose. The pole moves: one pose per sample, xyzw.
    assert "world/base" not in rec.temporal
    np.testing.assert_allclose(rec.static["world/base"]["Transform3D:translation"], [[0, 0, 1]])
    idx, quats = rec.column("world/pole", "Transform3D:quaternion")
    assert len(idx) == len(tr.times)
    q = np.array([v[0] for v in quats])
    np.testing.assert_allclose(q, scene.xquat[:, 1][:, [1, 2, 3, 0]], atol=1e-6)
    # MuJoCo's capsule is centred on its pos; rerun's starts at its origin, so it is shifted by -half_length.
    rod = rec.static["world/pole/rod"]
    np.testing.assert_allclose(rod["Capsules3D:lengths"], [0.5], rtol=1e-6)
    np.testing.assert_allclose(rod["Capsules3D:translations"], [[0, 0, -0.25]], atol=1e-6)
    np.testing.assert_allclose(rod["Transform3D:translation"], [[0, 0, -0.25]], atol=1e-6)
    np.testing.assert_allclose(rec.static["world/pole/bob"]["Ellipsoids3D:half_sizes"], [[0.05] * 3], rtol=1e-6)
    assert "Arms (MuJoCo)" in rec.blueprint_text


def test_scene_from_trajectory_extra_and_nested_names(tmp_path):
    sc = example1(duration=0.01)
    tr = simulate(sc)
    T = len(tr.times)
    xpos = np.zeros((T, 2, 3))
    xpos[:, 1, 0] = np.linspace(0, 1, T)
    xquat = np.tile([1.0, 0, 0, 0], (T, 2, 1))
    geoms = [Geom("arm_1", "box", [0.1, 0.1, 0.1]), Geom("arm_1/link", "sphere", [0.1])]
    tr = dataclasses.replace(tr, scene=Scene3D(["arm_1", "arm_1/link"], xpos, xquat, geoms))
    rec = Recording(write_rrd(tmp_path / "nested.rrd", sc, tr))
    # "arm_1/link" under "arm_1" would compose two world poses, so the names are kept flat.
    moving = [e for e in rec.temporal if e.startswith("world/")]
    assert moving == ["world/arm_1\\/link"]  # one level, the '/' escaped
    assert "world/arm_1" in rec.static


def test_frames_become_video(tmp_path):
    sc = example1(duration=0.2)
    tr = simulate(sc)
    F = 6
    images = np.zeros((F, 48, 64, 3), np.uint8)
    for k in range(F):
        images[k, :, 8 * k : 8 * k + 8] = 255
    frames = VideoFrames(np.linspace(0, 0.2, F), images, name="front")
    rec = Recording(write_rrd(tmp_path / "video.rrd", sc, tr, frames=frames))
    assert rec.static["camera/front"]["AssetVideo:media_type"] == ["video/mp4"]
    idx, stamps = rec.column("camera/front", "VideoFrameReference:timestamp")
    np.testing.assert_array_equal(idx, seconds_ns(frames.times))
    assert np.all(np.diff(np.array(stamps, dtype=np.int64)) > 0)
    assert "Camera" in rec.blueprint_text


def test_bad_input_is_reported(tmp_path):
    sc = example1(duration=0.01)
    tr = simulate(sc)
    with pytest.raises(ValueError, match="max_rate_hz must be positive"):
        write_rrd(tmp_path / "x.rrd", sc, tr, max_rate_hz=0)
    with pytest.raises(ValueError, match="applies to continuous time"):
        write_rrd(tmp_path / "x.rrd", example3(duration=3), simulate(example3(duration=3)), max_rate_hz=10)
    with pytest.raises(ValueError, match="N = 4 agents"):
        write_rrd(tmp_path / "x.rrd", example2(duration=0.1), tr)
    scene = Scene3D(["b"], np.zeros((3, 1, 3)), np.tile([1.0, 0, 0, 0], (3, 1, 1)), [Geom("b", "sphere", [0.1])])
    with pytest.raises(ValueError, match="set Scene3D.times"):
        write_rrd(tmp_path / "x.rrd", sc, tr, scene=scene)
    with pytest.raises(TypeError, match="scene must be a Scene3D"):
        write_rrd(tmp_path / "x.rrd", sc, tr, scene={"xpos": 1})
    odd = VideoFrames([0.0, 0.01], np.zeros((2, 5, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="must be even"):
        write_rrd(tmp_path / "odd.rrd", sc, tr, frames=odd)
    assert not (tmp_path / "odd.rrd").exists(), "a failed write leaves no file behind"


def test_scene3d_validation():
    with pytest.raises(ValueError, match="Geom.kind must be one of"):
        Geom("b", "mesh", [1.0])
    with pytest.raises(ValueError, match="capsule needs 2"):
        Geom("b", "capsule", [0.1])
    with pytest.raises(ValueError, match="unit quaternion"):
        Geom("b", "sphere", [0.1], quat=[1, 1, 0, 0])
    with pytest.raises(ValueError, match=r"xquat must be \(2, 1, 4\)"):
        Scene3D(["b"], np.zeros((2, 1, 3)), np.zeros((2, 1, 3)), [])
    with pytest.raises(ValueError, match="not in body_names"):
        Scene3D(["b"], np.zeros((2, 1, 3)), np.zeros((2, 1, 4)), [Geom("c", "sphere", [0.1])])
    with pytest.raises(ValueError, match="strictly increasing"):
        VideoFrames([0.0, 0.0], np.zeros((2, 4, 4, 3), np.uint8))


# --- the active graph between the arms, the log-scale spread ------------------------------------


@pytest.fixture(scope="module")
def mujoco_run(tmp_path_factory):
    """Example 1 in MuJoCo for 0.35 s, with one edge of G1 weighted 2, recorded with its 3D arms."""
    from dataclasses import replace

    from mjconsensus.outputs.writers import write_recording
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco
    from mjconsensus.simulation.runner import RunResult
    from mjconsensus.theory.graphs import Digraph

    sc = example1(duration=0.35)
    g1 = sc.schedule.graphs[0]
    w = g1.weights.copy()
    w[1, 0] = 2.0  # arm 2 receives from arm 1 with weight 2
    sc = replace(sc, schedule=replace(sc.schedule, graphs=(Digraph(w, name="G1"), *sc.schedule.graphs[1:])))
    tr, _ = simulate_mujoco(sc)
    path = write_recording(
        RunResult(sc, tr, "mujoco", 0.35, sc.dt, len(tr.times) - 1, 0.0), tmp_path_factory.mktemp("mj") / "a.rrd"
    )
    return sc, tr, Recording(path)


def test_graph_arrows_between_the_arms_change_exactly_at_each_switch(mujoco_run):
    from mjconsensus.outputs.scene3d import AGENT_COLORS
    from mjconsensus.outputs.video import graph_anchors

    sc, tr, rec = mujoco_run
    switches = switch_rows(tr.graph_index)
    idx, origins = rec.column("world/graph/arrows", "Arrows3D:origins")
    _, vectors = rec.column("world/graph/arrows", "Arrows3D:vectors")
    _, colors = rec.column("world/graph/arrows", "Arrows3D:colors")
    _, labels = rec.column("world/graph/arrows", "Arrows3D:labels")
    np.testing.assert_array_equal(idx, seconds_ns(tr.times[switches]))  # 0, 0.1, 0.2, 0.3 s: nothing between
    anchors = graph_anchors(tr.mujoco.world)
    for k, row in enumerate(switches):
        edges = sc.schedule.graphs[tr.graph_index[row]].edges(one_based=False)
        tips = np.array(origins[k]) + np.array(vectors[k])
        # every arrow ends on its receiver's anchor, in its sender's colour (rerun packs RGBA in a uint32)
        np.testing.assert_allclose(tips, anchors[[i for i, _, _ in edges]], atol=1e-6)
        rgba = [int(c) for c in colors[k]]
        assert rgba == [int.from_bytes(bytes([*AGENT_COLORS[j], 255]), "big") for _, j, _ in edges]
        assert labels[k] == [f"{w:g}" for _, _, w in edges]  # one weight is not 1: all are labelled
    assert labels[0] == ["2", "1", "1"]  # G1: 2<-1 (weight 2), 4<-1, 5<-3
    _, tails = rec.column("world/graph/tails", "LineStrips3D:strips")
    assert [len(t) for t in tails] == [len(o) for o in origins]
    assert "Arms (MuJoCo) and the active graph" in rec.blueprint_text


def test_unit_weights_get_no_labels(tmp_path):
    from mjconsensus.outputs.writers import write_recording
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco
    from mjconsensus.simulation.runner import RunResult

    sc = example1(duration=0.15)
    tr, _ = simulate_mujoco(sc)
    rec = Recording(write_recording(RunResult(sc, tr, "mujoco", 0.15, sc.dt, 150, 0.0), tmp_path / "u.rrd"))
    batches = rec.temporal["world/graph/arrows"]
    assert batches and not any("Arrows3D:labels" in rb.schema.names for rb in batches)


def test_log10_spread_is_logged_beside_the_spread(robot_run):
    _, tr, rec, _ = robot_run
    _, spread = rec.batches("consensus/spread")
    _, log_spread = rec.batches("consensus/log10_spread")
    np.testing.assert_allclose(log_spread, np.log10(spread), rtol=1e-12)
    assert "log10 of spread max_i - min_i" in rec.blueprint_text
    assert rec.series_names("consensus/log10_spread")[0] == "log10 spread of link angle [rad]"


def test_an_exact_agreement_has_no_logarithm(tmp_path):
    """Example 3's shift dynamics copy equal inputs along the chain: spreads of exactly 0 occur."""
    sc = example3(duration=8)
    tr = simulate(sc)
    rec = Recording(write_rrd(tmp_path / "ex3.rrd", sc, tr))
    _, spread = rec.batches("consensus/spread", timeline="step")
    _, log_spread = rec.batches("consensus/log10_spread", timeline="step")
    assert np.any(spread == 0)
    np.testing.assert_array_equal(np.isnan(log_spread), spread == 0)
    np.testing.assert_allclose(log_spread[spread > 0], np.log10(spread[spread > 0]), rtol=1e-12)


def test_robot_recording_has_what_the_controllers_measured_and_estimated(tmp_path):
    """Beside each true link angle: the measured one (noise, quantisation) and the observer's estimate."""
    import mjconsensus as mc
    from mjconsensus.simulation.mujoco_engine import simulate_mujoco

    fields = {"sensing.measure": "link_angle", "observer.roots": [-8, -10, -12, -14], "sensing.noise_std": 1e-3}
    sc = mc.load("example1", duration=0.3, fields=fields)
    tr, _ = simulate_mujoco(sc)
    rec = Recording(write_rrd(tmp_path / "arms.rrd", sc, tr))
    _, measured = rec.batches("arms/q_link_measured")
    np.testing.assert_array_equal(measured, tr.measured)
    _, estimate = rec.batches("arms/q_link_estimate")
    np.testing.assert_array_equal(estimate, tr.estimates[:, :, 0])
    _, tau = rec.batches("arms/torque")
    np.testing.assert_array_equal(tau, tr.torques)  # as applied
    assert np.abs(measured - tr.joints[:, :, 0]).max() > 0
    assert rec.series_names("arms/q_link_measured")[1] == "arm 2 measured"
    assert "arms/q_link_measured" in rec.blueprint_text and "arms/q_link_estimate" in rec.blueprint_text
    ideal = Recording(write_rrd(tmp_path / "ideal.rrd", example1(duration=0.1), simulate(example1(duration=0.1))))
    assert not any(e.endswith(("_measured", "_estimate")) for e in ideal.entities)


def test_a_mujoco_recording_read_back_matches_its_trajectory(mujoco_run):
    """Angles, torques and the active graph of a MuJoCo run, read back, against its trajectory:
    the scalars are float64 both ways (equal); the graph's edges at each switch are the schedule's."""
    sc, tr, rec = mujoco_run
    t, q_link = rec.batches("arms/q_link")
    np.testing.assert_array_equal(t, seconds_ns(tr.times))
    np.testing.assert_array_equal(q_link, tr.joints[:, :, 0])
    np.testing.assert_array_equal(rec.batches("arms/q_rotor")[1], tr.joints[:, :, 2])
    np.testing.assert_array_equal(rec.batches("arms/torque")[1], tr.torques)
    idx, edges = rec.column("topology/graph", "GraphEdges:edges")
    rows = switch_rows(tr.graph_index)
    np.testing.assert_array_equal(idx, seconds_ns(tr.times[rows]))
    for row, got in zip(rows, edges):
        want = {(str(j), str(i)) for i, j, _ in sc.schedule.graphs[tr.graph_index[row]].edges()}
        assert {(e["first"], e["second"]) for e in got} == want
    for title in ("Link angles", "Motor torques", "Active communication graph", "Arms (MuJoCo)"):
        assert title in rec.blueprint_text
    for path in ("arms/q_link", "arms/torque", "consensus/spread", "topology/graph", "topology/sigma"):
        assert path in rec.blueprint_text  # every time series view shows its entity


@pytest.mark.parametrize("sink", ["file", "memory"])
def test_no_empty_file_stands_in_for_a_recording(sink, tmp_path, monkeypatch, capsys):
    """When rerun hands over no bytes (its flush did not end: seen at 2750 arms under load), the
    recording is an error of its own and no file is put in place; it was an empty .rrd, "rrd
    written" and exit 0. The other outputs are written. ``file``: rerun's file sink writing
    through the pipe a file alone goes through, here sent to /dev/null; ``memory``: the memory
    sink a recording with a viewer uses, here reading back nothing."""
    import rerun as rr

    from mjconsensus.cli import main
    from mjconsensus.outputs import recording

    if sink == "file":
        assert recording.PIPED_OUTPUT  # Linux: the path a file alone takes
        real = rr.FileSink
        monkeypatch.setattr(rr, "FileSink", lambda path, **kwargs: real(os.devnull, **kwargs))
    else:
        monkeypatch.setattr(recording, "PIPED_OUTPUT", False)
        monkeypatch.setattr(rr.BinaryStream, "read", lambda self, **kwargs: b"")
    argv = [
        "run",
        "example1",
        "--duration",
        "0.1",
        "--rrd",
        str(tmp_path / "r.rrd"),
        "--summary",
        str(tmp_path / "s.json"),
    ]
    assert main([*argv, "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "no data for the recording" in err and "Traceback" not in err
    assert not (tmp_path / "r.rrd").exists() and (tmp_path / "s.json").exists()


@pytest.mark.parametrize("n", [1, 2, 3, 6, 11])
def test_the_arrows_box_is_the_box_of_every_arrow_between_the_arms(n):
    """The O(N) box the 3D view is sized by equals the box of the N (N - 1) arrows drawn one by one
    (which took 9 s and a quadratic scan at 2490 arms)."""
    from mjconsensus.outputs.scene3d import graph_arrows, graph_arrows_bounds

    rng = np.random.default_rng(n)
    anchors = rng.normal(size=(n, 3))
    for kwargs in ({}, {"rise": 0.4, "level_step": 0.05, "offset": 0.3}):
        every = graph_arrows(anchors, [(i, j, 1.0) for i in range(n) for j in range(n) if i != j], **kwargs)
        lo, hi = graph_arrows_bounds(anchors, **kwargs)
        if n == 1:
            assert np.all(lo > hi)
            continue
        points = every.tails.reshape(-1, 3)
        np.testing.assert_array_equal(lo, points.min(axis=0))
        np.testing.assert_array_equal(hi, points.max(axis=0))
