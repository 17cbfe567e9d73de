<!-- Differential-drive robot for aicon-mujoco (aicon_ros/mujoco/scene.py adds the target,
     obstacles and the camera's size, and places the wheels at the scenario's
     robot.wheel_separation). A 12 kg chassis on a free joint, two driven wheels (radius 0.1 m,
     hinges with friction loss, rubber-like contact friction 1.2) and two ball casters (nearly
     frictionless spheres) front and rear. Velocity actuators on the wheel hinges
     (kv 1 N m s/rad, torque limit 3 N m, i.e. 30 N per wheel, below the ~70 N the contact
     friction holds: with 8 N m the wheels slipped and the robot spun on equal commands):
     at most ~4.6 m/s^2; the driver (world.py) turns the wheel contact speeds
     [v_left, v_right] (m/s) into hinge speeds v / 0.1. base_link is the chassis origin, on the
     wheel axle midway between the wheels, 0.1 m above the floor. -->
<mujoco model="aicon_diffdrive">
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
    <geom name="floor" type="plane" size="100 100 0.1" material="floor" contype="1"
          conaffinity="1" friction="0.001 0.001 0.0001"/>
    <body name="base_link" pos="0 0 0.1">
      <freejoint name="root"/>
      <geom name="chassis" type="box" size="0.3 0.2 0.06" pos="0 0 0.05" mass="12"
            rgba="0.2 0.3 0.8 1" contype="2" conaffinity="2"/>
      <geom name="caster_front" type="sphere" size="0.05" pos="0.25 0 -0.05" mass="0.2"
            rgba="0.1 0.1 0.1 1" contype="1" conaffinity="1" friction="0.001 0.001 0.0001"/>
      <geom name="caster_rear" type="sphere" size="0.05" pos="-0.25 0 -0.05" mass="0.2"
            rgba="0.1 0.1 0.1 1" contype="1" conaffinity="1" friction="0.001 0.001 0.0001"/>
      <camera name="camera" pos="0 0 0.4" xyaxes="0 -1 0 0 0 1" fovy="90"/>
      <body name="wheel_left" pos="0 0.25 0">
        <joint name="left" type="hinge" axis="0 1 0" frictionloss="0.05" damping="0.01"/>
        <geom name="wheel_left" type="cylinder" size="0.1 0.025" euler="90 0 0" mass="0.5"
              rgba="0.1 0.1 0.1 1" contype="1" conaffinity="1" friction="1.2 0.005 0.0001"/>
      </body>
      <body name="wheel_right" pos="0 -0.25 0">
        <joint name="right" type="hinge" axis="0 1 0" frictionloss="0.05" damping="0.01"/>
        <geom name="wheel_right" type="cylinder" size="0.1 0.025" euler="90 0 0" mass="0.5"
              rgba="0.1 0.1 0.1 1" contype="1" conaffinity="1" friction="1.2 0.005 0.0001"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="left" joint="left" kv="1" forcelimited="true" forcerange="-3 3"/>
    <velocity name="right" joint="right" kv="1" forcelimited="true" forcerange="-3 3"/>
  </actuator>
</mujoco>
