<!--
  visuomotor peg2d: planar arm in the x-z plane (all hinge axes along y, gravity -z).

  Joints: shoulder, elbow (actuated, torque motors) and wrist (passive, lightly damped):
  the 0.5-long peg hangs from the wrist like a pendulum, so the state [qpos, qvel] is
  6-D and the action 2-D. The two arm links are gravity compensated by the task (their
  bodies get gravcomp); the peg is not, so it hangs and its weight loads the arm.
  The "hole" body's origin is the centre of the hole bottom; the task moves it per
  condition. Collisions: arm links and peg (contype 1) against the table (conaffinity 1).
-->
<mujoco model="visuomotor_peg2d">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="1024"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.85 0.9 0.95" rgb2="0.3 0.35 0.4"
             width="64" height="64"/>
  </asset>
  <default>
    <joint type="hinge" axis="0 1 0" damping="0.5" armature="0.02"/>
    <geom contype="0" conaffinity="0" friction="0.5 0.005 0.0001"/>
    <default class="link">
      <geom type="capsule" size="0.04" contype="1" conaffinity="0" rgba="0.25 0.45 0.8 1"/>
    </default>
    <default class="table">
      <geom type="box" contype="0" conaffinity="1" rgba="0.55 0.4 0.25 1"/>
    </default>
  </default>
  <worldbody>
    <light name="key" directional="true" pos="0 -3 3" dir="0 0.7 -0.7"/>
    <camera name="view" pos="0.5 -2.6 -0.4" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <body name="base" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.07 0.05" euler="1.5708 0 0" rgba="0.2 0.2 0.2 1"/>
      <body name="link1">
        <joint name="shoulder"/>
        <geom name="link1" class="link" fromto="0 0 0 0.6 0 0" mass="1.0"/>
        <body name="link2" pos="0.6 0 0">
          <joint name="elbow" range="-2.9 2.9"/>
          <geom name="link2" class="link" fromto="0 0 0 0.6 0 0" mass="1.0"/>
          <body name="peg" pos="0.6 0 0">
            <joint name="wrist" damping="0.1" armature="0"/>
            <geom name="peg" type="capsule" fromto="0 0 -0.025 0 0 -0.475" size="0.025"
                  mass="0.5" contype="1" conaffinity="0" rgba="0.9 0.3 0.2 1"/>
            <site name="peg_base" pos="0 0 0" size="0.01"/>
            <site name="peg_tip" pos="0 0 -0.5" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
    <!-- Table with a slot 0.1 wide and 0.25 deep; the body origin is the hole bottom. -->
    <body name="hole" pos="0.6 0 -1.0">
      <site name="hole_bottom" pos="0 0 0" size="0.01" rgba="0 1 0 1"/>
      <geom name="wall_left" class="table" pos="-0.35 0 0.125" size="0.3 0.3 0.125"/>
      <geom name="wall_right" class="table" pos="0.35 0 0.125" size="0.3 0.3 0.125"/>
      <geom name="hole_floor" class="table" pos="0 0 -0.05" size="0.65 0.3 0.05"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder" ctrlrange="-30 30"/>
    <motor name="elbow" joint="elbow" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
