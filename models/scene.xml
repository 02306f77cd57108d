<!-- The world the arms are attached to: floor, light, camera, integrator. The arms are
     attached in Python (mjconsensus/simulation/arms_world.py: MjSpec, or dm_control's PyMJCF
     for the readable reference build), one per mount site. -->
<mujoco model="consensus_arms">
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.8"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.24 0.27" rgb2="0.28 0.30 0.33" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.8" rgb2="0.1 0.12 0.15" width="256" height="256"/>
  </asset>
  <worldbody>
    <light name="key" pos="0 -6 8" dir="0 0.6 -1" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" size="20 10 0.1" material="grid" contype="0" conaffinity="0"/>
    <camera name="front" pos="0 -8.6 1.5" xyaxes="1 0 0 0 0.02 1" fovy="45"/>
  </worldbody>
</mujoco>
