<!--
  visuomotor peg3d: 6-DoF arm, all joints torque-actuated.
  Shoulder: pan (z), lift (y), upper-arm roll (x); elbow flex (y); wrist flex (y) and
  wrist deviation (z). The 0.5-long peg is rigid in the hand along the hand's x axis.
  The state [qpos, qvel] is 12-D, the action 6-D. Gravity compensation of the arm is a
  task option. The "hole" body's origin is the centre of the hole bottom (square hole,
  0.1 wide, 0.25 deep, in a 0.7 x 0.7 table block); the task moves it per condition.
-->
<mujoco model="visuomotor_peg3d">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="1024"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.85 0.9 0.95" rgb2="0.3 0.35 0.4"
             width="64" height="64"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.3 0.3" rgb2="0.4 0.4 0.4"
             width="64" height="64"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <default>
    <joint type="hinge" damping="0.5" armature="0.05"/>
    <geom contype="0" conaffinity="0" friction="0.5 0.005 0.0001"/>
    <default class="link">
      <geom type="capsule" size="0.035" contype="1" conaffinity="0" rgba="0.25 0.45 0.8 1"/>
    </default>
    <default class="table">
      <geom type="box" contype="0" conaffinity="1" rgba="0.55 0.4 0.25 1"/>
    </default>
  </default>
  <worldbody>
    <light name="key" directional="true" pos="0.5 -1 2" dir="-0.2 0.4 -1"/>
    <camera name="view" pos="1.9 -1.5 0.7" xyaxes="0.719 0.695 0 -0.312 0.323 0.893" fovy="45"/>
    <geom name="floor" type="plane" pos="0 0 -1.2" size="3 3 0.1" material="grid"/>
    <body name="base" pos="0 0 0">
      <geom name="base" type="sphere" size="0.07" rgba="0.2 0.2 0.2 1"/>
      <body name="upper_arm">
        <joint name="shoulder_pan" axis="0 0 1"/>
        <joint name="shoulder_lift" axis="0 1 0" range="-1.5 2.2"/>
        <joint name="upper_arm_roll" axis="1 0 0" range="-2.5 2.5"/>
        <geom name="upper_arm" class="link" fromto="0 0 0 0.4 0 0" mass="1.5"/>
        <body name="forearm" pos="0.4 0 0">
          <joint name="elbow" axis="0 1 0" range="-2.6 2.6"/>
          <geom name="forearm" class="link" fromto="0 0 0 0.4 0 0" mass="1.0"/>
          <body name="hand" pos="0.4 0 0">
            <joint name="wrist_flex" axis="0 1 0" range="-2.2 2.2"/>
            <joint name="wrist_dev" axis="0 0 1" range="-1.5 1.5"/>
            <geom name="hand" type="sphere" size="0.04" rgba="0.2 0.2 0.2 1" mass="0.2"/>
            <geom name="peg" type="capsule" fromto="0.025 0 0 0.475 0 0" size="0.025"
                  mass="0.3" contype="1" conaffinity="0" rgba="0.9 0.3 0.2 1"/>
            <site name="peg_base" pos="0 0 0" size="0.01"/>
            <site name="peg_tip" pos="0.5 0 0" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
    <body name="hole" pos="0.5 0 -0.7">
      <site name="hole_bottom" pos="0 0 0" size="0.01" rgba="0 1 0 1"/>
      <geom name="wall_px" class="table" pos="0.2 0 0.125" size="0.15 0.35 0.125"/>
      <geom name="wall_nx" class="table" pos="-0.2 0 0.125" size="0.15 0.35 0.125"/>
      <geom name="wall_py" class="table" pos="0 0.2 0.125" size="0.05 0.15 0.125"/>
      <geom name="wall_ny" class="table" pos="0 -0.2 0.125" size="0.05 0.15 0.125"/>
      <geom name="hole_floor" class="table" pos="0 0 -0.05" size="0.35 0.35 0.05"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_pan" joint="shoulder_pan" ctrlrange="-20 20"/>
    <motor name="shoulder_lift" joint="shoulder_lift" ctrlrange="-20 20"/>
    <motor name="upper_arm_roll" joint="upper_arm_roll" ctrlrange="-10 10"/>
    <motor name="elbow" joint="elbow" ctrlrange="-15 15"/>
    <motor name="wrist_flex" joint="wrist_flex" ctrlrange="-5 5"/>
    <motor name="wrist_dev" joint="wrist_dev" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
