<!-- Valid, but long: two staggered gates between the spawn region (left) and the goal region
     (right), so every robot travels about 4.5-8 m. The paper's 40-step episode is too short for
     it (the task-length warning, mh_mujoco/sim/reach.py); 80 steps are enough. -->
<mujoco model="two_gates">
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 1.5 0.1"/>
    <site name="bounds" type="box" pos="0 0 0" size="2.5 1.25 0.001" rgba="0 0 0 0"/>
    <site name="spawn_region" type="box" pos="-2.15 0 0" size="0.3 1.1 0.001"/>
    <site name="goal_region" type="box" pos="2.15 0 0" size="0.3 1.1 0.001"/>
    <body name="walls">
      <geom type="box" pos="0 1.3 0.15" size="2.6 0.05 0.15"/>
      <geom type="box" pos="0 -1.3 0.15" size="2.6 0.05 0.15"/>
      <geom type="box" pos="2.55 0 0.15" size="0.05 1.25 0.15"/>
      <geom type="box" pos="-2.55 0 0.15" size="0.05 1.25 0.15"/>
    </body>
    <body name="obstacles">
      <!-- gate at the top of the first barrier (y > 0.65), at the bottom of the second -->
      <geom name="barrier_left" type="box" pos="-0.7 -0.3 0.15" size="0.05 0.95 0.15"/>
      <geom name="barrier_right" type="box" pos="0.7 0.3 0.15" size="0.05 0.95 0.15"/>
    </body>
  </worldbody>
</mujoco>
