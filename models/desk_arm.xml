<!-- A light desk arm: a 0.3 m aluminium rod with a small plastic gripper, driven through a series
     spring by a geared DC motor (a series-elastic actuator). All inertia comes from the geoms'
     shapes and densities; mjconsensus reads M, L, I, J, k from the compiled model
     (docs/mujoco.md). Shipped as the second arm of the project; examples/robots/desk_arm.toml.

     The motor: gear 50 on the actuator, and its rotor's reflected inertia as armature on the
     `rotor` joint, 50^2 x 1.2e-6 kg m^2 = 3e-3 kg m^2 (MuJoCo does not derive it from the gear).
     The gearbox output is the steel hub of body `rotor`. The torques a run reports (and
     [plant] torque_saturation) are the rotor joint's, after the gearbox: the motor itself gives
     1/50 of them (MuJoCo's actuator_force). -->
<mujoco model="desk_arm">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <joint type="hinge" axis="0 1 0"/>
  </default>
  <worldbody>
    <body name="base">
      <geom name="mount" type="box" size="0.06 0.03 0.06" pos="0 -0.09 0" rgba="0.35 0.35 0.38 1" mass="0"/>
      <body name="rotor" pos="0 -0.04 0">
        <joint name="rotor" armature="0.003"/>
        <geom name="hub" type="cylinder" size="0.03 0.015" zaxis="0 1 0" density="7800" rgba="0.85 0.55 0.15 1"/>
      </body>
      <body name="link" pos="0 0.02 0">
        <joint name="link"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.3" size="0.012" density="2700" rgba="0.75 0.77 0.8 1"/>
        <geom name="gripper" type="sphere" pos="0 0 -0.3" size="0.035" density="1200" rgba="0.2 0.45 0.8 1"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="spring" stiffness="4">
      <joint joint="link" coef="1"/>
      <joint joint="rotor" coef="-1"/>
    </fixed>
  </tendon>
  <sensor>
    <jointpos name="link_angle" joint="link"/>
  </sensor>
  <actuator>
    <motor name="motor" joint="rotor" gear="50"/>
  </actuator>
</mujoco>
