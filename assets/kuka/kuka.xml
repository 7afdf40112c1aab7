<!--
  KUKA-style 7-DoF arm with the kinematics and joint limits of the KUKA LBR iiwa 14 R820
  (numbers and their sources: README.md in this folder, the published kinematics).

  Frames: every link frame sits on its joint origin and is aligned with the base frame in the
  zero pose (arm straight up), so joint axes alternate z, y, z, y, z, y, z. The base body link0
  is at the origin of this file; scenes place it (scene.xml: on the table top at the world
  origin).
-->
<mujoco model="kuka_iiwa14">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="kuka">
      <joint type="hinge" axis="0 0 1" armature="0.1" damping="0.5"/>
      <!-- Servo gains: one place to retune (kp in N m/rad, kv in N m s/rad). -->
      <position kp="2000" kv="50"/>
      <site size="0.01" rgba="1 0 0 1" group="4"/>
      <default class="visual">
        <geom type="cylinder" contype="0" conaffinity="0" group="2" mass="0" rgba="0.95 0.45 0.1 1"/>
        <default class="visual_dark">
          <geom rgba="0.2 0.2 0.22 1"/>
        </default>
      </default>
      <default class="collision">
        <geom type="capsule" group="3" mass="0" rgba="0.5 0.5 0.9 0.4"/>
      </default>
      <!-- Per-joint classes: joint range and actuator range together (rad), torque limits (N m). -->
      <default class="joint1">
        <joint range="-2.96706 2.96706"/>
        <position ctrlrange="-2.96706 2.96706" forcerange="-320 320"/>
      </default>
      <default class="joint2">
        <joint axis="0 1 0" range="-2.0944 2.0944"/>
        <position ctrlrange="-2.0944 2.0944" forcerange="-320 320"/>
      </default>
      <default class="joint3">
        <joint range="-2.96706 2.96706"/>
        <position ctrlrange="-2.96706 2.96706" forcerange="-176 176"/>
      </default>
      <default class="joint4">
        <joint axis="0 1 0" range="-2.0944 2.0944"/>
        <position ctrlrange="-2.0944 2.0944" forcerange="-176 176"/>
      </default>
      <default class="joint5">
        <joint range="-2.96706 2.96706" armature="0.05" damping="0.2"/>
        <position ctrlrange="-2.96706 2.96706" forcerange="-110 110" kp="500" kv="10"/>
      </default>
      <default class="joint6">
        <joint axis="0 1 0" range="-2.0944 2.0944" armature="0.05" damping="0.2"/>
        <position ctrlrange="-2.0944 2.0944" forcerange="-40 40" kp="500" kv="10"/>
      </default>
      <default class="joint7">
        <joint range="-3.05433 3.05433" armature="0.05" damping="0.2"/>
        <position ctrlrange="-3.05433 3.05433" forcerange="-40 40" kp="500" kv="10"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link0" childclass="kuka">
      <inertial pos="0 0 0.07875" mass="5" diaginertia="0.02284 0.02284 0.025"/>
      <geom class="visual_dark" size="0.1 0.07875" pos="0 0 0.07875"/>
      <geom name="link0_collision" class="collision" type="cylinder" size="0.1 0.07" pos="0 0 0.07"/>
      <body name="link1" pos="0 0 0.1575">
        <inertial pos="0 0 0.10125" mass="4" diaginertia="0.01857 0.01857 0.0098"/>
        <joint name="joint1" class="joint1"/>
        <geom class="visual" size="0.07 0.07" pos="0 0 0.07"/>
        <geom class="visual_dark" size="0.07 0.07" pos="0 0 0.2025" quat="1 1 0 0"/>
        <geom name="link1_collision" class="collision" size="0.07" fromto="0 0 0.04 0 0 0.15"/>
        <body name="link2" pos="0 0 0.2025">
          <inertial pos="0 0 0.10225" mass="4" diaginertia="0.01884 0.01884 0.0098"/>
          <joint name="joint2" class="joint2"/>
          <geom class="visual" size="0.07 0.07" pos="0 0 0.13"/>
          <geom name="link2_collision" class="collision" size="0.07" fromto="0 0 0 0 0 0.16"/>
          <body name="link3" pos="0 0 0.2045">
            <inertial pos="0 0 0.10775" mass="3" diaginertia="0.01478 0.01478 0.006338"/>
            <joint name="joint3" class="joint3"/>
            <geom class="visual" size="0.065 0.07" pos="0 0 0.07"/>
            <geom class="visual_dark" size="0.065 0.065" pos="0 0 0.2155" quat="1 1 0 0"/>
            <geom name="link3_collision" class="collision" size="0.065" fromto="0 0 0.04 0 0 0.17"/>
            <body name="link4" pos="0 0 0.2155">
              <inertial pos="0 0 0.09225" mass="2.7" diaginertia="0.01051 0.01051 0.005704"/>
              <joint name="joint4" class="joint4"/>
              <geom class="visual" size="0.065 0.06" pos="0 0 0.12"/>
              <geom name="link4_collision" class="collision" size="0.065" fromto="0 0 0 0 0 0.14"/>
              <body name="link5" pos="0 0 0.1845">
                <inertial pos="0 0 0.10775" mass="1.7" diaginertia="0.007865 0.007865 0.002571"/>
                <joint name="joint5" class="joint5"/>
                <geom class="visual" size="0.055 0.07" pos="0 0 0.07"/>
                <geom class="visual_dark" size="0.055 0.06" pos="0 0 0.2155" quat="1 1 0 0"/>
                <geom name="link5_collision" class="collision" size="0.055" fromto="0 0 0.04 0 0 0.17"/>
                <body name="link6" pos="0 0 0.2155">
                  <inertial pos="0 0 0.0405" mass="1.8" diaginertia="0.002345 0.002345 0.002723"/>
                  <joint name="joint6" class="joint6"/>
                  <geom class="visual" size="0.05 0.03" pos="0 0 0.05"/>
                  <geom name="link6_collision" class="collision" size="0.055" fromto="0 0 0 0 0 0.04"/>
                  <body name="link7" pos="0 0 0.081">
                    <inertial pos="0 0 0.0225" mass="0.3" diaginertia="0.0002025 0.0002025 0.0003037"/>
                    <joint name="joint7" class="joint7"/>
                    <geom class="visual_dark" size="0.045 0.0225" pos="0 0 0.0225"/>
                    <geom name="link7_collision" class="collision" type="cylinder" size="0.045 0.02" pos="0 0 0.025"/>
                    <site name="attachment_site" pos="0 0 0.045"/>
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
    <!-- Flange pointing straight down about 0.58 m in front of the base, 0.3 m above it. -->
    <key name="home" qpos="0 0.7 0 1.55 0 0.8916 0" ctrl="0 0.7 0 1.55 0 0.8916 0"/>
  </keyframe>
</mujoco>
