<!-- One single-link flexible-joint arm (paper Example 1, after Slotine & Li).

     A rotor and a link turn on coaxial hinges about the base's y axis; they are coupled only by
     a torsional spring, the fixed tendon `spring` (length q_link - q_rotor, stiffness k, rest
     length 0). The motor drives the rotor. At q_link = 0 the link hangs straight down.
     The inertial values here are placeholders: mjconsensus writes the scenario's M, L, I, J, k,
     and the [plant] section's damping, friction, armature and motor range, into the model before
     compiling (mjconsensus/simulation/arm_files.py). No contacts.

     The sensor `link_angle` is the link's encoder: what an arm measures with
     [sensing] measure = "link_angle". When an observer runs, mjconsensus adds four zero-force
     actuators observer_1..observer_4 on the link joint (mjconsensus/simulation/arm_files.py):
     their activations are the arm's observer state s = (s1, s2, s3, s4), integrated by MuJoCo's
     integrator together with the arm (act_dot = ctrl, which the control callback sets to ds/dt).
     The file is an instance of models/arm_template.xml, the roles any arm file has. -->
<mujoco model="flexible_joint_arm">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="arm">
      <joint type="hinge" axis="0 1 0" damping="0" armature="0" frictionloss="0"/>
      <geom contype="0" conaffinity="0" group="1"/>
      <default class="rotor_visual">
        <geom type="cylinder" rgba="0.85 0.55 0.15 1"/>
      </default>
      <default class="link_visual">
        <geom type="capsule" rgba="0.2 0.45 0.8 1"/>
      </default>
      <default class="mount_visual">
        <geom type="box" rgba="0.35 0.35 0.38 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="arm">
      <geom name="mount" class="mount_visual" size="0.12 0.06 0.12" pos="0 -0.16 0"/>
      <body name="rotor" pos="0 -0.05 0">
        <joint name="rotor"/>
        <inertial pos="0 0 0" mass="1" diaginertia="3.2 3.2 3.2"/>
        <geom name="rotor" class="rotor_visual" size="0.16 0.04" zaxis="0 1 0"/>
        <geom name="rotor_mark" type="box" size="0.02 0.045 0.07" pos="0 0 -0.09" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="link" pos="0 0.05 0">
        <joint name="link"/>
        <inertial pos="0 0 -0.8" mass="1.5" diaginertia="0.04 0.04 0.04"/>
        <geom name="link" class="link_visual" fromto="0 0 0 0 0 -1" size="0.045"/>
        <geom name="bob" type="sphere" pos="0 0 -0.8" size="0.09" rgba="0.85 0.2 0.2 1"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="spring" stiffness="2.5" springlength="0">
      <joint joint="link" coef="1"/>
      <joint joint="rotor" coef="-1"/>
    </fixed>
  </tendon>

  <sensor>
    <jointpos name="link_angle" joint="link"/>
  </sensor>

  <actuator>
    <motor name="motor" joint="rotor" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>
