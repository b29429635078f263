<!-- UR5 Reacher for hacesak, written from the facts of docs/hac-reference.md §2.1 (HAC's ur5.xml): three
     unlimited hinges with damping 10, UR5 link offsets and masses, velocity-servo actuators (force = 10 ctrl -
     10 qvel, limited to ±150), Euler at 0.002 s. The wrist and gripper are left out, as in HAC. Geometry is
     capsules instead of meshes; inertias are the UR5's published diagonal inertias. -->
<mujoco model="ur5-reacher">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="Euler" impratio="5" tolerance="1e-10" cone="elliptic"/>
  <default>
    <joint type="hinge" damping="10" limited="false"/>
    <geom condim="4" solref="0.01 1" solimp="0.99 0.99 0.01" rgba="0.7 0.7 0.75 1"/>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.9 0.9 0.9 1"/>
    <body name="base_link" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.07 0.04" pos="0 0 0.04" contype="0" conaffinity="0"/>
      <body name="shoulder_link" pos="0 0 0.089159">
        <inertial pos="0 0 0" mass="3.7" diaginertia="0.010267 0.010267 0.00666"/>
        <joint name="shoulder_pan_joint" axis="0 0 1"/>
        <geom name="shoulder" type="cylinder" size="0.06 0.06" contype="0" conaffinity="0"/>
        <body name="upper_arm_link" pos="0 0.13585 0" quat="0.707107 0 0.707107 0">
          <inertial pos="0 0 0.28" mass="8.393" diaginertia="0.226891 0.226891 0.0151074"/>
          <joint name="shoulder_lift_joint" axis="0 1 0"/>
          <geom name="upper_arm" type="capsule" fromto="0 0 0 0 0 0.425" size="0.055"/>
          <body name="forearm_link" pos="0 -0.1197 0.425">
            <inertial pos="0 0 0.25" mass="2.275" diaginertia="0.049443 0.049443 0.004095"/>
            <joint name="elbow_joint" axis="0 1 0"/>
            <geom name="forearm" type="capsule" fromto="0 0 0 0 0 0.39225" size="0.045"/>
            <site name="wrist" pos="0 0 0.39225" size="0.03"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="shoulder_pan" joint="shoulder_pan_joint" gainprm="10" biastype="affine" biasprm="0 0 -10"
             ctrllimited="true" ctrlrange="-3.15 3.15" forcelimited="true" forcerange="-150 150"/>
    <general name="shoulder_lift" joint="shoulder_lift_joint" gainprm="10" biastype="affine" biasprm="0 0 -10"
             ctrllimited="true" ctrlrange="-5 5" forcelimited="true" forcerange="-150 150"/>
    <general name="elbow" joint="elbow_joint" gainprm="10" biastype="affine" biasprm="0 0 -10"
             ctrllimited="true" ctrlrange="-3.15 3.15" forcelimited="true" forcerange="-150 150"/>
  </actuator>
</mujoco>
