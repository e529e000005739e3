<!--
  visuomotor arm7: a 7-DoF arm with the joint layout of a PR2-style arm, holding a peg.
  Joints: shoulder pan (z), shoulder lift (y), upper-arm roll (x), elbow flex (y),
  forearm roll (x), wrist flex (y), wrist roll (x); all torque-actuated. The peg is rigid
  in the hand, along the wrist-roll axis, from 0.1 to 0.6 in front of the wrist (so wrist
  roll does not move the peg points). The task moves the "base" body per condition (base
  offsets); the hole stays fixed. The "hole" body's origin is the centre of the hole bottom.
-->
<mujoco model="visuomotor_arm7">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 -9.81"/>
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
    <joint type="hinge" damping="1.0" armature="0.05"/>
    <geom contype="0" conaffinity="0" friction="0.5 0.005 0.0001"/>
    <default class="link">
      <geom type="capsule" size="0.04" contype="1" conaffinity="0" rgba="0.25 0.45 0.8 1"/>
    </default>
    <default class="table">
      <geom type="box" contype="0" conaffinity="1" rgba="0.55 0.4 0.25 1"/>
    </default>
  </default>
  <worldbody>
    <light name="key" directional="true" pos="0.5 -1 2" dir="-0.2 0.4 -1"/>
    <camera name="view" pos="2.0 -1.6 0.9" xyaxes="0.741 0.672 0 -0.336 0.371 0.865" fovy="45"/>
    <geom name="floor" type="plane" pos="0 0 -1.2" size="3 3 0.1" material="grid"/>
    <body name="base" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.08 0.06" rgba="0.2 0.2 0.2 1"/>
      <body name="shoulder">
        <joint name="shoulder_pan" axis="0 0 1" range="-2.2 2.2"/>
        <geom name="shoulder" type="sphere" size="0.06" mass="2.0" rgba="0.2 0.2 0.2 1"/>
        <body name="upper_arm" pos="0.1 0 0">
          <joint name="shoulder_lift" axis="0 1 0" range="-0.6 1.4"/>
          <joint name="upper_arm_roll" axis="1 0 0" range="-3.1 3.1"/>
          <geom name="upper_arm" class="link" fromto="0 0 0 0.4 0 0" mass="2.0"/>
          <body name="forearm" pos="0.4 0 0">
            <joint name="elbow_flex" axis="0 1 0" range="-2.5 2.5"/>
            <joint name="forearm_roll" axis="1 0 0"/>
            <geom name="forearm" class="link" fromto="0 0 0 0.321 0 0" size="0.035" mass="1.0"/>
            <body name="hand" pos="0.321 0 0">
              <joint name="wrist_flex" axis="0 1 0" range="-2.1 2.1"/>
              <joint name="wrist_roll" axis="1 0 0"/>
              <geom name="hand" type="box" size="0.05 0.04 0.02" pos="0.05 0 0" mass="0.3"
                    rgba="0.2 0.2 0.2 1"/>
              <geom name="peg" type="capsule" fromto="0.125 0 0 0.575 0 0" size="0.025"
                    mass="0.2" contype="1" conaffinity="0" rgba="0.9 0.3 0.2 1"/>
              <site name="peg_base" pos="0.1 0 0" size="0.01"/>
              <site name="peg_tip" pos="0.6 0 0" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="hole" pos="0.6 0 -0.7">
      <site name="hole_bottom" pos="0 0 0" size="0.01" rgba="0 1 0 1"/>
      <geom name="wall_px" class="table" pos="0.2 0 0.125" size="0.15 0.35 0.125"/>
      <geom name="wall_nx" class="table" pos="-0.2 0 0.125" size="0.15 0.35 0.125"/>
      <geom name="wall_py" class="table" pos="0 0.2 0.125" size="0.05 0.15 0.125"/>
      <geom name="wall_ny" class="table" pos="0 -0.2 0.125" size="0.05 0.15 0.125"/>
      <geom name="hole_floor" class="table" pos="0 0 -0.05" size="0.35 0.35 0.05"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_pan" joint="shoulder_pan" ctrlrange="-30 30"/>
    <motor name="shoulder_lift" joint="shoulder_lift" ctrlrange="-30 30"/>
    <motor name="upper_arm_roll" joint="upper_arm_roll" ctrlrange="-15 15"/>
    <motor name="elbow_flex" joint="elbow_flex" ctrlrange="-15 15"/>
    <motor name="forearm_roll" joint="forearm_roll" ctrlrange="-5 5"/>
    <motor name="wrist_flex" joint="wrist_flex" ctrlrange="-5 5"/>
    <motor name="wrist_roll" joint="wrist_roll" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
