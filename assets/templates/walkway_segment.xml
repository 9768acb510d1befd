<!-- Walkway template for walter scenes: one straight piece of the sidewalk.
     Needed by the generator: a box geom named "segment". The generator copies it once
     per centre-line piece, sets its size (half length, half width, half thickness
     taken from the third size value) and places it on the ground; at each bend a copy
     as a cylinder of radius width/2 fills the joint. Edit material, colour, thickness. -->
<mujoco model="walkway">
  <asset>
    <material name="concrete" rgba="0.62 0.62 0.60 1" reflectance="0" specular="0.1"/>
  </asset>
  <worldbody>
    <geom name="segment" type="box" size="1 1 0.005" material="concrete" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
