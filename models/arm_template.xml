<!-- The template of an arm file for [agent] model = "my_arm.xml" (docs/mujoco.md, "Your own arm").

     mjconsensus finds the arm by these ROLES (element names); everything else is yours:
       - one body under <worldbody> (the fixed base) holding the rest;
       - hinge joint `link` in the link's body, hinge joint `rotor` in another body (neither body
         inside the other), on parallel horizontal axes; at q = 0 the link's centre of mass hangs
         straight below its axis;
       - fixed tendon `spring` over link and rotor with coefficients c and -c and a positive
         stiffness (the coupling spring, k = stiffness c^2; no other spring form is accepted);
       - actuator `motor`: a <motor> on the rotor joint (any positive gear);
       - optional <jointpos> sensor `link_angle` on the link joint (added if missing).
     M, L, I (about the axis), J and k are read from the compiled model, whether the inertia is
     an <inertial> or comes from the geoms. Armature on a joint counts in that joint's inertia
     (I or J: a geared motor's reflected inertia goes on `rotor`). Refused, one line each: other
     joints, tendons or actuators, joint limits, equality constraints, contact pairs, geoms that
     can collide (give contype="0" conaffinity="0"), damping or friction (give them as [plant]),
     a motor control or force range (give [plant] torque_saturation). The file's <option> is not
     used: the scenario gives gravity, dt and the integrator. -->
<mujoco model="my_arm">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge" axis="0 1 0"/>
  </default>
  <worldbody>
    <body name="base">
      <body name="rotor" pos="0 -0.05 0">
        <joint name="rotor"/>
        <geom type="cylinder" size="0.1 0.02" zaxis="0 1 0" density="7800"/>
      </body>
      <body name="link" pos="0 0.05 0">
        <joint name="link"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" density="2700"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="spring" stiffness="10">
      <joint joint="link" coef="1"/>
      <joint joint="rotor" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="motor" joint="rotor" gear="1"/>
  </actuator>
</mujoco>
