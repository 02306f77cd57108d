"""A user's own arm (``[agent] model = "arm.xml"``): parameters read from the compiled model,
checked, simulated as the reference engine simulates those parameters, and built fast.

The test arm is written here (not a shipped file): its link's inertia comes from two geoms, a box
turned about the joint axis and a sphere off the joint along the axis, so that the compiled
inertial frame is neither at the joint nor aligned with the body; its rotor is a cylinder with
armature. The hand computation below is the textbook one (solid box, sphere, cylinder).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

import mjconsensus as mc
from mjconsensus.cli import main
from mjconsensus.simulation.arm_files import arm_base, read_params
from mjconsensus.simulation.arms_world import ArmsWorld
from mjconsensus.simulation.world_rewrite import arm_rows, arm_template

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE1 = (ROOT / "mjconsensus" / "scenarios" / "files" / "example1.toml").read_text()

# The test arm: link body at y = 0.03 with its joint 0.01 further along the axis; a box (half sizes
# a, b, c, turned by TILT about the axis) centred 0.4 m below, and a sphere 0.2 m below, 0.05 m along.
RHO_BOX, A, B, C, TILT, BOX_Y, BOX_Z = 2700.0, 0.03, 0.02, 0.3, 0.4, 0.0, -0.4
RHO_BALL, R, BALL_Y, BALL_Z = 1200.0, 0.05, 0.05, -0.2
RHO_ROT, RR, RH, ARMATURE, K = 7800.0, 0.08, 0.02, 0.02, 6.0

ARM_GEOMS = f"""<mujoco model="test_arm">
  <compiler angle="radian" autolimits="true"/>
  <default><geom contype="0" conaffinity="0"/><joint type="hinge" axis="0 1 0"/></default>
  <worldbody>
    <body name="base">
      <body name="rotor" pos="0 -0.05 0">
        <joint name="rotor" armature="{ARMATURE}"/>
        <geom type="cylinder" size="{RR} {RH}" zaxis="0 1 0" density="{RHO_ROT}"/>
      </body>
      <body name="link" pos="0 0.03 0">
        <joint name="link" pos="0 0.01 0"/>
        <geom type="box" size="{A} {B} {C}" pos="0 {BOX_Y} {BOX_Z}" axisangle="0 1 0 {TILT}" density="{RHO_BOX}"/>
        <geom type="sphere" size="{R}" pos="0 {BALL_Y} {BALL_Z}" density="{RHO_BALL}"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="spring" stiffness="{K}"><joint joint="link" coef="1"/><joint joint="rotor" coef="-1"/></fixed>
  </tendon>
  <actuator><motor name="motor" joint="rotor" gear="1"/></actuator>
</mujoco>
"""


def _by_hand() -> dict[str, float]:
    """M, L, I, J, k of the test arm from the geoms' shapes (joint axis: y through (0, 0.01, 0))."""
    m_box = RHO_BOX * 8 * A * B * C
    m_ball = RHO_BALL * 4 / 3 * math.pi * R**3
    mass = m_box + m_ball
    # Centre of mass in the link body's frame; the axis is y, so the distance from it is in x-z.
    z = (m_box * BOX_Z + m_ball * BALL_Z) / mass
    # About y, each geom's own inertia does not change when it is turned about y.
    i_box = m_box / 3 * (A**2 + C**2) + m_box * BOX_Z**2
    i_ball = 2 / 5 * m_ball * R**2 + m_ball * BALL_Z**2
    m_rot = RHO_ROT * math.pi * RR**2 * 2 * RH
    return {
        "mass": mass,
        "com_length": abs(z),
        "link_inertia": i_box + i_ball,
        "rotor_inertia": m_rot * RR**2 / 2 + ARMATURE,
        "stiffness": K,
    }


def _explicit_inertial() -> str:
    """The same arm with the link's and rotor's inertia as ``<inertial>`` elements (their compiled values)."""
    spec = mujoco.MjSpec.from_string(ARM_GEOMS)
    m = spec.compile()
    text = ARM_GEOMS
    for name in ("link", "rotor"):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        inertial = (
            f'<inertial pos="{" ".join(map(repr, m.body_ipos[b].tolist()))}" '
            f'quat="{" ".join(map(repr, m.body_iquat[b].tolist()))}" mass="{float(m.body_mass[b])!r}" '
            f'diaginertia="{" ".join(map(repr, m.body_inertia[b].tolist()))}"/>'
        )
        joint = f'<joint name="{name}"' + (' pos="0 0.01 0"/>' if name == "link" else f' armature="{ARMATURE}"/>')
        text = text.replace(joint, joint + "\n        " + inertial)
    # The geoms stay for drawing, with no mass of their own.
    return text.replace('density="', 'mass="0" density="')


def _scenario_text(model: str, *, extra: str = "", gravity: float = 9.8) -> str:
    agent = f'[agent]\nkind = "robot"\ncount = 5\nmodel = {model}\ngravity = {gravity}\n'
    head, rest = EXAMPLE1.split("[agent]", 1)
    return head + agent + extra + "\n[gains]" + rest.split("[gains]", 1)[1]


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _scenario(tmp_path: Path, arm_text: str, *, name: str = "arm.xml", extra: str = "", **kw) -> mc.RobotScenario:
    _write(tmp_path, name, arm_text)
    sc = _write(tmp_path, "sc.toml", _scenario_text(f'"{name}"', extra=extra))
    return mc.load(sc, **kw)


def test_parameters_read_are_those_computed_by_hand_from_the_geoms(tmp_path):
    sc = _scenario(tmp_path, ARM_GEOMS)
    want = _by_hand()
    for name, value in want.items():
        assert math.isclose(getattr(sc.params, name), value, rel_tol=1e-12), name
    assert sc.params.gravity == 9.8 and sc.models is not None and len(sc.models) == 5
    m = mujoco.MjSpec.from_string(ARM_GEOMS).compile()
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link")
    assert not np.allclose(m.body_iquat[b], [1, 0, 0, 0]) and m.body_ipos[b][1] != m.jnt_pos[0][1]  # off-axis frame


def test_mujoco_runs_the_user_arm_as_the_reference_runs_its_parameters(tmp_path):
    """RK4 at dt = 1 ms on both sides: they differ by the integrator's error, ~1e-9 rad over 3 s here."""
    sc = _scenario(tmp_path, ARM_GEOMS, duration=3.0)
    a = mc.run(sc, engine="mujoco").trajectory
    b = mc.run(sc, engine="reference").trajectory
    assert a.status == b.status == "completed"
    assert np.abs(a.joints[-1, :, 0] - b.joints[-1, :, 0]).max() < 1e-6
    assert np.abs(a.joints[-1, :, 2] - b.joints[-1, :, 2]).max() < 1e-6


def test_the_same_arm_written_with_inertial_elements_gives_the_same_run(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    one = _scenario(tmp_path / "a", ARM_GEOMS, duration=1.0)
    two = _scenario(tmp_path / "b", _explicit_inertial(), duration=1.0)
    for name in ("mass", "com_length", "link_inertia", "rotor_inertia", "stiffness"):
        assert math.isclose(getattr(one.params, name), getattr(two.params, name), rel_tol=1e-14), name
    a, b = mc.run(one).trajectory, mc.run(two).trajectory
    # 17 digits in the text: the two models agree to rounding, and so do the runs.
    assert np.abs(a.joints - b.joints).max() < 1e-10


def test_plant_and_mismatch_are_written_into_a_user_arm(tmp_path):
    extra = (
        "\n[plant]\ndamping = 0.01\nfrictionloss = 0.002\narmature = 0.001\ntorque_saturation = 30.0\nmismatch = 0.1\n"
    )
    sc = _scenario(tmp_path, ARM_GEOMS, extra=extra, allow_unproven=True)
    world = ArmsWorld.for_scenario(sc)
    assert world.differences(sc.simulated_arms, sc.plant, sc.model_files) == []
    assert world.differences(sc.nominal_arms, sc.plant, sc.model_files) != []  # the drawn arms, not the file's
    m = world.model
    assert np.all(m.dof_damping[world.link_dof] == 0.01) and np.all(m.actuator_ctrlrange[world.actuator, 1] == 30.0)
    assert np.allclose(m.dof_armature[world.rotor_dof], ARMATURE + 0.001, rtol=0, atol=1e-16)
    # Each arm of the world is the arm compiled alone with its values (the reference build of one arm).
    files = sc.model_files
    templates = [arm_template(p, sc.plant, False, f) for p, f in zip(sc.simulated_arms, files)]
    for i, (rows, t) in enumerate(zip(arm_rows(m, templates), templates)):
        one = arm_rows(t, [t])[0]
        for name in ("body_mass", "body_inertia", "body_ipos", "body_iquat"):
            assert np.array_equal(getattr(m, name)[rows["body"]], getattr(t, name)[one["body"]]), (i, name)
        assert np.array_equal(m.tendon_stiffness[rows["tendon"]], t.tendon_stiffness[one["tendon"]])
        assert np.array_equal(m.actuator_ctrlrange[rows["actuator"]], t.actuator_ctrlrange[one["actuator"]])
        got, _ = read_params(m, f"arm_{i + 1}/", gravity=9.8, armature_offset=0.001)
        for name in ("mass", "com_length", "link_inertia", "rotor_inertia", "stiffness"):
            assert math.isclose(getattr(got, name), getattr(sc.simulated_arms[i], name), rel_tol=1e-12)
    res = mc.run(replace(sc, duration=0.2))
    assert res.trajectory.status == "completed"


def test_observers_run_on_a_user_arm_without_a_sensor(tmp_path):
    extra = '\n[sensing]\nmeasure = "link_angle"\n'
    text = _scenario_text('"arm.xml"', extra=extra) + "\n[observer]\nroots = [-4.0, -5.0, -6.0, -7.0]\n"
    _write(tmp_path, "arm.xml", ARM_GEOMS)
    sc = mc.load(_write(tmp_path, "sc.toml", text), duration=1.0)
    world = ArmsWorld.for_scenario(sc)
    assert world.has_observers and world.model.nu == 5 * 5 and world.model.nsensor == 5
    a, b = mc.run(sc, engine="mujoco").trajectory, mc.run(sc, engine="reference").trajectory
    assert np.abs(a.joints[-1, :, 0] - b.joints[-1, :, 0]).max() < 1e-6


def test_a_list_of_model_files_gives_one_per_arm(tmp_path):
    _write(tmp_path, "a.xml", ARM_GEOMS)
    _write(tmp_path, "b.xml", ARM_GEOMS.replace(f'stiffness="{K}"', 'stiffness="9"'))
    desk = ROOT / "models" / "desk_arm.xml"
    files = f'["a.xml", "b.xml", "{desk}", "a.xml", "b.xml"]'
    sc = mc.load(_write(tmp_path, "sc.toml", _scenario_text(files)), duration=1.0)
    assert [a.stiffness for a in sc.nominal_arms] == [K, 9.0, 4.0, K, 9.0]
    world = ArmsWorld.for_scenario(sc)
    assert world.differences(sc.simulated_arms, sc.plant, sc.model_files) == []
    assert world.model.actuator_gear[world.actuator[2], 0] == 50.0
    a, b = mc.run(sc, engine="mujoco").trajectory, mc.run(sc, engine="reference").trajectory
    assert np.abs(a.joints[-1, :, 0] - b.joints[-1, :, 0]).max() < 1e-6
    with pytest.raises(ValueError, match="model files are not the ones"):
        world.configure(sc.simulated_arms, dt=sc.dt, integrator=sc.integrator, plant=sc.plant)


def test_a_geared_motor_applies_the_controllers_torque_at_the_rotor_joint(tmp_path):
    """The desk arm's gear is 50: the control is the rotor joint's torque, the motor gives 1/50 of it."""
    sc = mc.load(ROOT / "examples" / "robots" / "desk_arm.toml", duration=0.05)
    world = ArmsWorld.for_scenario(sc)
    world.set_joints(sc.q0)
    d = world.data
    d.ctrl[world.actuator] = [0.1, 0.2, 0.3, 0.4, 0.5]
    mujoco.mj_forward(world.model, d)
    assert np.allclose(d.qfrc_actuator[world.rotor_dof], [0.1, 0.2, 0.3, 0.4, 0.5], rtol=1e-15)
    assert np.allclose(d.actuator_force[world.actuator], np.array([0.1, 0.2, 0.3, 0.4, 0.5]) / 50, rtol=1e-15)


def test_the_desk_arm_agrees_elsewhere_with_smaller_torques_than_example_1():
    desk = mc.load(ROOT / "examples" / "robots" / "desk_arm.toml")
    s = mc.summary(mc.run(desk, engine="reference"))
    e = mc.summary(mc.run(mc.load("example1"), engine="reference"))
    assert s["time_to_agreement_s"] is not None and s["time_to_agreement_s"] < desk.duration
    assert abs(np.mean(s["final_q_link"]) - np.mean(e["final_q_link"])) > 1.0
    assert s["peak_torque"] < e["peak_torque"] / 100
    base = arm_base(ROOT / "models" / "desk_arm.xml")
    assert base.gear == 50.0 and 0.5 < base.params.mass < 0.7


def test_show_prints_what_was_read_and_where(tmp_path, capsys):
    _write(tmp_path, "arm.xml", ARM_GEOMS)
    path = _write(tmp_path, "sc.toml", _scenario_text('"arm.xml"'))
    assert main(["show", str(path)]) == 0
    out = capsys.readouterr().out
    assert f'model = "{tmp_path / "arm.xml"}"' in out
    assert "arm.xml: link_inertia = " in out and "about the link axis" in out
    again = mc.loads(out)
    assert again.params == mc.load(path).params and mc.dumps(again) == out


REFUSALS = {
    "parse": (ARM_GEOMS.replace("<tendon>", "<tendon"), "MuJoCo cannot parse it: XML parse error"),
    "no rotor": (
        ARM_GEOMS.replace('name="rotor" armature', 'name="rotor2" armature').replace('joint="rotor"', 'joint="rotor2"'),
        "no hinge joint named 'rotor'",
    ),
    "rotor slides": (
        ARM_GEOMS.replace(f'<joint name="rotor" armature="{ARMATURE}"/>', '<joint name="rotor" type="slide"/>'),
        "joint 'rotor' must be a hinge, found a slide joint",
    ),
    "no motor": (ARM_GEOMS.replace('name="motor"', 'name="drive"'), "no actuator named 'motor'"),
    "no spring": (ARM_GEOMS.replace('name="spring"', 'name="coupling"'), "no fixed tendon named 'spring'"),
    "not parallel": (
        ARM_GEOMS.replace('<joint name="link" pos', '<joint name="link" axis="1 0 0" pos'),
        "the axes of 'link' (1, 0, 0) and 'rotor' (0, 1, 0) are not parallel",
    ),
    "vertical axes": (
        ARM_GEOMS.replace('axis="0 1 0"/></default>', 'axis="0 0 1"/></default>'),
        "the link axis (0, 0, 1) is not horizontal",
    ),
    "com aside": (
        ARM_GEOMS.replace(f'pos="0 {BOX_Y} {BOX_Z}"', f'pos="0.2 {BOX_Y} {BOX_Z}"'),
        "the link's centre of mass must hang straight below its axis at q = 0",
    ),
    "zero stiffness": (ARM_GEOMS.replace(f'stiffness="{K}"', 'stiffness="0"'), "must have a positive stiffness"),
    "extra dof": (
        ARM_GEOMS.replace(
            '<geom type="sphere"', '<body><joint name="wrist"/><geom size="0.01"/></body><geom type="sphere"'
        ),
        "extra degrees of freedom (joint 'wrist')",
    ),
    "contacts": (ARM_GEOMS.replace('<geom contype="0" conaffinity="0"/>', "<geom/>"), "can collide (contype 1"),
    "equality": (
        ARM_GEOMS.replace("<actuator>", '<equality><joint joint1="link" joint2="rotor"/></equality><actuator>'),
        "equality constraints",
    ),
    "damping": (ARM_GEOMS.replace('<joint name="link" pos', '<joint name="link" damping="0.1" pos'), "[plant] damping"),
    "limits": (ARM_GEOMS.replace('<joint name="link" pos', '<joint name="link" range="-1 1" pos'), "joint limits"),
    # A compiled body always has I = I_c + M L^2 with I_c > 0: I < M L^2 is MuJoCo's own refusal.
    "I < M L^2": (
        ARM_GEOMS.replace(
            '<joint name="link" pos="0 0.01 0"/>',
            '<joint name="link"/><inertial pos="0 0 -0.5" mass="1" diaginertia="0 0 0"/>',
        ),
        "MuJoCo cannot compile it: Error: mass and inertia of moving bodies must be larger than mjMINVAL",
    ),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_every_refusal_is_one_line_naming_the_file(case, tmp_path, capsys):
    text, reason = REFUSALS[case]
    _write(tmp_path, "arm.xml", text)
    path = _write(tmp_path, "sc.toml", _scenario_text('"arm.xml"'))
    with pytest.raises(mc.ScenarioError) as e:
        mc.load(path)
    message = str(e.value)
    assert "\n" not in message and "agent.model" in message and str(tmp_path / "arm.xml") in message, message
    assert reason in message, message
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and reason in err, err


def test_parameters_with_a_model_are_an_error_naming_both(tmp_path):
    _write(tmp_path, "arm.xml", ARM_GEOMS)
    text = _scenario_text('"arm.xml"').replace("gravity = 9.8\n", "gravity = 9.8\nstiffness = 3.0\n")
    with pytest.raises(mc.ScenarioError, match=r"agent.stiffness: expected agent.model or agent.stiffness, found both"):
        mc.loads(text, file=str(_write(tmp_path, "sc.toml", text)))
    _write(tmp_path, "sc2.toml", _scenario_text('["arm.xml", "arm.xml"]'))
    with pytest.raises(
        mc.ScenarioError, match=r"agent.model: expected an MJCF file of one arm, or a list of one per arm"
    ):
        mc.load(tmp_path / "sc2.toml")
    with pytest.raises(mc.ScenarioError, match=r"agent.model: .*missing.xml: cannot read the model file"):
        mc.load(_write(tmp_path, "sc3.toml", _scenario_text('"missing.xml"')))


def test_a_recording_of_user_arms_is_limited_by_the_entities_their_geoms_make(tmp_path):
    """The recording's entity limit counts a user arm's own geoms (the shipped arm's 8 would let
    an arm of many geoms through to a file rerun cannot read): the count from the file is what the
    written recording holds under ``world/arm_<i>``; for the shipped arm's file it is the 8."""
    from rrd_reader import Recording

    from mjconsensus.outputs.scene3d import GEOM_KINDS
    from mjconsensus.simulation.limits import _ARM_ENTITIES, _PRIMITIVE_GEOMS, arm_file_entities, recorded_entities

    assert {k.lower() for k in _PRIMITIVE_GEOMS} == set(GEOM_KINDS)  # the limit counts what the scene draws
    shipped = ROOT / "models" / "flexible_joint_arm.xml"
    assert arm_file_entities(str(shipped), "shipped") == _ARM_ENTITIES
    beads = "".join(f'<geom type="sphere" size="0.01" pos="0 0 {-0.05 * k:.2f}" mass="1e-6"/>' for k in range(12))
    arm = ARM_GEOMS.replace('<body name="link" pos="0 0.03 0">', f'<body name="link" pos="0 0.03 0">{beads}', 1)
    sc = _scenario(tmp_path, arm, duration=0.02)
    per_arm = arm_file_entities(sc.models[0].path, sc.models[0].digest)
    assert per_arm == 3 + 12 + 2  # the box, the sphere, the rotor, the beads; the link and rotor bodies
    desk = mc.load(ROOT / "examples" / "robots" / "desk_arm.toml")  # 7 entities an arm
    per_desk = arm_file_entities(str(ROOT / "models" / "desk_arm.xml"), "desk")
    assert recorded_entities(sc) - recorded_entities(desk) == sc.n_agents * per_arm - desk.n_agents * per_desk
    res = mc.run(sc, engine="mujoco")
    rrd = mc.write_recording(res, tmp_path / "r.rrd")
    drawn = {e for e in Recording(rrd).stored if e.startswith("world/arm_")}
    assert len(drawn) == sc.n_agents * per_arm, sorted(drawn)
