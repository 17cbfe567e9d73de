<!-- Holonomic base for aicon-mujoco (aicon_ros/mujoco/scene.py adds the target, obstacles and
     the camera's size from the scenario). Planar joints in the world frame (x, y, yaw); three
     velocity actuators (force = kv * (ctrl - qvel), clipped to forcerange) on a 10 kg base:
     a command takes effect with a lag of m / kv = 0.1 s, at most 10 m/s^2 and ~22 rad/s^2.
     The driver (world.py) rotates the body-frame command into these world joints every physics
     step, as an omnidirectional base controller does. The base does not touch the floor
     (contype/conaffinity 2: it collides with the target and obstacles only). -->
<mujoco model="aicon_holonomic">
  <option timestep="0.002" integrator="implicitfast"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.45 0.45 0.45" rgb2="0.55 0.55 0.55"/>
    <material name="floor" texture="grid" texrepeat="40 40"/>
  </asset>
  <worldbody>
    <light pos="0 0 30" dir="0 0 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <geom name="floor" type="plane" size="100 100 0.1" material="floor" contype="1" conaffinity="1"/>
    <body name="base_link">
      <joint name="x" type="slide" axis="1 0 0" damping="1"/>
      <joint name="y" type="slide" axis="0 1 0" damping="1"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="0.05"/>
      <geom name="base" type="cylinder" size="0.3 0.15" pos="0 0 0.15" mass="10"
            rgba="0.2 0.3 0.8 1" contype="2" conaffinity="2"/>
      <!-- the camera: at the body origin, level, looking along body x (REP-103); MuJoCo
           cameras look along their -z with +y up -->
      <camera name="camera" pos="0 0 0.5" xyaxes="0 -1 0 0 0 1" fovy="90"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="x" kv="100" forcelimited="true" forcerange="-100 100"/>
    <velocity name="vy" joint="y" kv="100" forcelimited="true" forcerange="-100 100"/>
    <velocity name="wz" joint="yaw" kv="4.5" forcelimited="true" forcerange="-10 10"/>
  </actuator>
</mujoco>
