<!-- Example prop template (authoring guide, preset "curved"): a red paper cup, a
     colour no other preset uses. The litter routine's colour class and the prop size it
     assumes (radius 0.12 m, top at 0.30 m) are derived from this geom
     (scenes/appearance.py); nothing else needs to change for perception to see it. -->
<mujoco model="litter_cup">
  <worldbody>
    <geom name="shape" type="cylinder" size="0.12 0.15" pos="0 0 0.15" rgba="0.90 0.10 0.12 1"
          contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
