<!-- Broken on purpose (rule mesh-convex): an L-shaped, non-convex mesh obstacle. -->
<mujoco>
  <compiler meshdir=".."/>
  <asset>
    <mesh name="ell" file="nonconvex_L.obj"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <site name="bounds" type="box" size="1 1 0.01"/>
    <body name="obstacles">
      <geom name="corner_block" type="mesh" mesh="ell" pos="0.5 0.5 0"/>
    </body>
  </worldbody>
</mujoco>
