<!-- Example prop template (authoring guide, preset "winding"): an orange can, smaller
     than the default litter. Its look is part of the template contract: the litter
     routine's colour class (hue, saturation, value) and the prop size it assumes
     (radius 0.15 m, top at 0.35 m) are derived from this geom (scenes/appearance.py). -->
<mujoco model="litter_can">
  <worldbody>
    <geom name="shape" type="cylinder" size="0.15 0.175" pos="0 0 0.175" rgba="0.95 0.50 0.05 1"
          contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
