<!--
  WAM-like arm on a table. World frame: origin at the arm base on the table top, z up,
  x pointing away from the base over the table. Table top at z = 0, floor at z = -0.75.
-->
<mujoco model="wam7 scene">
  <include file="wam.xml"/>

  <statistic center="0.4 0 0.2" extent="1.2"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-25"/>
  </visual>

  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
      reflectance="0.2"/>
    <material name="table" rgba="0.55 0.42 0.3 1"/>
  </asset>

  <worldbody>
    <light pos="0 0 2.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" pos="0 0 -0.75" type="plane" material="groundplane"/>
    <body name="table">
      <geom name="table_top" type="box" size="0.6 0.6 0.02" pos="0.4 0 -0.02" material="table"/>
      <geom name="table_leg1" type="box" size="0.03 0.03 0.355" pos="0.95 0.55 -0.395"
        material="table"/>
      <geom name="table_leg2" type="box" size="0.03 0.03 0.355" pos="0.95 -0.55 -0.395"
        material="table"/>
      <geom name="table_leg3" type="box" size="0.03 0.03 0.355" pos="-0.15 0.55 -0.395"
        material="table"/>
      <geom name="table_leg4" type="box" size="0.03 0.03 0.355" pos="-0.15 -0.55 -0.395"
        material="table"/>
    </body>
  </worldbody>
</mujoco>
