<!--
  visuomotor walker: a planar 7-link biped (torso; per leg a thigh, a shin and a foot)
  on flat ground, after the walker of Levine et al. JMLR 2016 (Section 6).

  Joints: the torso's position along x and z (slides; qpos[1] is the root height
  itself, thanks to ref) and its pitch (a hinge about y) are free and unactuated; hips,
  knees and ankles are driven by torque motors. State [qpos 9, qvel 9] = 18-D, action
  6-D. Standing straight, the root (the torso's centre) is 1.2 m high. Hinge angles are
  about +y: a negative hip angle swings that leg forward, a positive knee angle bends
  the knee, a positive ankle angle lifts the toes.
-->
<mujoco model="visuomotor_walker">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="640" offheight="640"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.35 0.4" rgb2="0.4 0.45 0.5"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="20 20"/>
  </asset>
  <default>
    <joint damping="0.5" armature="0.01"/>
    <geom type="capsule" density="1000" friction="0.9 0.005 0.0001" contype="1"
          conaffinity="0" rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-100 100"/>
    <default class="leg_right">
      <geom rgba="0.75 0.45 0.3 1"/>
    </default>
  </default>
  <worldbody>
    <light name="key" directional="true" pos="0 -3 4" dir="0 0.6 -0.8"/>
    <geom name="floor" type="plane" size="100 2 0.1" material="grid" contype="0" conaffinity="1"/>
    <body name="torso" pos="0 0 1.2">
      <camera name="view" mode="trackcom" pos="0 -4 0" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <joint name="root_x" type="slide" axis="1 0 0" damping="0" armature="0"/>
      <joint name="root_z" type="slide" axis="0 0 1" ref="1.2" damping="0" armature="0"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0" damping="0" armature="0"/>
      <geom name="torso" fromto="0 0 0.2 0 0 -0.2" size="0.07"/>
      <site name="torso_top" pos="0 0 0.2" size="0.02"/>
      <body name="thigh_left" pos="0 0 -0.2">
        <joint name="hip_left" type="hinge" axis="0 1 0" range="-2.0 0.7"/>
        <geom name="thigh_left" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="shin_left" pos="0 0 -0.45">
          <joint name="knee_left" type="hinge" axis="0 1 0" range="0 2.5"/>
          <geom name="shin_left" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="foot_left" pos="0 0 -0.5">
            <joint name="ankle_left" type="hinge" axis="0 1 0" range="-0.8 0.8"/>
            <geom name="foot_left" fromto="-0.05 0 0 0.15 0 0" size="0.05"/>
          </body>
        </body>
      </body>
      <body name="thigh_right" pos="0 0 -0.2" childclass="leg_right">
        <joint name="hip_right" type="hinge" axis="0 1 0" range="-2.0 0.7"/>
        <geom name="thigh_right" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="shin_right" pos="0 0 -0.45">
          <joint name="knee_right" type="hinge" axis="0 1 0" range="0 2.5"/>
          <geom name="shin_right" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="foot_right" pos="0 0 -0.5">
            <joint name="ankle_right" type="hinge" axis="0 1 0" range="-0.8 0.8"/>
            <geom name="foot_right" fromto="-0.05 0 0 0.15 0 0" size="0.05"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip_left" joint="hip_left"/>
    <motor name="knee_left" joint="knee_left"/>
    <motor name="ankle_left" joint="ankle_left"/>
    <motor name="hip_right" joint="hip_right"/>
    <motor name="knee_right" joint="knee_right"/>
    <motor name="ankle_right" joint="ankle_right"/>
  </actuator>
</mujoco>
