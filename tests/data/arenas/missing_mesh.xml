<!-- Broken on purpose (rule mesh-file): the mesh file does not exist. -->
<mujoco>
  <compiler meshdir="../../../assets/meshes"/>
  <asset>
    <mesh name="ghost" file="does_not_exist.obj"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <site name="bounds" type="box" size="1 1 0.01"/>
    <body name="obstacles">
      <geom name="ghost_rock" type="mesh" mesh="ghost"/>
    </body>
  </worldbody>
</mujoco>
