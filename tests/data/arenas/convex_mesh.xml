<!-- Valid: a convex mesh obstacle (a shipped rock) in a small arena without walls. -->
<mujoco>
  <compiler meshdir="../../../assets/meshes"/>
  <asset>
    <mesh name="rock" file="rock_0.obj"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <site name="bounds" type="box" size="1 1 0.01"/>
    <body name="obstacles">
      <geom name="rock" type="mesh" mesh="rock" pos="0.3 0.2 0" euler="0 0 30"/>
    </body>
  </worldbody>
</mujoco>
