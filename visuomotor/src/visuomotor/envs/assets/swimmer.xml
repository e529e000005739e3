<!--
  visuomotor swimmer: three rigid links in a viscous fluid, in the horizontal x-y plane
  (no gravity, no contacts), after the swimmer of Levine et al. JMLR 2016 (Section 6).

  Joints: the head link's position (slides along x and y) and heading (a hinge about z)
  are free and unactuated; the two hinges between the links are driven by torque
  motors. State [qpos 5, qvel 5] = 10-D, action 2-D. MuJoCo's fluid model (inertia-box
  drag from the medium's density and viscosity) makes side-to-side strokes push the
  body forward: the links are long and thin, so the drag across them is far larger than
  along them.
-->
<mujoco model="visuomotor_swimmer">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="implicitfast" gravity="0 0 0" density="1000" viscosity="0.001">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="640" offheight="640"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.25 0.35 0.45"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <default>
    <joint damping="0" armature="0.1"/>
    <geom type="capsule" size="0.05" density="1000" fluidshape="ellipsoid" rgba="0.9 0.55 0.2 1"/>
    <motor ctrllimited="true" ctrlrange="-100 100"/>
  </default>
  <worldbody>
    <light name="top" directional="true" pos="0 0 5" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="40 40 0.1" pos="0 0 -0.5" material="grid"
          contype="0" conaffinity="0"/>
    <body name="head" pos="0 0 0">
      <camera name="view" mode="trackcom" pos="0 0 6" xyaxes="1 0 0 0 1 0" fovy="45"/>
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_y" type="slide" axis="0 1 0"/>
      <joint name="heading" type="hinge" axis="0 0 1"/>
      <geom name="head" fromto="0 0 0 -1 0 0"/>
      <site name="nose" pos="0 0 0" size="0.05"/>
      <body name="middle" pos="-1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-1.75 1.75"/>
        <geom name="middle" fromto="0 0 0 -1 0 0"/>
        <body name="tail" pos="-1 0 0">
          <joint name="joint2" type="hinge" axis="0 0 1" range="-1.75 1.75"/>
          <geom name="tail" fromto="0 0 0 -1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="joint1" joint="joint1"/>
    <motor name="joint2" joint="joint2"/>
  </actuator>
</mujoco>
