<!-- Example prop template (authoring guide, preset "winding"): a violet bollard, taller
     than the default obstacle, coloured through a material. The obstacle routine's colour
     class and the size it assumes (radius 0.2 m, top at 0.9 m) are derived from it. -->
<mujoco model="obstacle_bollard">
  <asset>
    <material name="violet_paint" rgba="0.50 0.15 0.90 1" specular="0.2"/>
  </asset>
  <worldbody>
    <geom name="shape" type="cylinder" size="0.2 0.45" pos="0 0 0.45" material="violet_paint"
          contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
