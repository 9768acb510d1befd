<!-- Ground template for walter scenes: grass, sky and lights.
     Needed by the generator: a plane geom named "ground" (its size is set to cover the
     layout). Edit freely: material, texture, colours, lights. -->
<mujoco model="ground">
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.62 0.78 0.95" rgb2="0.85 0.92 1.0"
             width="256" height="256"/>
    <material name="grass" rgba="0.25 0.50 0.20 1" reflectance="0" specular="0.05"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 50" dir="-0.3 -0.2 -1" diffuse="0.45 0.45 0.45"
           specular="0.1 0.1 0.1" castshadow="false"/>
    <geom name="ground" type="plane" size="100 100 0.1" material="grass" rgba="0.25 0.50 0.20 1"
          contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
