<!--
  visuomotor arm7_cube: the shape-sorting cube of the paper's visuomotor experiments.
  The 7-DoF arm of arm7.xml (same joints, masses and motors) holds a square block along
  its wrist-roll axis; the task moves the "hole" body (the cube, its origin the centre
  of the square hole's bottom) per condition over the table. A fixed camera ("view")
  looks at the workspace from the front.

  Block: 0.04 x 0.04 in section, 0.12 long (from 0.1 to 0.22 in front of the wrist),
  three sites for the cost (tip = block bottom centre, base = block top centre, side =
  a corner of the top, so the three fix the block's pose, roll included). Hole: 0.06
  square (1 cm clearance a side), 0.08 deep, its mouth bevelled 2 cm at 45 degrees (0.10
  across at the top: a block landing up to 3 cm off the axis slides in, where the square
  edge of a rigid simulated cube stopped it on the rim; docs/benchmarks.md, issue 28);
  cube 0.16 x 0.16 x 0.12 on the table.

  Distractor geoms (clutter_*) are visual only (no contacts) and transparent in the
  plain scene; envs/scenes.py shows them, recolours or relights per condition.
-->
<mujoco model="visuomotor_arm7_cube">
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
    <texture name="stripes" type="2d" builtin="checker" rgb1="0.9 0.9 0.2" rgb2="0.2 0.6 0.3"
             width="32" height="32"/>
    <material name="stripes" texture="stripes" texrepeat="3 3"/>
    <!-- The cube's four walls around the hole: prisms, each wall's inner top edge
         bevelled 2 cm at 45 degrees, so the hole is 0.06 square from its bottom
         to 0.06 up and widens to 0.10 at the top (0.08). -->
    <mesh name="wall_px" vertex="0.03 -0.08 0
            0.08 -0.08 0
            0.08 -0.08 0.08
            0.05 -0.08 0.08
            0.03 -0.08 0.06
            0.03 0.08 0
            0.08 0.08 0
            0.08 0.08 0.08
            0.05 0.08 0.08
            0.03 0.08 0.06"/>
    <mesh name="wall_nx" vertex="-0.03 -0.08 0
            -0.08 -0.08 0
            -0.08 -0.08 0.08
            -0.05 -0.08 0.08
            -0.03 -0.08 0.06
            -0.03 0.08 0
            -0.08 0.08 0
            -0.08 0.08 0.08
            -0.05 0.08 0.08
            -0.03 0.08 0.06"/>
    <mesh name="wall_py" vertex="-0.03 0.03 0
            -0.03 0.08 0
            -0.03 0.08 0.08
            -0.03 0.05 0.08
            -0.03 0.03 0.06
            0.03 0.03 0
            0.03 0.08 0
            0.03 0.08 0.08
            0.03 0.05 0.08
            0.03 0.03 0.06"/>
    <mesh name="wall_ny" vertex="-0.03 -0.03 0
            -0.03 -0.08 0
            -0.03 -0.08 0.08
            -0.03 -0.05 0.08
            -0.03 -0.03 0.06
            0.03 -0.03 0
            0.03 -0.08 0
            0.03 -0.08 0.08
            0.03 -0.05 0.08
            0.03 -0.03 0.06"/>
  </asset>
  <default>
    <joint type="hinge" damping="1.0" armature="0.05"/>
    <geom contype="0" conaffinity="0" friction="0.5 0.005 0.0001"/>
    <default class="link">
      <geom type="capsule" size="0.04" contype="1" conaffinity="0" rgba="0.25 0.45 0.8 1"/>
    </default>
    <default class="cube">
      <geom type="box" contype="0" conaffinity="1" rgba="0.85 0.25 0.2 1"/>
    </default>
    <default class="clutter">
      <geom contype="0" conaffinity="0" rgba="0.2 0.7 0.3 0"/>
    </default>
  </default>
  <worldbody>
    <light name="key" directional="true" pos="0.5 -1 2" dir="-0.2 0.4 -1"/>
    <camera name="view" pos="1.5 -0.8 -0.05" xyaxes="0.644 0.765 0 -0.319 0.269 0.909" fovy="35"/>
    <geom name="floor" type="plane" pos="0 0 -1.2" size="3 3 0.1" material="grid"/>
    <geom name="table" type="box" pos="0.6 0 -0.79" size="0.45 0.45 0.05" rgba="0.55 0.4 0.25 1"
          conaffinity="1"/>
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
              <geom name="block" type="box" pos="0.16 0 0" size="0.06 0.02 0.02" mass="0.1"
                    contype="1" conaffinity="0" rgba="0.95 0.8 0.1 1"/>
              <site name="peg_tip" pos="0.22 0 0" size="0.01"/>
              <site name="peg_base" pos="0.1 0 0" size="0.01"/>
              <site name="peg_side" pos="0.1 0.02 0.02" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="hole" pos="0.6 0 -0.7">
      <site name="hole_bottom" pos="0 0 0" size="0.01" rgba="0 1 0 1"/>
      <geom name="cube_px" class="cube" type="mesh" mesh="wall_px"/>
      <geom name="cube_nx" class="cube" type="mesh" mesh="wall_nx"/>
      <geom name="cube_py" class="cube" type="mesh" mesh="wall_py"/>
      <geom name="cube_ny" class="cube" type="mesh" mesh="wall_ny"/>
      <geom name="cube_floor" class="cube" pos="0 0 -0.02" size="0.08 0.08 0.02"/>
    </body>
    <!-- Distractors: on the table around the cube's region, clear of the arm's path. -->
    <geom name="clutter_mug" class="clutter" type="cylinder" pos="0.35 0.28 -0.68" size="0.04 0.06"/>
    <geom name="clutter_box" class="clutter" type="box" pos="0.85 -0.25 -0.69" size="0.05 0.07 0.05"
          rgba="0.2 0.3 0.9 0" euler="0 0 0.5"/>
    <geom name="clutter_ball" class="clutter" type="sphere" pos="0.4 -0.3 -0.69" size="0.05"
          rgba="0.9 0.5 0.1 0"/>
    <geom name="clutter_bottle" class="clutter" type="capsule" pos="0.88 0.25 -0.64" size="0.03 0.07"
          rgba="0.6 0.2 0.7 0"/>
    <geom name="clutter_mat" class="clutter" type="box" pos="0.6 0 -0.739" size="0.2 0.16 0.001"
          material="stripes" rgba="1 1 1 0"/>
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
