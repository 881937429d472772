<!-- Broken on purpose (rule xml): <worldbody> is never closed. -->
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
</mujoco>
