<!--
  WAM-like 7-DoF arm with the kinematics (standard DH table) and joint limits of the Barrett WAM
  (numbers and their sources: README.md in this folder, the Barrett WAM manual D1001).

  Frames: body linkI is DH frame {I-1}; jointI turns about its z axis. A child body sits at
  (a_I, 0, d_I) rotated by Rx(alpha_I) (quat "1 -1 0 0" is Rx(-pi/2), "1 1 0 0" is Rx(pi/2)).
  The base body link0 is at the origin of this file with the shoulder (DH frame 0, where J1 and
  J2 meet) 0.35 m above it; scenes place link0 (scene.xml: on the table top at the world origin).
  Zero pose: arm straight up.
-->
<mujoco model="wam7">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="wam">
      <joint type="hinge" axis="0 0 1" armature="0.1" damping="0.5"/>
      <!-- Servo gains: one place to retune (kp in N m/rad, kv in N m s/rad). -->
      <position kp="1000" kv="30"/>
      <site size="0.01" rgba="1 0 0 1" group="4"/>
      <default class="visual">
        <geom type="cylinder" contype="0" conaffinity="0" group="2" mass="0" rgba="0.75 0.75 0.78 1"/>
        <default class="visual_dark">
          <geom rgba="0.15 0.15 0.17 1"/>
        </default>
      </default>
      <default class="collision">
        <geom type="capsule" group="3" mass="0" rgba="0.5 0.5 0.9 0.4"/>
      </default>
      <!-- Per-joint classes: joint range and actuator range together (rad), torque limits (N m). -->
      <default class="joint1">
        <joint range="-2.6 2.6"/>
        <position ctrlrange="-2.6 2.6" forcerange="-60 60"/>
      </default>
      <default class="joint2">
        <joint range="-2.0 2.0"/>
        <position ctrlrange="-2.0 2.0" forcerange="-60 60"/>
      </default>
      <default class="joint3">
        <joint range="-2.8 2.8"/>
        <position ctrlrange="-2.8 2.8" forcerange="-45 45"/>
      </default>
      <default class="joint4">
        <joint range="-0.9 3.1"/>
        <position ctrlrange="-0.9 3.1" forcerange="-30 30"/>
      </default>
      <default class="joint5">
        <joint range="-4.76 1.24" armature="0.02" damping="0.05"/>
        <position ctrlrange="-4.76 1.24" forcerange="-10 10" kp="100" kv="2"/>
      </default>
      <default class="joint6">
        <joint range="-1.6 1.6" armature="0.02" damping="0.05"/>
        <position ctrlrange="-1.6 1.6" forcerange="-10 10" kp="100" kv="2"/>
      </default>
      <default class="joint7">
        <joint range="-3.0 3.0" armature="0.02" damping="0.05"/>
        <position ctrlrange="-3.0 3.0" forcerange="-5 5" kp="100" kv="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link0" childclass="wam">
      <inertial pos="0 0 0.1" mass="20" diaginertia="0.1602 0.1602 0.144"/>
      <geom class="visual_dark" size="0.12 0.1" pos="0 0 0.1"/>
      <geom name="link0_collision" class="collision" type="cylinder" size="0.12 0.1" pos="0 0 0.1"/>
      <!-- DH frame 0: the shoulder. -->
      <body name="link1" pos="0 0 0.35">
        <inertial pos="0 0 -0.08" mass="10.77" diaginertia="0.06283 0.06283 0.05385"/>
        <joint name="joint1" class="joint1"/>
        <geom class="visual" size="0.1 0.07" pos="0 0 -0.08"/>
        <geom name="link1_collision" class="collision" type="cylinder" size="0.1 0.065" pos="0 0 -0.08"/>
        <body name="link2" quat="1 -1 0 0">
          <inertial pos="0 0 0" mass="3.87" diaginertia="0.01909 0.01909 0.01238"/>
          <joint name="joint2" class="joint2"/>
          <geom class="visual_dark" size="0.08 0.09"/>
          <geom name="link2_collision" class="collision" type="cylinder" size="0.08 0.09"/>
          <body name="link3" quat="1 1 0 0">
            <inertial pos="0 0 0.3" mass="1.8" diaginertia="0.0465 0.0465 0.00225"/>
            <joint name="joint3" class="joint3"/>
            <geom class="visual" size="0.05 0.2" pos="0 0 0.3"/>
            <geom class="visual" type="box" size="0.035 0.04 0.04" pos="0.03 0 0.52"/>
            <geom name="link3_collision" class="collision" size="0.05" fromto="0 0 0.13 0 0 0.45"/>
            <body name="link4" pos="0.045 0 0.55" quat="1 -1 0 0">
              <inertial pos="-0.045 -0.12 0" mass="2.4" diaginertia="0.01921 0.00243 0.01921"/>
              <joint name="joint4" class="joint4"/>
              <geom class="visual_dark" size="0.055 0.05"/>
              <geom class="visual" size="0.045" fromto="-0.045 -0.04 0 -0.045 -0.2 0"/>
              <geom name="link4_collision" class="collision" type="cylinder" size="0.055 0.05"/>
              <geom name="link4_collision2" class="collision" size="0.045" fromto="-0.045 -0.07 0 -0.045 -0.19 0"/>
              <body name="link5" pos="-0.045 0 0" quat="1 1 0 0">
                <inertial pos="0 0 0.25" mass="0.124" diaginertia="0.0001529 0.0001529 9.92e-05"/>
                <joint name="joint5" class="joint5"/>
                <geom class="visual" size="0.04 0.04" pos="0 0 0.24"/>
                <geom name="link5_collision" class="collision" size="0.04" fromto="0 0 0.21 0 0 0.25"/>
                <!-- DH frame 5: the wrist (J6 and J7 meet). -->
                <body name="link6" pos="0 0 0.3" quat="1 -1 0 0">
                  <inertial pos="0 0 0" mass="0.418" diaginertia="0.000418 0.000418 0.000418"/>
                  <joint name="joint6" class="joint6"/>
                  <geom class="visual_dark" type="sphere" size="0.05"/>
                  <geom name="link6_collision" class="collision" type="sphere" size="0.05"/>
                  <body name="link7" quat="1 1 0 0">
                    <inertial pos="0 0 0.045" mass="0.0686" diaginertia="3.258e-05 3.258e-05 5.488e-05"/>
                    <joint name="joint7" class="joint7"/>
                    <geom class="visual" size="0.04 0.012" pos="0 0 0.048"/>
                    <geom name="link7_collision" class="collision" type="cylinder" size="0.04 0.012" pos="0 0 0.048"/>
                    <site name="attachment_site" pos="0 0 0.06"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="link0" body2="link1"/>
    <exclude body1="link1" body2="link2"/>
    <exclude body1="link2" body2="link3"/>
    <exclude body1="link3" body2="link4"/>
    <exclude body1="link4" body2="link5"/>
    <exclude body1="link5" body2="link6"/>
    <exclude body1="link6" body2="link7"/>
    <!-- link2 and link6 have no length (J1/J2 and J6/J7 meet), so link1/link3 and link5/link7
         are neighbours at the shoulder and at the wrist. -->
    <exclude body1="link1" body2="link3"/>
    <exclude body1="link5" body2="link7"/>
  </contact>

  <actuator>
    <position name="actuator1" joint="joint1" class="joint1"/>
    <position name="actuator2" joint="joint2" class="joint2"/>
    <position name="actuator3" joint="joint3" class="joint3"/>
    <position name="actuator4" joint="joint4" class="joint4"/>
    <position name="actuator5" joint="joint5" class="joint5"/>
    <position name="actuator6" joint="joint6" class="joint6"/>
    <position name="actuator7" joint="joint7" class="joint7"/>
  </actuator>

  <keyframe>
    <!-- Flange about 0.57 m in front of the base, 0.32 m above it, pointing down (tilted 0.16 rad
         towards the base so that J6 stays 0.4 rad away from the J5/J7 alignment at q6 = 0). -->
    <key name="home" qpos="0 0.9 0 2.0 0 0.4 0" ctrl="0 0.9 0 2.0 0 0.4 0"/>
  </keyframe>
</mujoco>
