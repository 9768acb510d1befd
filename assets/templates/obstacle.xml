<!-- Obstacle prop template for walter scenes: one object standing on the ground.
     Needed by the generator: a geom named "shape". The prop's origin is placed at the
     object's ground position (z = 0); every geom of the prop counts for intersections
     with the avatar. Litter and obstacles share one shape and differ only by colour
     (Rothkopf & Ballard 2010). Edit shape, size, colour, material. -->
<mujoco model="obstacle">
  <worldbody>
    <geom name="shape" type="cylinder" size="0.2 0.25" pos="0 0 0.25" rgba="0.10 0.35 0.95 1"
          contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
